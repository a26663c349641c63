//! Camera projections and resampling one rendering into another projection.

use markerless_image::RgbImage;
use nalgebra::{Point2, Vector3};
use rayon::prelude::*;

/// Intrinsics that cannot describe a camera.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProjectionError {
    /// Width or height is zero.
    #[error("image size {width}x{height} is empty; give a width and height of at least 1 pixel")]
    EmptyImage {
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
    },
    /// A focal length is not a positive finite number or a principal point is not finite.
    #[error(
        "intrinsics fx={fx} fy={fy} cx={cx} cy={cy} are invalid; focal lengths must be > 0 and all finite"
    )]
    BadIntrinsics {
        /// Focal length x (px).
        fx: f64,
        /// Focal length y (px).
        fy: f64,
        /// Principal point x (px).
        cx: f64,
        /// Principal point y (px).
        cy: f64,
    },
}

/// A camera model mapping camera-frame points (x right, y down, z forward) to pixels.
///
/// The rasterizer renders [`Pinhole`] images; any other model (radial distortion, fisheye) is
/// produced from one by [`resample`], which needs only `ray` of the target and `project` of the
/// source.
pub trait Projection: Sync {
    /// Image size `(width, height)` in pixels.
    fn size(&self) -> (usize, usize);
    /// Pixel of a camera-frame point, or `None` when the model does not image it.
    fn project(&self, p_cam: &Vector3<f64>) -> Option<Point2<f64>>;
    /// A camera-frame direction (any length) of the ray through `pixel`, or `None` outside the
    /// model's domain.
    fn ray(&self, pixel: &Point2<f64>) -> Option<Vector3<f64>>;
}

/// Ideal pinhole intrinsics in pixels; pixel (0, 0) is the centre of the top-left pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinhole {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Focal length along x (px).
    pub fx: f64,
    /// Focal length along y (px).
    pub fy: f64,
    /// Principal point x (px).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
}

impl Pinhole {
    /// Validated pinhole intrinsics.
    pub fn new(
        width: usize,
        height: usize,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
    ) -> Result<Self, ProjectionError> {
        if width == 0 || height == 0 {
            return Err(ProjectionError::EmptyImage { width, height });
        }
        let ok = fx.is_finite() && fy.is_finite() && fx > 0.0 && fy > 0.0 && cx.is_finite() && cy.is_finite();
        if !ok {
            return Err(ProjectionError::BadIntrinsics { fx, fy, cx, cy });
        }
        Ok(Self { width, height, fx, fy, cx, cy })
    }
}

impl Projection for Pinhole {
    fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    fn project(&self, p: &Vector3<f64>) -> Option<Point2<f64>> {
        (p.z > 0.0).then(|| Point2::new(self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }

    fn ray(&self, q: &Point2<f64>) -> Option<Vector3<f64>> {
        Some(Vector3::new((q.x - self.cx) / self.fx, (q.y - self.cy) / self.fy, 1.0))
    }
}

/// Bilinear sample of an RGB image at pixel coordinates (clamped at the border).
fn bilinear(img: &RgbImage, q: &Point2<f64>) -> [u8; 3] {
    let (w, h) = img.size();
    let x = q.x.clamp(0.0, (w - 1) as f64);
    let y = q.y.clamp(0.0, (h - 1) as f64);
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (ax, ay) = (x - x0 as f64, y - y0 as f64);
    let (p00, p10, p01, p11) = (img.get(x0, y0), img.get(x1, y0), img.get(x0, y1), img.get(x1, y1));
    std::array::from_fn(|c| {
        let top = p00[c] as f64 * (1.0 - ax) + p10[c] as f64 * ax;
        let bottom = p01[c] as f64 * (1.0 - ax) + p11[c] as f64 * ax;
        (top * (1.0 - ay) + bottom * ay + 0.5) as u8
    })
}

/// Re-images `src` (rendered through `src_model`) as camera `dst_model` sees the same rays:
/// every target pixel takes the bilinear source colour along its ray. Target pixels whose ray the
/// source does not image are black.
pub fn resample(src: &RgbImage, src_model: &dyn Projection, dst_model: &dyn Projection) -> RgbImage {
    let (w, h) = dst_model.size();
    let mut out = RgbImage::filled(w, h, [0, 0, 0]);
    out.as_mut_slice().par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, px) in row.iter_mut().enumerate() {
            let src_px = dst_model.ray(&Point2::new(x as f64, y as f64)).and_then(|r| src_model.project(&r));
            if let Some(q) = src_px {
                *px = bilinear(src, &q);
            }
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pinhole_round_trips_and_rejects_bad_intrinsics() {
        let k = Pinhole::new(640, 480, 500.0, 510.0, 319.5, 239.5).unwrap();
        let p = Vector3::new(0.3, -0.2, 2.5);
        let q = k.project(&p).unwrap();
        let r = k.ray(&q).unwrap();
        assert!((r * p.z - p).norm() < 1e-12);
        assert!(k.project(&Vector3::new(0.0, 0.0, -1.0)).is_none());
        assert!(Pinhole::new(0, 480, 500.0, 500.0, 0.0, 0.0).is_err());
        assert!(Pinhole::new(640, 480, f64::NAN, 500.0, 0.0, 0.0).is_err());
    }

    #[test]
    fn resampling_into_a_shifted_pinhole_shifts_the_image() {
        let src_k = Pinhole::new(40, 30, 30.0, 30.0, 19.5, 14.5).unwrap();
        let src = RgbImage::from_fn(40, 30, |x, y| [(x * 6) as u8, (y * 8) as u8, 0]);
        // Same focal length, principal point moved by (+2, -3): pixel (x, y) sees source (x-2, y+3).
        let dst_k = Pinhole::new(20, 10, 30.0, 30.0, 21.5, 11.5).unwrap();
        let out = resample(&src, &src_k, &dst_k);
        for (x, y) in [(5, 2), (10, 7), (2, 0), (19, 9)] {
            assert_eq!(out.get(x, y), src.get(x - 2, y + 3), "at {x},{y}");
        }
    }
}

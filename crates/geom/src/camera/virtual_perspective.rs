//! A virtual undistorted perspective view of a fisheye camera: exact point mapping both ways
//! and a precomputed bilinear remap of images.

use super::{Camera, CameraError};
use markerless_image::Image;
use nalgebra::Vector2;
use rayon::prelude::*;

/// Largest supported horizontal field of view of the virtual camera: 170° in radians.
pub const MAX_VIRTUAL_FOV: f64 = 170.0 * std::f64::consts::PI / 180.0;

/// A pinhole camera sharing the optical centre and axes of a fisheye camera (identity rotation),
/// with square pixels and the principal point at the image centre.
#[derive(Clone, Debug, PartialEq)]
pub struct VirtualPerspective {
    fisheye: Camera,
    virtual_camera: Camera,
}

impl VirtualPerspective {
    /// A `width × height` virtual view of `fisheye` with horizontal field of view `fov` radians
    /// (0 < fov ≤ 170°).
    pub fn new(fisheye: Camera, width: u32, height: u32, fov: f64) -> Result<Self, CameraError> {
        if !(fov > 0.0 && fov <= MAX_VIRTUAL_FOV + 1e-12) {
            return Err(CameraError::Intrinsic {
                name: "fov".to_string(),
                value: fov,
                requirement: "virtual field of view must be in (0, 170°] (radians)",
            });
        }
        let f = 0.5 * width as f64 / (0.5 * fov).tan();
        let virtual_camera =
            Camera::pinhole(width, height, f, f, 0.5 * (width as f64 - 1.0), 0.5 * (height as f64 - 1.0))?;
        Ok(Self { fisheye, virtual_camera })
    }

    /// The source fisheye camera.
    pub fn fisheye(&self) -> &Camera {
        &self.fisheye
    }

    /// The virtual (undistorted pinhole) camera.
    pub fn camera(&self) -> &Camera {
        &self.virtual_camera
    }

    /// Maps a virtual-image pixel to the fisheye pixel seeing the same ray.
    pub fn virtual_to_fisheye(&self, pixel: &Vector2<f64>) -> Option<Vector2<f64>> {
        self.fisheye.project(&self.virtual_camera.unproject(pixel)?)
    }

    /// Maps a fisheye pixel to the virtual-image pixel seeing the same ray; `None` for rays at or
    /// beyond 90° from the axis.
    pub fn fisheye_to_virtual(&self, pixel: &Vector2<f64>) -> Option<Vector2<f64>> {
        self.virtual_camera.project(&self.fisheye.unproject(pixel)?)
    }

    /// Precomputes, for every virtual pixel, the fisheye pixel to sample.
    pub fn remap_table(&self) -> RemapTable {
        let (w, h) = (self.virtual_camera.width() as usize, self.virtual_camera.height() as usize);
        let mut map = vec![[f32::NAN; 2]; w * h];
        map.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            for (x, slot) in row.iter_mut().enumerate() {
                if let Some(src) = self.virtual_to_fisheye(&Vector2::new(x as f64, y as f64)) {
                    *slot = [src.x as f32, src.y as f32];
                }
            }
        });
        RemapTable { width: w, height: h, map }
    }
}

/// Pixel types that can be interpolated bilinearly.
pub trait Bilinear: Copy + Send + Sync {
    /// Interpolates `p00 (x0,y0), p10 (x1,y0), p01 (x0,y1), p11 (x1,y1)` at fractions `(ax, ay)`.
    fn bilinear(p00: Self, p10: Self, p01: Self, p11: Self, ax: f32, ay: f32) -> Self;
}

fn lerp2(p00: f32, p10: f32, p01: f32, p11: f32, ax: f32, ay: f32) -> f32 {
    let top = p00 + ax * (p10 - p00);
    let bottom = p01 + ax * (p11 - p01);
    top + ay * (bottom - top)
}

impl Bilinear for f32 {
    fn bilinear(p00: f32, p10: f32, p01: f32, p11: f32, ax: f32, ay: f32) -> f32 {
        lerp2(p00, p10, p01, p11, ax, ay)
    }
}

impl Bilinear for u8 {
    fn bilinear(p00: u8, p10: u8, p01: u8, p11: u8, ax: f32, ay: f32) -> u8 {
        lerp2(p00 as f32, p10 as f32, p01 as f32, p11 as f32, ax, ay).round().clamp(0.0, 255.0) as u8
    }
}

impl Bilinear for [u8; 3] {
    fn bilinear(p00: Self, p10: Self, p01: Self, p11: Self, ax: f32, ay: f32) -> Self {
        std::array::from_fn(|c| u8::bilinear(p00[c], p10[c], p01[c], p11[c], ax, ay))
    }
}

/// Per-output-pixel source coordinates (pixels of the source image; NaN where unmapped).
#[derive(Clone, Debug, PartialEq)]
pub struct RemapTable {
    width: usize,
    height: usize,
    map: Vec<[f32; 2]>,
}

/// Bilinear sample of `src` at `(x, y)`; `None` outside `[-0.5, size - 0.5]`.
fn sample<T: Bilinear>(src: &Image<T>, x: f32, y: f32) -> Option<T> {
    let (w, h) = (src.width(), src.height());
    if !(x >= -0.5 && y >= -0.5 && x <= w as f32 - 0.5 && y <= h as f32 - 0.5) {
        return None;
    }
    let corner = |v: f32, n: usize| {
        let v = v.clamp(0.0, (n - 1) as f32);
        let i0 = (v.floor() as usize).min(n.saturating_sub(2));
        let i1 = (i0 + 1).min(n - 1);
        (i0, i1, v - i0 as f32)
    };
    let (x0, x1, ax) = corner(x, w);
    let (y0, y1, ay) = corner(y, h);
    let (r0, r1) = (src.row(y0), src.row(y1));
    Some(T::bilinear(r0[x0], r0[x1], r1[x0], r1[x1], ax, ay))
}

impl RemapTable {
    /// Output size `(width, height)` in pixels.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Source coordinates for output pixel `(x, y)`, `None` where unmapped or out of range.
    pub fn source(&self, x: usize, y: usize) -> Option<Vector2<f64>> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let [sx, sy] = self.map[y * self.width + x];
        sx.is_finite().then(|| Vector2::new(sx as f64, sy as f64))
    }

    /// Resamples `src` bilinearly; output pixels whose source is unmapped or off `src` get `fill`.
    pub fn apply<T: Bilinear>(&self, src: &Image<T>, fill: T) -> Image<T> {
        let mut out = Image::filled(self.width, self.height, fill);
        if src.width() == 0 || src.height() == 0 || self.width == 0 {
            return out;
        }
        out.as_mut_slice().par_chunks_mut(self.width).zip(self.map.par_chunks(self.width)).for_each(
            |(row, map_row)| {
                for (px, &[sx, sy]) in row.iter_mut().zip(map_row) {
                    if let Some(v) = sample(src, sx, sy) {
                        *px = v;
                    }
                }
            },
        );
        out
    }
}

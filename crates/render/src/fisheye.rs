//! Fisheye cameras (equidistant and Kannala–Brandt) and their renders from cube faces.
//!
//! The rasterizer is pinhole, so a fisheye image is assembled from up to six 90° pinhole views
//! sharing the camera centre (the faces of a cube around it, in the camera frame): every fisheye
//! pixel looks up its ray's colour bilinearly in the face the ray leaves through. Each face is
//! rendered only over the part the fisheye needs, at a focal length above the fisheye's
//! sharpest resolution, so the result is as sharp as a direct render.

use markerless_image::RgbImage;
use nalgebra::{Isometry3, Point2, UnitQuaternion, Vector3};
use rayon::prelude::*;

use crate::projection::{Pinhole, Projection, ProjectionError};
use crate::render::{render_with_radiance, Scene};
use crate::shade::to_srgb8;
use crate::shadow::face_rotation;

/// A fisheye lens `r = f·θd`, `θd = θ(1 + k1θ² + k2θ⁴ + k3θ⁶ + k4θ⁸)` (Kannala–Brandt; all
/// `k = 0` is the equidistant `r = f·θ`), θ the angle to the optical axis (rad), r the image
/// radius (px) from the principal point. Rays beyond `max_theta` are not imaged (black).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fisheye {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Focal length (px per radian of θd).
    pub f: f64,
    /// Principal point x (px).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
    /// Kannala–Brandt coefficients `[k1, k2, k3, k4]`.
    pub k: [f64; 4],
    /// Largest imaged angle to the axis (rad); π/2 for a 180° lens.
    pub max_theta: f64,
}

impl Fisheye {
    /// Validated fisheye intrinsics; θd must increase up to `max_theta` (invertible lens).
    pub fn new(
        width: usize,
        height: usize,
        f: f64,
        cx: f64,
        cy: f64,
        k: [f64; 4],
        max_theta: f64,
    ) -> Result<Self, ProjectionError> {
        Pinhole::new(width, height, f, f, cx, cy)?;
        let lens = Self { width, height, f, cx, cy, k, max_theta };
        let monotone = (0..=200).all(|i| lens.theta_d_slope(max_theta * i as f64 / 200.0) > 0.0);
        if !(k.iter().all(|v| v.is_finite())
            && max_theta > 0.0
            && max_theta < std::f64::consts::PI
            && monotone)
        {
            return Err(ProjectionError::BadIntrinsics { fx: f, fy: f, cx, cy });
        }
        Ok(lens)
    }

    /// Distorted angle θd(θ) (rad).
    pub fn theta_d(&self, theta: f64) -> f64 {
        let t2 = theta * theta;
        let k = &self.k;
        theta * (1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3]))))
    }

    fn theta_d_slope(&self, theta: f64) -> f64 {
        let t2 = theta * theta;
        let k = &self.k;
        1.0 + t2 * (3.0 * k[0] + t2 * (5.0 * k[1] + t2 * (7.0 * k[2] + t2 * 9.0 * k[3])))
    }

    /// Image radius (px) of the image circle's edge, f·θd(max_theta).
    pub fn circle_radius(&self) -> f64 {
        self.f * self.theta_d(self.max_theta)
    }
}

impl Projection for Fisheye {
    fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    fn project(&self, p: &Vector3<f64>) -> Option<Point2<f64>> {
        let rxy = p.x.hypot(p.y);
        let theta = rxy.atan2(p.z);
        if theta > self.max_theta {
            return None;
        }
        if rxy == 0.0 {
            return Some(Point2::new(self.cx, self.cy));
        }
        let r = self.f * self.theta_d(theta) / rxy;
        Some(Point2::new(self.cx + r * p.x, self.cy + r * p.y))
    }

    fn ray(&self, q: &Point2<f64>) -> Option<Vector3<f64>> {
        let (dx, dy) = (q.x - self.cx, q.y - self.cy);
        let target = dx.hypot(dy) / self.f;
        if target > self.theta_d(self.max_theta) {
            return None;
        }
        // θd is increasing on [0, max_theta]: Newton steps kept inside a shrinking bracket.
        let (mut lo, mut hi, mut theta) = (0.0, self.max_theta, target.min(self.max_theta));
        for _ in 0..60 {
            let f = self.theta_d(theta) - target;
            if f.abs() < 1e-14 {
                break;
            }
            if f > 0.0 {
                hi = theta;
            } else {
                lo = theta;
            }
            let next = theta - f / self.theta_d_slope(theta);
            theta = if next > lo && next < hi { next } else { 0.5 * (lo + hi) };
        }
        let rxy = dx.hypot(dy);
        if rxy == 0.0 {
            return Some(Vector3::z());
        }
        let s = theta.sin() / rxy;
        Some(Vector3::new(dx * s, dy * s, theta.cos()))
    }
}

/// Where one target pixel takes its colour: a face and a pixel in that face's cropped render.
#[derive(Debug, Clone, Copy)]
struct Lookup {
    face: u8,
    at: Point2<f32>,
}

/// One cube face, cropped to the pixels some target ray needs.
#[derive(Debug, Clone)]
struct Face {
    /// face_from_camera rotation.
    rotation: UnitQuaternion<f64>,
    /// The cropped face camera.
    camera: Pinhole,
}

/// Renders any projection (a fisheye) from cube faces; the ray table is built once per camera.
#[derive(Debug, Clone)]
pub struct CubeRenderer {
    size: (usize, usize),
    faces: Vec<Face>,
    /// Per target pixel, row-major; `None` outside the camera's domain (black).
    lookups: Vec<Option<Lookup>>,
}

/// Face pixels kept around the needed region, so bilinear lookups stay inside.
const CROP_MARGIN: f64 = 2.0;

impl CubeRenderer {
    /// Prepares renders of `camera` from cube faces of `face_size` pixels a side (90° each).
    pub fn new(camera: &dyn Projection, face_size: usize) -> Self {
        let (w, h) = camera.size();
        let n = face_size.max(4);
        let half = (n as f64 - 1.0) / 2.0;
        let focal = half;
        let rotations: Vec<UnitQuaternion<f64>> = (0..6).map(face_rotation).collect();
        let face_pixel = |d: &Vector3<f64>| -> (usize, Point2<f64>) {
            let (ax, ay, az) = (d.x.abs(), d.y.abs(), d.z.abs());
            let k = if ax >= ay && ax >= az {
                usize::from(d.x < 0.0)
            } else if ay >= az {
                2 + usize::from(d.y < 0.0)
            } else {
                4 + usize::from(d.z < 0.0)
            };
            let q = rotations[k] * d;
            (k, Point2::new(focal * q.x / q.z + half, focal * q.y / q.z + half))
        };
        let rays: Vec<Option<(usize, Point2<f64>)>> = (0..w * h)
            .into_par_iter()
            .map(|i| camera.ray(&Point2::new((i % w) as f64, (i / w) as f64)).map(|d| face_pixel(&d)))
            .collect();
        // Bounding box of the needed face pixels.
        let mut bbox = [[f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY]; 6];
        for (k, q) in rays.iter().flatten() {
            let b = &mut bbox[*k];
            *b = [b[0].min(q.x), b[1].min(q.y), b[2].max(q.x), b[3].max(q.y)];
        }
        let mut faces = Vec::new();
        let mut index = [u8::MAX; 6];
        let mut origin = [(0.0, 0.0); 6];
        for k in 0..6 {
            let [x0, y0, x1, y1] = bbox[k];
            if x0 > x1 {
                continue;
            }
            let lo = |v: f64| (v - CROP_MARGIN).floor().clamp(0.0, n as f64 - 1.0);
            let hi = |v: f64| (v + CROP_MARGIN).ceil().clamp(0.0, n as f64 - 1.0);
            let (ox, oy) = (lo(x0), lo(y0));
            let (cw, ch) = ((hi(x1) - ox) as usize + 1, (hi(y1) - oy) as usize + 1);
            let camera =
                Pinhole::new(cw, ch, focal, focal, half - ox, half - oy).expect("face intrinsics are valid");
            index[k] = faces.len() as u8;
            origin[k] = (ox, oy);
            faces.push(Face { rotation: rotations[k], camera });
        }
        let lookups = rays
            .iter()
            .map(|r| {
                r.map(|(k, q)| Lookup {
                    face: index[k],
                    at: Point2::new((q.x - origin[k].0) as f32, (q.y - origin[k].1) as f32),
                })
            })
            .collect();
        Self { size: (w, h), faces, lookups }
    }

    /// Number of cube faces a render draws (6 at most; 5 for a 180° fisheye).
    pub fn face_count(&self) -> usize {
        self.faces.len()
    }

    /// Renders `scene` seen by the camera at `cam_from_world`; pixels outside the camera's
    /// domain are black.
    pub fn render(&self, scene: &Scene, cam_from_world: &Isometry3<f64>) -> RgbImage {
        let faces: Vec<Vec<[f32; 3]>> = self
            .faces
            .iter()
            .map(|f| {
                let face_from_world =
                    Isometry3::from_parts(nalgebra::Translation3::identity(), f.rotation) * cam_from_world;
                render_with_radiance(scene, &f.camera, &face_from_world, None).1
            })
            .collect();
        let (w, h) = self.size;
        let mut out = RgbImage::filled(w, h, [0, 0, 0]);
        out.as_mut_slice().par_chunks_mut(w).zip(self.lookups.par_chunks(w)).for_each(|(row, lookups)| {
            for (px, l) in row.iter_mut().zip(lookups) {
                if let Some(l) = l {
                    let face = &self.faces[l.face as usize].camera;
                    *px = linear_bilinear(&faces[l.face as usize], face.width, face.height, &l.at)
                        .map(to_srgb8);
                }
            }
        });
        out
    }
}

/// Bilinear sample of a row-major linear-RGB image of `w` × `h` at pixel coordinates (clamped
/// at the border): resampling in linear light keeps a tiny, very bright lamp saturated.
fn linear_bilinear(img: &[[f32; 3]], w: usize, h: usize, q: &Point2<f32>) -> [f32; 3] {
    let x = q.x.clamp(0.0, (w - 1) as f32);
    let y = q.y.clamp(0.0, (h - 1) as f32);
    let (x0, y0) = (x as usize, y as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (ax, ay) = (x - x0 as f32, y - y0 as f32);
    let at = |x: usize, y: usize| img[y * w + x];
    let (p00, p10, p01, p11) = (at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1));
    std::array::from_fn(|c| {
        let top = p00[c] * (1.0 - ax) + p10[c] * ax;
        let bottom = p01[c] * (1.0 - ax) + p11[c] * ax;
        top * (1.0 - ay) + bottom * ay
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fisheye_rays_round_trip_and_keep_r_equal_f_theta_d() {
        for k in [[0.0; 4], [-0.03, 0.004, -0.001, 0.0002]] {
            let lens = Fisheye::new(512, 512, 160.0, 255.5, 255.5, k, std::f64::consts::FRAC_PI_2).unwrap();
            for (theta, phi) in [(0.0f64, 0.0f64), (0.3, 1.0), (1.0, -2.0), (1.5, 3.0)] {
                let d = Vector3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos());
                let q = lens.project(&d).unwrap();
                let r = (q.x - 255.5).hypot(q.y - 255.5);
                assert!((r - 160.0 * lens.theta_d(theta)).abs() < 1e-9);
                let back = lens.ray(&q).unwrap().normalize();
                assert!((back - d).norm() < 1e-9, "{theta} {phi}: {back:?}");
            }
            assert!(lens.project(&Vector3::new(1.0, 0.0, -0.1)).is_none());
            assert!(lens.ray(&Point2::new(0.0, 0.0)).is_none());
        }
        assert!(Fisheye::new(64, 64, 20.0, 31.5, 31.5, [-1.0, 0.0, 0.0, 0.0], 1.5).is_err());
    }

    #[test]
    fn a_lamp_at_known_angles_renders_at_r_equal_f_theta_d_and_black_outside_the_circle() {
        use crate::material::Material;
        use crate::mesh::Mesh;
        use crate::render::Object;
        use crate::shade::Lighting;
        // Small bright spheres 3 m from a fisheye at the origin looking along +z, at incidence
        // angles 20°, 55° and 85°: the centroid of each saturated blob sits at r = f·θd.
        let cases = [(20f64, 0.4f64), (55.0, 2.0), (85.0, -1.9)];
        let objects = cases
            .iter()
            .map(|&(deg, phi)| {
                let t = deg.to_radians();
                let c = Vector3::new(t.sin() * phi.cos(), t.sin() * phi.sin(), t.cos()) * 3.0;
                Object {
                    mesh: Mesh::sphere(c.cast::<f32>().into(), 0.06, 12),
                    material: Material::Emissive([50.0; 3]),
                }
            })
            .collect();
        let scene = Scene { objects, lighting: Lighting::indoor([0.0; 3], Vec::new()) };
        for k in [[0.0; 4], [-0.012, 0.004, -0.0006, 0.00003]] {
            let lens = Fisheye::new(256, 256, 78.0, 127.5, 127.5, k, std::f64::consts::FRAC_PI_2).unwrap();
            let renderer = CubeRenderer::new(&lens, 200);
            assert_eq!(renderer.face_count(), 5);
            let img = renderer.render(&scene, &Isometry3::identity());
            for &(deg, phi) in &cases {
                let theta = deg.to_radians();
                let r = lens.f * lens.theta_d(theta);
                let expect = Point2::new(127.5 + r * phi.cos(), 127.5 + r * phi.sin());
                // Intensity-weighted centroid within 6 px of the expected spot.
                let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
                for y in 0..256 {
                    for x in 0..256 {
                        let (dx, dy) = (x as f64 - expect.x, y as f64 - expect.y);
                        if dx.hypot(dy) < 6.0 {
                            let v = img.get(x, y)[0] as f64;
                            (sx, sy, sw) = (sx + v * x as f64, sy + v * y as f64, sw + v);
                        }
                    }
                }
                assert!(sw > 0.0, "{deg}°: nothing rendered");
                let got = Point2::new(sx / sw, sy / sw);
                assert!((got - expect).norm() < 0.35, "{deg}° {k:?}: {got:?} vs {expect:?}");
                let centre = img.get(expect.x.round() as usize, expect.y.round() as usize);
                assert_eq!(centre, [255; 3], "{deg}°: not saturated");
            }
            // Outside the image circle (r > f·π/2 ≈ 122 px): black.
            assert_eq!(img.get(2, 2), [0; 3]);
        }
    }
}

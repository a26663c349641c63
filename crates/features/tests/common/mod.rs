//! Shared fixtures: the real images of `../shared/data`, exactly known warps of them, and the
//! calibrated Middlebury ring.

#![allow(dead_code)]

use markerless_geom::{Camera, Se3};
use markerless_image::{load_gray, sample_bilinear, GrayF32Image, Image};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};

/// The shared data folder, seen from this crate.
pub const DATA: &str = "../../../shared/data";

/// `DATA/rel`; panics naming the missing path when the shared data folder is absent.
pub fn data(rel: &str) -> PathBuf {
    let p = Path::new(DATA).join(rel);
    assert!(
        p.exists(),
        "{} missing: the tests need the project's shared data folder beside the repo (CI has it)",
        p.display()
    );
    p
}

/// A grey image as 0–255 floats.
pub fn gray(path: &Path) -> GrayF32Image {
    load_gray(path).unwrap().to_f32()
}

/// A 2-D similarity `p ↦ A p + t` in pixels.
#[derive(Clone, Copy, Debug)]
pub struct Similarity {
    pub a: [[f32; 2]; 2],
    pub t: [f32; 2],
    pub scale: f32,
    pub angle: f32,
}

impl Similarity {
    /// Rotation by `angle` (radians, +x towards +y) and scaling by `scale` about `centre`.
    pub fn about(angle: f32, scale: f32, centre: [f32; 2]) -> Self {
        let (c, s) = (scale * angle.cos(), scale * angle.sin());
        let a = [[c, -s], [s, c]];
        let t = [centre[0] - c * centre[0] + s * centre[1], centre[1] - s * centre[0] - c * centre[1]];
        Self { a, t, scale, angle }
    }

    pub fn apply(&self, p: [f32; 2]) -> [f32; 2] {
        [
            self.a[0][0] * p[0] + self.a[0][1] * p[1] + self.t[0],
            self.a[1][0] * p[0] + self.a[1][1] * p[1] + self.t[1],
        ]
    }

    pub fn inverse_apply(&self, q: [f32; 2]) -> [f32; 2] {
        let [[a, b], [c, d]] = self.a;
        let det = a * d - b * c;
        let (x, y) = (q[0] - self.t[0], q[1] - self.t[1]);
        [(d * x - b * y) / det, (-c * x + a * y) / det]
    }
}

/// `img` seen after the motion: pixel `q` shows `img` at `motion⁻¹(q)` (bilinear; 0 outside).
/// Downscaling (`scale < 1`) first blurs the source so the result is not aliased.
pub fn warp(img: &GrayF32Image, motion: &Similarity) -> GrayF32Image {
    let src = if motion.scale < 1.0 {
        let sigma = 0.5 * (1.0 / (motion.scale * motion.scale) - 1.0).sqrt();
        markerless_image::gaussian_blur(img, sigma.max(0.1)).unwrap()
    } else {
        img.clone()
    };
    Image::from_fn(img.width(), img.height(), |x, y| {
        let p = motion.inverse_apply([x as f32, y as f32]);
        sample_bilinear(&src, p[0], p[1]).unwrap_or(0.0)
    })
}

/// Is `p` at least `margin` pixels inside a `w × h` image?
pub fn inside(p: [f32; 2], w: usize, h: usize, margin: f32) -> bool {
    p[0] >= margin && p[1] >= margin && p[0] <= w as f32 - 1.0 - margin && p[1] <= h as f32 - 1.0 - margin
}

/// One calibrated view: image file, camera, `cam_from_world`.
pub type View = (PathBuf, Camera, Se3);

/// Every view of a Middlebury ring, e.g. `"templeSparseRing/templeSR"`.
pub fn ring(prefix: &str) -> Vec<View> {
    let par = data(&format!("middlebury_mview/{prefix}_par.txt"));
    let dir = par.parent().unwrap().to_owned();
    let text = std::fs::read_to_string(&par).unwrap();
    let mut lines = text.lines();
    let n: usize = lines.next().unwrap().trim().parse().unwrap();
    lines
        .take(n)
        .map(|line| {
            let mut it = line.split_whitespace();
            let name = it.next().unwrap();
            let v: Vec<f64> = it.map(|s| s.parse().unwrap()).collect();
            let camera = Camera::pinhole(640, 480, v[0], v[4], v[2], v[5]).unwrap();
            let r = Matrix3::from_row_slice(&v[9..18]);
            let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
            (dir.join(name), camera, Se3::new(rotation, Vector3::new(v[18], v[19], v[20])))
        })
        .collect()
}

/// `K⁻¹` of a pinhole camera.
pub fn k_inverse(c: &Camera) -> Matrix3<f64> {
    let ((fx, fy), (cx, cy)) = (c.focal(), c.principal_point());
    Matrix3::new(fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0).try_inverse().unwrap()
}

/// Ground-truth fundamental matrix (`x2ᵀ F x1 = 0`) and `cam2_from_cam1` of two views.
pub fn true_geometry(v1: &View, v2: &View) -> (Matrix3<f64>, Se3) {
    let rel = v2.2 * v1.2.inverse();
    let r = rel.rotation.to_rotation_matrix().into_inner();
    let e = markerless_geom::lie::hat(&rel.translation) * r;
    let f = k_inverse(&v2.1).transpose() * e * k_inverse(&v1.1);
    (f, rel)
}

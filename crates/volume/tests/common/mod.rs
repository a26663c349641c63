//! Rendered test piles with exact ground truth: height-field gravel piles on textured ground,
//! a walk of keyframes around one of them, and sparse points sampled on the true surface.

use markerless_geom::Camera;
use markerless_render::{render, Lighting, Material, Mesh, Object, Pinhole, Scene};
use markerless_volume::{View, Views};
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// A pile: h = height · (1 − s²) with s the elliptic, lobed normalised radius (toe slope
/// 2·height/radius, near the angle of repose for the test piles).
#[derive(Clone, Copy, Debug)]
pub struct Pile {
    pub centre: [f64; 2],
    pub height: f64,
    pub radii: [f64; 2],
    pub yaw: f64,
    /// Amplitudes and phases of the cos(2θ) and cos(3θ) lobes of the radius.
    pub lobes: [(f64, f64); 2],
}

impl Pile {
    pub fn h(&self, x: f64, y: f64) -> f64 {
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        let (c, s) = (self.yaw.cos(), self.yaw.sin());
        let (u, v) = ((c * dx + s * dy) / self.radii[0], (-s * dx + c * dy) / self.radii[1]);
        let th = v.atan2(u);
        let scale = 1.0
            + self.lobes[0].0 * (2.0 * th + self.lobes[0].1).cos()
            + self.lobes[1].0 * (3.0 * th + self.lobes[1].1).cos();
        let s2 = (u * u + v * v) / (scale * scale);
        if s2 >= 1.0 {
            0.0
        } else {
            self.height * (1.0 - s2)
        }
    }

    pub fn extent(&self) -> f64 {
        self.radii[0].max(self.radii[1]) * (1.0 + self.lobes[0].0.abs() + self.lobes[1].0.abs())
    }
}

/// The height-field mesh of a pile (spacing `step`) and its exact volume (m³).
fn pile_mesh(p: &Pile, step: f64) -> (Mesh, f64) {
    let e = p.extent() + step;
    let n = (2.0 * e / step).ceil() as usize + 1;
    let at = |i: usize, j: usize| (p.centre[0] - e + i as f64 * step, p.centre[1] - e + j as f64 * step);
    let h: Vec<f64> = (0..n * n)
        .map(|k| {
            let (x, y) = at(k % n, k / n);
            p.h(x, y)
        })
        .collect();
    let mut pos = Vec::with_capacity(n * n);
    let mut nrm = Vec::with_capacity(n * n);
    for k in 0..n * n {
        let (i, j) = (k % n, k / n);
        let (x, y) = at(i, j);
        pos.push(Point3::new(x as f32, y as f32, h[k] as f32));
        let hx = (h[j * n + (i + 1).min(n - 1)] - h[j * n + i.saturating_sub(1)]) / (2.0 * step);
        let hy = (h[(j + 1).min(n - 1) * n + i] - h[j.saturating_sub(1) * n + i]) / (2.0 * step);
        nrm.push(Vector3::new(-hx, -hy, 1.0).normalize().cast::<f32>());
    }
    let mut tris = Vec::new();
    let mut volume = 0.0;
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let q = [j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i];
            for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
                let m = t.iter().map(|&k| h[k]).sum::<f64>() / 3.0;
                if t.iter().any(|&k| h[k] > 0.0) {
                    volume += 0.5 * step * step * m;
                    tris.push(t.map(|k| k as u32));
                }
            }
        }
    }
    (Mesh::new(pos, nrm, tris).unwrap(), volume)
}

/// A walk around `centre` at radius `radius` (m), eye height 1.6 m, `frac` of a full circle.
pub struct Walk {
    pub centre: [f64; 2],
    pub radius: f64,
    pub look_height: f64,
    pub frac: f64,
    pub keyframes: usize,
}

pub fn look_at(eye: Vector3<f64>, target: Vector3<f64>) -> Isometry3<f64> {
    let f = (target - eye).normalize();
    let right = f.cross(&Vector3::z()).normalize();
    let down = f.cross(&right);
    let r = Matrix3::from_rows(&[right.transpose(), down.transpose(), f.transpose()]);
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Isometry3::from_parts(Translation3::from(-(rot * eye)), rot)
}

/// The test camera: 256×192, 65° horizontal field of view.
pub fn camera() -> (Camera, Pinhole) {
    let (w, h, f) = (256usize, 192usize, 200.0);
    let cx = (w as f64 - 1.0) / 2.0;
    let cy = (h as f64 - 1.0) / 2.0;
    (Camera::pinhole(w as u32, h as u32, f, f, cx, cy).unwrap(), Pinhole::new(w, h, f, f, cx, cy).unwrap())
}

/// Renders the scene along the walk; returns the views (true poses, sparse points sampled on
/// the true surface with 5 mm noise, scale σ 0.3 %) and each pile's exact volume.
#[allow(dead_code)]
pub fn scene(piles: &[Pile], walk: &Walk, seed: u64) -> (Views, Vec<f64>) {
    let gravel = |i: usize| Material::Gravel { stone_size: 0.3, seed: seed as u32 + 11 * i as u32 };
    scene_with(piles, walk, seed, Material::Ground { seed: seed as u32 }, gravel)
}

/// [`scene`] with the given ground material and pile materials (by pile index).
#[allow(dead_code)]
pub fn scene_with(
    piles: &[Pile],
    walk: &Walk,
    seed: u64,
    ground: Material,
    pile_material: impl Fn(usize) -> Material,
) -> (Views, Vec<f64>) {
    let (cam, pin) = camera();
    let mut objects = vec![Object {
        mesh: Mesh::ground_grid(walk.centre[0] as f32, walk.centre[1] as f32, 40.0, 0.0, 20),
        material: ground,
    }];
    let mut truth = Vec::new();
    for (i, p) in piles.iter().enumerate() {
        let (mesh, v) = pile_mesh(p, 0.05);
        objects.push(Object { mesh, material: pile_material(i) });
        truth.push(v);
    }
    let sc = Scene { objects, lighting: Lighting::default() };
    let poses: Vec<Isometry3<f64>> = (0..walk.keyframes)
        .map(|k| {
            let t = walk.frac * std::f64::consts::TAU * k as f64 / walk.keyframes as f64;
            let eye = Vector3::new(
                walk.centre[0] + walk.radius * t.cos(),
                walk.centre[1] + walk.radius * t.sin(),
                1.6,
            );
            look_at(eye, Vector3::new(walk.centre[0], walk.centre[1], walk.look_height))
        })
        .collect();
    let views: Vec<View> = poses
        .par_iter()
        .map(|pose| View { image: render(&sc, &pin, pose), cam_from_world: (*pose).into() })
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let reach = walk.radius + 2.0;
    let points = (0..1500)
        .map(|_| {
            let (r, t) = (reach * rng.gen::<f64>().sqrt(), rng.gen_range(0.0..std::f64::consts::TAU));
            let (x, y) = (walk.centre[0] + r * t.cos(), walk.centre[1] + r * t.sin());
            let h = piles.iter().map(|p| p.h(x, y)).fold(0.0, f64::max);
            Vector3::new(x, y, h + 0.005 * (rng.gen::<f64>() - 0.5) * 3.46)
        })
        .collect();
    (Views { camera: cam, views, points, gravity_up: Vector3::z(), scale_rel_sigma: 0.003 }, truth)
}

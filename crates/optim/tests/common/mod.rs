//! Synthetic scenes with exact ground truth for the optimiser tests.
#![allow(dead_code)]

use markerless_optim::rotation::rotate;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Cameras on a ring around the origin looking at it, points in a cube, pinhole intrinsics.
pub struct Scene {
    /// cam_from_world poses `[ω, t]`.
    pub poses: Vec<[f64; 6]>,
    /// World points.
    pub points: Vec<[f64; 3]>,
    /// `[fx, fy, cx, cy, k1, k2, p1, p2, k3]`.
    pub intrinsics: [f64; 9],
    /// (camera, point, noisy pixel).
    pub observations: Vec<(usize, usize, [f64; 2])>,
}

/// Angle-axis of the rotation whose rows are the camera axes (x right, y down, z forward)
/// looking from `centre` at the origin.
fn look_at(centre: [f64; 3]) -> [f64; 6] {
    let z = normalize([-centre[0], -centre[1], -centre[2]]);
    let up = [0.0, 0.0, 1.0];
    let x = normalize(cross(z, up));
    let y = cross(z, x);
    let r = [x, y, z];
    let w = log_rotation(&r);
    let rc = rotate(&w, &centre);
    [w[0], w[1], w[2], -rc[0], -rc[1], -rc[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn normalize(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

/// Angle-axis of a rotation matrix (angle below π).
fn log_rotation(r: &[[f64; 3]; 3]) -> [f64; 3] {
    let c = ((r[0][0] + r[1][1] + r[2][2] - 1.0) / 2.0).clamp(-1.0, 1.0);
    let theta = c.acos();
    let v = [r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]];
    let k = if theta < 1e-9 { 0.5 } else { theta / (2.0 * theta.sin()) };
    [v[0] * k, v[1] * k, v[2] * k]
}

/// Camera-frame point of world point `x` under `pose`.
pub fn to_camera(pose: &[f64], x: &[f64]) -> [f64; 3] {
    let p = rotate(&pose[..3], x);
    [p[0] + pose[3], p[1] + pose[4], p[2] + pose[5]]
}

/// Pinhole projection without distortion.
pub fn project(k: &[f64; 9], pose: &[f64], x: &[f64]) -> [f64; 2] {
    let p = to_camera(pose, x);
    [k[0] * p[0] / p[2] + k[2], k[1] * p[1] / p[2] + k[3]]
}

impl Scene {
    /// `n_cams` cameras at radius 6, `n_points` points in [−1.5, 1.5]³, pixel noise `sigma`.
    pub fn ring(n_cams: usize, n_points: usize, sigma: f64, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let poses: Vec<[f64; 6]> = (0..n_cams)
            .map(|i| {
                let a = i as f64 / n_cams as f64 * std::f64::consts::TAU * 0.6;
                look_at([6.0 * a.cos(), 6.0 * a.sin(), 1.0 + 0.3 * (i % 3) as f64])
            })
            .collect();
        let points: Vec<[f64; 3]> = (0..n_points)
            .map(|_| [rng.gen_range(-1.5..1.5), rng.gen_range(-1.5..1.5), rng.gen_range(-1.5..1.5)])
            .collect();
        let intrinsics = [600.0, 610.0, 320.0, 240.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        Self { poses, points, intrinsics, observations: Vec::new() }.with_noise(sigma, seed)
    }

    /// The same scene observed again with a fresh draw of pixel noise `sigma` (seeded).
    pub fn with_noise(mut self, sigma: f64, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let noise = Normal::new(0.0, sigma).unwrap();
        self.observations.clear();
        for (c, pose) in self.poses.iter().enumerate() {
            for (j, x) in self.points.iter().enumerate() {
                let uv = project(&self.intrinsics, pose, x);
                self.observations.push((
                    c,
                    j,
                    [uv[0] + noise.sample(&mut rng), uv[1] + noise.sample(&mut rng)],
                ));
            }
        }
        self
    }
}

/// Adds uniform noise in ±`amount` to every value.
pub fn perturb<const N: usize>(values: &[[f64; N]], amount: f64, seed: u64) -> Vec<[f64; N]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    values.iter().map(|v| v.map(|x| x + rng.gen_range(-amount..amount))).collect()
}

/// Root mean square of the distances between corresponding points.
pub fn rms_distance(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    let s: f64 = a.iter().zip(b).map(|(p, q)| (0..3).map(|i| (p[i] - q[i]).powi(2)).sum::<f64>()).sum();
    (s / a.len() as f64).sqrt()
}

/// `../shared/data/<rel>` seen from this crate; panics naming the path when the project's
/// shared data folder is missing (a test on real data must not pass without it).
pub fn shared_data(rel: &str) -> std::path::PathBuf {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data").join(rel);
    assert!(
        p.exists(),
        "{} missing: the tests need the project's shared data folder beside the repo (CI has it)",
        p.display()
    );
    p
}

//! Shared helpers for the integration tests: seeded random rotations, poses and scenes.
#![allow(dead_code)]

use markerless_geom::{so3_exp, Se3};
use nalgebra::{UnitQuaternion, Vector2, Vector3};
use rand::Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// A seeded RNG.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Standard normal 3-vector.
pub fn gauss3(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    Vector3::from_fn(|_, _| StandardNormal.sample(rng))
}

/// Standard normal 2-vector.
pub fn gauss2(rng: &mut ChaCha8Rng) -> Vector2<f64> {
    Vector2::from_fn(|_, _| StandardNormal.sample(rng))
}

/// Uniformly random rotation.
pub fn random_rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    let q = nalgebra::Quaternion::new(
        StandardNormal.sample(rng),
        StandardNormal.sample(rng),
        StandardNormal.sample(rng),
        StandardNormal.sample(rng),
    );
    UnitQuaternion::new_normalize(q)
}

/// Rotation by a random axis and angle of `angle` radians.
pub fn rotation_by(rng: &mut ChaCha8Rng, angle: f64) -> UnitQuaternion<f64> {
    so3_exp(&(gauss3(rng).normalize() * angle))
}

/// Uniform in `[lo, hi)`.
pub fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    rng.gen_range(lo..hi)
}

/// A random `cam_from_world` pose looking at the origin from distance `dist`, with points
/// within a unit ball around the origin in front of it.
pub fn looking_at_origin(rng: &mut ChaCha8Rng, dist: f64) -> Se3 {
    let rotation = random_rotation(rng);
    Se3::new(rotation, Vector3::new(0.0, 0.0, dist))
}

/// Random world points in a ball of `radius` around the origin.
pub fn ball_points(rng: &mut ChaCha8Rng, n: usize, radius: f64) -> Vec<Vector3<f64>> {
    (0..n)
        .map(|_| loop {
            let p = Vector3::new(uniform(rng, -1.0, 1.0), uniform(rng, -1.0, 1.0), uniform(rng, -1.0, 1.0));
            if p.norm() <= 1.0 {
                break p * radius;
            }
        })
        .collect()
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

//! Keyframe-to-keyframe match filtering by a fundamental matrix (7-point RANSAC/MSAC with local
//! optimisation from `markerless-geom`, Sampson distance in pixels).

use markerless_geom::robust::{ransac, FundamentalEstimator, ImageUnits, RansacOptions};
use nalgebra::Vector2;

/// Fewest matches for which the filter runs; with fewer, every match is kept.
pub const MIN_MATCHES: usize = 15;

/// Which of the matches `x1[i] ↔ x2[i]` (pixels of two frames of a `width × height` video) are
/// consistent with one fundamental matrix within `threshold_px` (Sampson distance). `None` when
/// there are fewer than [`MIN_MATCHES`] matches or no model is found (e.g. degenerate motion);
/// then the caller keeps them all. Deterministic for a given `seed`.
pub fn epipolar_inliers(
    x1: &[[f32; 2]],
    x2: &[[f32; 2]],
    (width, height): (usize, usize),
    threshold_px: f32,
    seed: u64,
) -> Option<Vec<bool>> {
    if x1.len() < MIN_MATCHES || x1.len() != x2.len() {
        return None;
    }
    let to_vec =
        |p: &[[f32; 2]]| p.iter().map(|q| Vector2::new(q[0] as f64, q[1] as f64)).collect::<Vec<_>>();
    let (a, b) = (to_vec(x1), to_vec(x2));
    let units = ImageUnits { focal_px: 1.0, width_px: width as f64, height_px: height as f64 };
    let estimator = FundamentalEstimator::new(&a, &b, units).ok()?;
    let options = RansacOptions {
        threshold: threshold_px as f64,
        max_iterations: 2000,
        seed,
        ..RansacOptions::default()
    };
    let result = ransac(&estimator, &options).ok()?;
    let mut keep = vec![false; x1.len()];
    for &i in &result.inliers {
        keep[i] = true;
    }
    Some(keep)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn outliers_of_a_real_two_view_geometry_are_rejected() {
        // Points 4–8 m in front of a 800-px pinhole camera that moves 0.3 m sideways and 0.1 m
        // forward while turning 2°; every fifth match is displaced by 4–20 px.
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (f, cx, cy) = (800.0f32, 320.0f32, 240.0f32);
        let (ang, t) = (0.035f32, [-0.3f32, 0.0, -0.1]);
        let (mut x1, mut x2, mut bad) = (Vec::new(), Vec::new(), Vec::new());
        while x1.len() < 200 {
            let p = [rng.gen_range(-3.0..3.0f32), rng.gen_range(-2.0..2.0f32), rng.gen_range(4.0..8.0f32)];
            // Second camera: rotation about y by `ang`, then translation.
            let q = [
                ang.cos() * p[0] + ang.sin() * p[2] + t[0],
                p[1] + t[1],
                -ang.sin() * p[0] + ang.cos() * p[2] + t[2],
            ];
            let u1 = [f * p[0] / p[2] + cx, f * p[1] / p[2] + cy];
            let mut u2 = [f * q[0] / q[2] + cx, f * q[1] / q[2] + cy];
            let outlier = x1.len() % 5 == 0;
            if outlier {
                let (r, a) = (rng.gen_range(4.0..20.0f32), rng.gen_range(0.0..std::f32::consts::TAU));
                u2 = [u2[0] + r * a.cos(), u2[1] + r * a.sin()];
            }
            x1.push(u1);
            x2.push(u2);
            bad.push(outlier);
        }
        let keep = epipolar_inliers(&x1, &x2, (640, 480), 1.0, 7).expect("a model");
        let kept_good = keep.iter().zip(&bad).filter(|(&k, &b)| k && !b).count();
        let kept_bad = keep.iter().zip(&bad).filter(|(&k, &b)| k && b).count();
        // A point displaced along its epipolar line stays consistent: for shifts of 4–20 px in a
        // random direction about 8 % land within 1 px of the line, so a few of 40 survive.
        assert_eq!(kept_good, 160);
        assert!(kept_bad <= 6, "{kept_bad} of 40 outliers kept");
        assert_eq!(epipolar_inliers(&x1[..10], &x2[..10], (640, 480), 1.0, 7), None);
    }
}

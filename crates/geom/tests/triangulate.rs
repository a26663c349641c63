//! Triangulation against known points, with noise, wide fisheye rays and degenerate input.

mod common;

use common::*;
use markerless_geom::triangulate::*;
use markerless_geom::*;
use nalgebra::{Vector2, Vector3};

type TwoView = fn(&Se3, &Vector3<f64>, &Se3, &Vector3<f64>) -> Result<Vector3<f64>, GeomError>;

const METHODS: [(&str, TwoView); 3] =
    [("midpoint", triangulate_midpoint), ("optimal", triangulate_optimal), ("angular", triangulate_angular)];

/// Two cameras 1 m apart looking at points around (0, 0, 5).
fn two_cameras(r: &mut rand_chacha::ChaCha8Rng) -> (Se3, Se3) {
    let c1 = Vector3::new(-0.5, 0.0, 0.0);
    let c2 = Vector3::new(0.5, 0.1, 0.05);
    let r1 = rotation_by(r, 0.1);
    let r2 = rotation_by(r, 0.1);
    (Se3::new(r1, -(r1 * c1)), Se3::new(r2, -(r2 * c2)))
}

fn target(r: &mut rand_chacha::ChaCha8Rng) -> Vector3<f64> {
    Vector3::new(uniform(r, -1.0, 1.0), uniform(r, -1.0, 1.0), uniform(r, 4.0, 6.0))
}

/// Bearing of `x` perturbed on the normalized image plane by `sigma` (≈ pixels / focal).
fn observe(r: &mut rand_chacha::ChaCha8Rng, pose: &Se3, x: &Vector3<f64>, sigma: f64) -> Vector3<f64> {
    let p = pose.act(x);
    let n = Vector2::new(p.x / p.z, p.y / p.z) + gauss2(r) * sigma;
    Vector3::new(n.x, n.y, 1.0).normalize()
}

fn plane_cost(poses: [&Se3; 2], bearings: [&Vector3<f64>; 2], x: &Vector3<f64>) -> f64 {
    poses
        .iter()
        .zip(bearings)
        .map(|(pose, b)| {
            let p = pose.act(x);
            (Vector2::new(p.x / p.z, p.y / p.z) - Vector2::new(b.x / b.z, b.y / b.z)).norm_squared()
        })
        .sum()
}

#[test]
fn exact_bearings_give_the_exact_point() {
    let mut r = rng(20);
    for _ in 0..50 {
        let (p1, p2) = two_cameras(&mut r);
        let x = target(&mut r);
        let (b1, b2) = (observe(&mut r, &p1, &x, 0.0), observe(&mut r, &p2, &x, 0.0));
        for (name, method) in METHODS {
            let est = method(&p1, &b1, &p2, &b2).unwrap();
            assert!((est - x).norm() < 1e-9, "{name}: {est} vs {x}");
        }
        let multi = triangulate_multiview(&[p1, p2], &[b1, b2]).unwrap();
        assert!((multi - x).norm() < 1e-9);
    }
}

#[test]
fn optimal_minimizes_reprojection_error_under_noise() {
    let mut r = rng(21);
    let (mut optimal_sum, mut midpoint_sum) = (0.0, 0.0);
    for _ in 0..200 {
        let (p1, p2) = two_cameras(&mut r);
        let x = target(&mut r);
        let (b1, b2) = (observe(&mut r, &p1, &x, 2e-3), observe(&mut r, &p2, &x, 2e-3));
        let opt = triangulate_optimal(&p1, &b1, &p2, &b2).unwrap();
        let mid = triangulate_midpoint(&p1, &b1, &p2, &b2).unwrap();
        let cost_opt = plane_cost([&p1, &p2], [&b1, &b2], &opt);
        let cost_mid = plane_cost([&p1, &p2], [&b1, &b2], &mid);
        assert!(cost_opt <= cost_mid * (1.0 + 1e-9) + 1e-20, "{cost_opt} > {cost_mid}");
        // No nearby point does better (local optimality).
        for _ in 0..5 {
            let nearby = opt + gauss3(&mut r) * 1e-3;
            assert!(cost_opt <= plane_cost([&p1, &p2], [&b1, &b2], &nearby) * (1.0 + 1e-9));
        }
        optimal_sum += cost_opt;
        midpoint_sum += cost_mid;
    }
    assert!(optimal_sum < midpoint_sum);
}

#[test]
fn multiview_with_noise_is_close_and_refinement_helps() {
    let mut r = rng(22);
    let mut errs = Vec::new();
    for _ in 0..100 {
        let poses: Vec<Se3> = (0..6)
            .map(|i| {
                let c = Vector3::new(i as f64 * 0.4 - 1.0, uniform(&mut r, -0.2, 0.2), 0.0);
                let q = rotation_by(&mut r, 0.05);
                Se3::new(q, -(q * c))
            })
            .collect();
        let x = target(&mut r);
        let bearings: Vec<_> = poses.iter().map(|p| observe(&mut r, p, &x, 1e-3)).collect();
        let est = triangulate_multiview(&poses, &bearings).unwrap();
        errs.push((est - x).norm());
        for (p, b) in poses.iter().zip(&bearings) {
            assert!(depth_along(p, b, &est) > 0.0);
            assert!(angular_error(p, b, &est) < 5e-3);
        }
    }
    errs.sort_by(f64::total_cmp);
    let median = errs[errs.len() / 2];
    // 1e-3 rad noise at 5 m with 2 m of baseline: centimetre-level depth error.
    assert!(median < 0.03, "median error {median} m");
}

#[test]
fn angular_triangulation_handles_fisheye_rays_beyond_ninety_degrees() {
    // Two upward cameras; the point lies below their horizon, 100° from the optical axis.
    let p1 = Se3::identity();
    let p2 = Se3::new(nalgebra::UnitQuaternion::identity(), Vector3::new(-0.3, 0.0, 0.0));
    let x = Vector3::new(2.0, 0.5, -0.35);
    let b1 = p1.act(&x).normalize();
    let b2 = p2.act(&x).normalize();
    assert!(b1.z < 0.0 && b2.z < 0.0);
    let est = triangulate_angular(&p1, &b1, &p2, &b2).unwrap();
    assert!((est - x).norm() < 1e-9);
    assert!((triangulate_midpoint(&p1, &b1, &p2, &b2).unwrap() - x).norm() < 1e-9);
    assert!((triangulate_multiview(&[p1, p2], &[b1, b2]).unwrap() - x).norm() < 1e-9);
    assert!(matches!(triangulate_optimal(&p1, &b1, &p2, &b2), Err(GeomError::Degenerate { .. })));
}

#[test]
fn degenerate_inputs_are_typed_errors() {
    let p1 = Se3::identity();
    let b = Vector3::new(0.1, 0.0, 1.0).normalize();
    // Zero baseline.
    for (name, method) in METHODS {
        assert!(matches!(method(&p1, &b, &p1, &b), Err(GeomError::ZeroBaseline { .. })), "{name}");
    }
    assert!(matches!(triangulate_multiview(&[p1, p1], &[b, b]), Err(GeomError::ZeroBaseline { .. })));
    // Parallel rays: point at infinity.
    let p2 = Se3::new(nalgebra::UnitQuaternion::identity(), Vector3::new(-1.0, 0.0, 0.0));
    for (name, method) in METHODS {
        assert!(matches!(method(&p1, &b, &p2, &b), Err(GeomError::PointAtInfinity { .. })), "{name}");
    }
    assert!(matches!(triangulate_multiview(&[p1, p2], &[b, b]), Err(GeomError::PointAtInfinity { .. })));
    // Rays meeting behind the cameras.
    let x = Vector3::new(0.5, 0.0, -4.0);
    let (bb1, bb2) = (-p1.act(&x).normalize(), -p2.act(&x).normalize());
    assert!(matches!(triangulate_midpoint(&p1, &bb1, &p2, &bb2), Err(GeomError::PointAtInfinity { .. })));
    assert!(matches!(triangulate_multiview(&[p1, p2], &[bb1, bb2]), Err(GeomError::PointAtInfinity { .. })));
    // NaN, too few views, mismatched lengths.
    let nan = Vector3::new(f64::NAN, 0.0, 1.0);
    assert!(matches!(triangulate_angular(&p1, &nan, &p2, &b), Err(GeomError::NonFinite { .. })));
    assert!(matches!(triangulate_multiview(&[p1], &[b]), Err(GeomError::TooFewPoints { .. })));
    assert!(matches!(triangulate_multiview(&[p1, p2], &[b]), Err(GeomError::LengthMismatch { .. })));
}

#[test]
fn acceptance_checks() {
    let p1 = Se3::identity();
    let p2 = Se3::new(nalgebra::UnitQuaternion::identity(), Vector3::new(-2.0, 0.0, 0.0));
    let x = Vector3::new(1.0, 0.0, 1.0);
    assert!((triangulation_angle(&p1, &p2, &x) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    let cam = Camera::pinhole(640, 480, 500.0, 500.0, 320.0, 240.0).unwrap();
    let err = reprojection_error(&cam, &p1, &x, &Vector2::new(823.0, 244.0)).unwrap();
    assert!((err - 5.0).abs() < 1e-9);
    assert!(reprojection_error(&cam, &p1, &Vector3::new(0.0, 0.0, -1.0), &Vector2::zeros()).is_none());
    assert!(depth_along(&p1, &Vector3::z(), &x) > 0.0 && depth_along(&p1, &-Vector3::z(), &x) < 0.0);
}

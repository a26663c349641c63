//! P3P, EPnP and pose refinement (on points, and on points with the rays of a posed camera)
//! against known poses, with noise, planar scenes, fisheye bearings and degenerate input.

mod common;

use common::*;
use markerless_geom::absolute_pose::*;
use markerless_geom::*;
use nalgebra::Vector3;
use rand_chacha::ChaCha8Rng;

struct Problem {
    pose: Se3,
    bearings: Vec<Vector3<f64>>,
    points: Vec<Vector3<f64>>,
}

/// Camera 6 m from the origin looking at points in a 2 m ball; optional bearing noise (rad).
fn problem(r: &mut ChaCha8Rng, n: usize, sigma: f64) -> Problem {
    let pose = looking_at_origin(r, 6.0);
    let points = ball_points(r, n, 2.0);
    let bearings = points.iter().map(|x| (pose.act(x).normalize() + gauss3(r) * sigma).normalize()).collect();
    Problem { pose, bearings, points }
}

/// Sum of squared tangent-plane residuals of a pose.
fn cost(pose: &Se3, p: &Problem) -> f64 {
    p.bearings
        .iter()
        .zip(&p.points)
        .map(|(b, x)| {
            let (e1, e2) = bearing::tangent_basis(b);
            bearing::tangent_residual(&pose.act(x), &b.normalize(), &e1, &e2).unwrap().0.norm_squared()
        })
        .sum()
}

fn pose_error(a: &Se3, b: &Se3) -> (f64, f64) {
    (rotation_distance(&a.rotation, &b.rotation), (a.centre() - b.centre()).norm())
}

#[test]
fn p3p_contains_the_true_pose() {
    let mut r = rng(40);
    let mut hits = 0;
    let trials = 1000;
    for _ in 0..trials {
        let p = problem(&mut r, 3, 0.0);
        let sols =
            p3p(&[p.bearings[0], p.bearings[1], p.bearings[2]], &[p.points[0], p.points[1], p.points[2]])
                .unwrap();
        assert!(sols.len() <= 4);
        let best = sols
            .iter()
            .map(|s| pose_error(s, &p.pose))
            .fold((f64::INFINITY, f64::INFINITY), |a, b| if b.0 < a.0 { b } else { a });
        if best.0 < 1e-8 && best.1 < 1e-7 {
            hits += 1;
        }
        // Every returned solution explains the three correspondences.
        for s in &sols {
            for (b, x) in p.bearings.iter().zip(&p.points) {
                assert!(angle_between(&s.act(x), b) < 1e-6);
            }
        }
    }
    assert!(hits as f64 >= 0.998 * trials as f64, "true pose found in {hits}/{trials}");
}

#[test]
fn p3p_works_for_fisheye_bearings_behind_the_image_plane() {
    let mut r = rng(41);
    let pose = Se3::identity();
    // Points all around the camera, including z < 0.
    let points = [Vector3::new(3.0, 0.5, -1.0), Vector3::new(-2.0, 1.0, -0.5), Vector3::new(0.5, -2.0, 2.0)];
    let bearings = points.map(|x| pose.act(&x).normalize());
    let sols = p3p(&bearings, &points).unwrap();
    assert!(sols.iter().any(|s| pose_error(s, &pose).0 < 1e-9));
    let _ = &mut r;
}

#[test]
fn p3p_rejects_degenerate_input() {
    let b = [Vector3::z(), Vector3::new(0.1, 0.0, 1.0), Vector3::new(0.0, 0.1, 1.0)];
    let line = [Vector3::zeros(), Vector3::x(), Vector3::x() * 2.0];
    assert!(matches!(p3p(&b, &line), Err(GeomError::Degenerate { .. })));
    let same = [Vector3::x(); 3];
    assert!(matches!(p3p(&b, &same), Err(GeomError::Degenerate { .. })));
    let nan = [Vector3::new(f64::NAN, 0.0, 1.0), b[1], b[2]];
    assert!(matches!(
        p3p(&nan, &[Vector3::x(), Vector3::y(), Vector3::z()]),
        Err(GeomError::NonFinite { .. })
    ));
}

#[test]
fn epnp_exact_noisy_and_planar() {
    let mut r = rng(42);
    for _ in 0..50 {
        let p = problem(&mut r, 10, 0.0);
        let est = epnp(&p.bearings, &p.points).unwrap();
        let (rot, pos) = pose_error(&est, &p.pose);
        assert!(rot < 1e-6 && pos < 1e-5, "exact: {rot} {pos}");
    }
    let mut rots = Vec::new();
    for _ in 0..50 {
        let p = problem(&mut r, 50, 1e-3);
        let est = epnp(&p.bearings, &p.points).unwrap();
        rots.push(pose_error(&est, &p.pose).0);
    }
    rots.sort_by(f64::total_cmp);
    assert!(rots[25] < 3e-3, "median rotation error {} rad at 1 mrad noise", rots[25]);
    // Planar scene: points on z = 0.
    for _ in 0..20 {
        let pose = looking_at_origin(&mut r, 5.0);
        let points: Vec<_> = (0..12)
            .map(|_| Vector3::new(uniform(&mut r, -2.0, 2.0), uniform(&mut r, -2.0, 2.0), 0.0))
            .collect();
        let bearings: Vec<_> = points.iter().map(|x| pose.act(x).normalize()).collect();
        if bearings.iter().any(|b| b.z < 0.05) {
            continue;
        }
        let est = epnp(&bearings, &points).unwrap();
        let (rot, pos) = pose_error(&est, &pose);
        assert!(rot < 1e-6 && pos < 1e-5, "planar: {rot} {pos}");
    }
}

#[test]
fn refinement_reaches_the_noise_floor() {
    let mut r = rng(43);
    let mut before = Vec::new();
    let mut after = Vec::new();
    for _ in 0..30 {
        let p = problem(&mut r, 100, 1e-3);
        let start = Se3::exp(&nalgebra::Vector6::from_iterator((0..6).map(|_| uniform(&mut r, -0.02, 0.02))))
            * p.pose;
        let refined = refine_pose(&start, &p.bearings, &p.points, 20).unwrap();
        // Maximum likelihood: the refined pose explains the noisy data at least as well as the truth.
        assert!(cost(&refined, &p) <= cost(&p.pose, &p) * (1.0 + 1e-9));
        before.push(pose_error(&start, &p.pose).0);
        after.push(pose_error(&refined, &p.pose).0);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(mean(&after) < 2e-3, "refined rotation error {} rad", mean(&after));
    assert!(mean(&after) < 0.2 * mean(&before));
    // Exact data converges to the exact pose.
    let p = problem(&mut r, 20, 0.0);
    let start = Se3::exp(&nalgebra::Vector6::new(0.01, -0.02, 0.01, 0.05, 0.0, -0.03)) * p.pose;
    let refined = refine_pose(&start, &p.bearings, &p.points, 50).unwrap();
    let (rot, pos) = pose_error(&refined, &p.pose);
    assert!(rot < 1e-10 && pos < 1e-9, "{rot} {pos}");
    assert!(matches!(
        refine_pose(&start, &p.bearings[..2], &p.points[..2], 5),
        Err(GeomError::TooFewPoints { .. })
    ));
}

#[test]
fn epnp_rejects_degenerate_input() {
    let b = vec![Vector3::z(); 5];
    let line: Vec<_> = (0..5).map(|i| Vector3::x() * i as f64).collect();
    assert!(matches!(epnp(&b, &line), Err(GeomError::Degenerate { .. })));
    assert!(matches!(epnp(&b[..3], &line[..3]), Err(GeomError::TooFewPoints { .. })));
}

/// What a camera sees of landmarks and of the rays of a second, posed camera.
struct RaysProblem {
    points: Vec<Vector3<f64>>,
    point_bearings: Vec<Vector3<f64>>,
    rays: Vec<Ray>,
    ray_bearings: Vec<Vector3<f64>>,
}

/// A camera at `pose` with `n_points` landmarks and `n_rays` rays of a second camera 25° around
/// the origin (points in a 3 m ball), bearing noise `sigma` (rad) on both cameras.
fn rays_problem(r: &mut ChaCha8Rng, pose: &Se3, n_points: usize, n_rays: usize, sigma: f64) -> RaysProblem {
    // The world turned by 25° about the origin and the camera's vertical: the second camera
    // also looks at the origin, 2.6 m to the side.
    let up = nalgebra::Unit::new_normalize(pose.rotation.inverse() * Vector3::y());
    let other = *pose * Se3::new(nalgebra::UnitQuaternion::from_axis_angle(&up, -0.44), Vector3::zeros());
    let noisy = |r: &mut ChaCha8Rng, v: Vector3<f64>| (v.normalize() + gauss3(r) * sigma).normalize();
    let points = ball_points(r, n_points, 3.0);
    let point_bearings = points.iter().map(|x| noisy(r, pose.act(x))).collect();
    let unseen = ball_points(r, n_rays, 3.0);
    let rays = unseen.iter().map(|x| Ray::of_bearing(&other, &noisy(r, other.act(x)))).collect();
    let ray_bearings = unseen.iter().map(|x| noisy(r, pose.act(x))).collect();
    RaysProblem { points, point_bearings, rays, ray_bearings }
}

#[test]
fn rays_of_a_posed_camera_hold_a_pose_that_few_points_leave_loose() {
    let mut r = rng(44);
    // Exact data: the residuals vanish at the truth, and refinement returns to it from afar.
    let pose = looking_at_origin(&mut r, 6.0);
    let RaysProblem { points, point_bearings: pb, rays, ray_bearings: rb } =
        rays_problem(&mut r, &pose, 4, 40, 0.0);
    assert!(rb.iter().zip(&rays).all(|(b, ray)| ray_residual(&pose, b, ray).unwrap().abs() < 1e-12));
    let start = Se3::exp(&nalgebra::Vector6::new(0.01, -0.02, 0.01, 0.05, 0.0, -0.03)) * pose;
    let refined = refine_pose_with_rays(&start, &pb, &points, &rb, &rays, 0.05, 50).unwrap();
    let (rot, pos) = pose_error(&refined, &pose);
    assert!(rot < 1e-9 && pos < 1e-8, "{rot} {pos}");
    // A ray that meets the bearing only behind the camera has no residual.
    let behind = Ray { origin: rays[0].origin, direction: -rays[0].direction };
    assert!(ray_residual(&pose, &rb[0], &behind).is_none());

    // Noisy: four points alone leave the pose loose; forty rays pin it down, and wrong rays
    // (a quarter of them) beyond the truncation do not pull.
    let (mut loose, mut held) = (Vec::new(), Vec::new());
    for _ in 0..20 {
        let pose = looking_at_origin(&mut r, 6.0);
        let RaysProblem { points, point_bearings: pb, rays, ray_bearings: mut rb } =
            rays_problem(&mut r, &pose, 4, 40, 1e-3);
        for b in rb.iter_mut().step_by(4) {
            *b = (*b + gauss3(&mut r) * 0.05).normalize();
        }
        // Within the truncation of the truth, as a P3P pose the rays agree with is.
        let start =
            Se3::exp(&nalgebra::Vector6::from_iterator((0..6).map(|_| uniform(&mut r, -0.002, 0.002))))
                * pose;
        let alone = refine_pose(&start, &pb, &points, 20).unwrap();
        let both = refine_pose_with_rays(&start, &pb, &points, &rb, &rays, 0.005, 20).unwrap();
        loose.push(pose_error(&alone, &pose).0);
        held.push(pose_error(&both, &pose).0);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    eprintln!("rotation error: points alone {:.4} rad, with rays {:.4} rad", mean(&loose), mean(&held));
    // Measured: 0.0070 rad alone, 0.0032 rad with the rays.
    assert!(mean(&held) < 0.6 * mean(&loose));
    assert!(mean(&held) < 5e-3);
    assert!(matches!(
        refine_pose_with_rays(&start, &pb[..1], &points[..1], &rb[..1], &rays[..1], 0.01, 5),
        Err(GeomError::TooFewPoints { .. })
    ));
    assert!(matches!(
        refine_pose_with_rays(&start, &pb, &points, &rb, &rays, 0.0, 5),
        Err(GeomError::InvalidParameter { name: "threshold", .. })
    ));
}

mod properties {
    use super::*;
    use proptest::prelude::*;

    fn vec3() -> impl Strategy<Value = Vector3<f64>> {
        (-1e3f64..1e3, -1e3f64..1e3, -1e3f64..1e3).prop_map(|(x, y, z)| Vector3::new(x, y, z))
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 200, rng_seed: proptest::test_runner::RngSeed::Fixed(7), ..ProptestConfig::default() })]
        /// Any finite input, degenerate included (zero bearings, rays through the camera,
        /// coincident points), gives a finite pose or an error, never a panic.
        #[test]
        fn refinement_on_rays_never_panics(
            points in proptest::collection::vec((vec3(), vec3()), 0..6),
            rays in proptest::collection::vec((vec3(), vec3(), vec3()), 0..8),
            threshold in 1e-6f64..1.0,
        ) {
            let (pb, xs): (Vec<_>, Vec<_>) = points.into_iter().unzip();
            let (rb, rs): (Vec<_>, Vec<_>) =
                rays.into_iter().map(|(b, o, d)| (b, Ray { origin: o, direction: d })).unzip();
            if let Ok(pose) = refine_pose_with_rays(&Se3::identity(), &pb, &xs, &rb, &rs, threshold, 5) {
                prop_assert!(pose.translation.iter().all(|v| v.is_finite()));
                prop_assert!(pose.rotation.coords.iter().all(|v| v.is_finite()));
            }
        }
    }
}

//! Two-view solvers on synthetic scenes with known relative pose, noise and degeneracies.

mod common;

use common::*;
use markerless_geom::lie::hat;
use markerless_geom::two_view::*;
use markerless_geom::*;
use nalgebra::{Matrix3, Vector2, Vector3};
use rand_chacha::ChaCha8Rng;

struct Scene {
    /// cam2_from_cam1 with unit translation.
    rel: Se3,
    b1: Vec<Vector3<f64>>,
    b2: Vec<Vector3<f64>>,
}

/// `n` points 3–8 m in front of camera 1; camera 2 displaced by a unit baseline and rotated.
fn scene(r: &mut ChaCha8Rng, n: usize) -> Scene {
    let angle = uniform(r, 0.0, 0.5);
    let rot = rotation_by(r, angle);
    let t = gauss3(r).normalize();
    let rel = Se3::new(rot, t);
    let mut b1 = Vec::new();
    let mut b2 = Vec::new();
    while b1.len() < n {
        let x = Vector3::new(uniform(r, -2.0, 2.0), uniform(r, -2.0, 2.0), uniform(r, 3.0, 8.0));
        let y = rel.act(&x);
        if y.z > 0.5 {
            b1.push(x.normalize());
            b2.push(y.normalize());
        }
    }
    Scene { rel, b1, b2 }
}

fn essential_of(rel: &Se3) -> Matrix3<f64> {
    let e = hat(&rel.translation) * rel.rotation.to_rotation_matrix().into_inner();
    e / e.norm()
}

/// Distance between matrices up to sign and scale.
fn projective_distance(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let (a, b) = (a / a.norm(), b / b.norm());
    (a - b).norm().min((a + b).norm())
}

fn k() -> Matrix3<f64> {
    Matrix3::new(800.0, 0.0, 320.0, 0.0, 780.0, 240.0, 0.0, 0.0, 1.0)
}

fn to_pixels(bearings: &[Vector3<f64>], r: &mut ChaCha8Rng, sigma: f64) -> Vec<Vector2<f64>> {
    bearings.iter().map(|b| (k() * (b / b.z)).xy() + gauss2(r) * sigma).collect()
}

fn true_fundamental(rel: &Se3) -> Matrix3<f64> {
    let kinv = k().try_inverse().unwrap();
    kinv.transpose() * essential_of(rel) * kinv
}

#[test]
fn eight_point_fundamental_exact_and_noisy() {
    let mut r = rng(30);
    for _ in 0..20 {
        let s = scene(&mut r, 8);
        let (x1, x2) = (to_pixels(&s.b1, &mut r, 0.0), to_pixels(&s.b2, &mut r, 0.0));
        let f = fundamental_8point(&x1, &x2).unwrap();
        assert!(projective_distance(&f, &true_fundamental(&s.rel)) < 1e-6);
        assert!((f.determinant()).abs() < 1e-12);
    }
    let s = scene(&mut r, 200);
    let (x1, x2) = (to_pixels(&s.b1, &mut r, 0.5), to_pixels(&s.b2, &mut r, 0.5));
    let f = fundamental_8point(&x1, &x2).unwrap();
    let rms = (x1.iter().zip(&x2).map(|(p, q)| sampson_error(&f, p, q)).sum::<f64>() / 200.0).sqrt();
    assert!(rms < 0.7, "Sampson RMS {rms} px for 0.5 px noise");
}

#[test]
fn seven_point_contains_the_true_fundamental() {
    let mut r = rng(31);
    for _ in 0..50 {
        let s = scene(&mut r, 7);
        let (x1, x2) = (to_pixels(&s.b1, &mut r, 0.0), to_pixels(&s.b2, &mut r, 0.0));
        let fs = fundamental_7point(&x1, &x2).unwrap();
        assert!(!fs.is_empty() && fs.len() <= 3);
        let truth = true_fundamental(&s.rel);
        let best = fs.iter().map(|f| projective_distance(f, &truth)).fold(f64::INFINITY, f64::min);
        assert!(best < 1e-6, "best {best}");
    }
}

#[test]
fn five_point_recovers_essential_and_pose() {
    let mut r = rng(32);
    let mut found = 0;
    let trials = 200;
    for _ in 0..trials {
        let s = scene(&mut r, 5);
        let es = essential_5point(&s.b1, &s.b2).unwrap();
        assert!(es.len() <= 10);
        let truth = essential_of(&s.rel);
        let best = es.iter().map(|e| projective_distance(e, &truth)).fold(f64::INFINITY, f64::min);
        let poses = relative_pose_5point(&s.b1, &s.b2).unwrap();
        let pose_ok = poses.iter().any(|p| {
            rotation_distance(&p.rotation, &s.rel.rotation) < 1e-6
                && (p.translation - s.rel.translation).norm() < 1e-6
        });
        if best < 1e-6 && pose_ok {
            found += 1;
        }
    }
    assert!(found as f64 >= 0.99 * trials as f64, "recovered {found}/{trials}");
}

/// Exact five-point problems over wide fields of view (bearings up to 80° off axis, both
/// hemispheres' worth of directions), sideways and forward motion, rotations up to 90°.
#[test]
fn five_point_solutions_match_the_truth_on_many_random_problems() {
    let mut r = rng(40);
    let trials = 2000;
    let mut errors = Vec::with_capacity(trials);
    for _ in 0..trials {
        let angle = uniform(&mut r, 0.0, 1.6);
        let rel = Se3::new(rotation_by(&mut r, angle), gauss3(&mut r).normalize());
        let (mut b1, mut b2) = (Vec::new(), Vec::new());
        while b1.len() < 5 {
            let x = gauss3(&mut r).normalize() * uniform(&mut r, 1.0, 20.0);
            let y = rel.act(&x);
            // Within 80° of either optical axis.
            if x.z > 0.17 * x.norm() && y.z > 0.17 * y.norm() {
                b1.push(x.normalize());
                b2.push(y.normalize());
            }
        }
        let es = essential_5point(&b1, &b2).unwrap();
        assert!(es.len() <= 10);
        for e in &es {
            assert!((e.norm() - 1.0).abs() < 1e-12);
            let worst = b1.iter().zip(&b2).map(|(p, q)| q.dot(&(e * p)).abs()).fold(0.0, f64::max);
            let sv = e.svd(false, false).singular_values;
            let mut s = sv.as_slice().to_vec();
            s.sort_by(|a, b| b.total_cmp(a));
            assert!(worst < 1e-8, "epipolar residual {worst}");
            assert!((s[0] - s[1]).abs() < 1e-6 && s[2] < 1e-6, "not essential: {s:?}");
        }
        let poses = relative_pose_5point(&b1, &b2).unwrap();
        let err = poses
            .iter()
            .map(|p| {
                rotation_distance(&p.rotation, &rel.rotation)
                    .max(angle_between(&p.translation, &rel.translation))
            })
            .fold(f64::INFINITY, f64::min);
        errors.push(err);
    }
    errors.sort_by(f64::total_cmp);
    let ok = errors.iter().filter(|&&e| e < 1e-8).count();
    assert!(ok as f64 >= 0.998 * trials as f64, "recovered {ok}/{trials}");
    assert!(errors[trials / 2] < 1e-11, "median error {} rad", errors[trials / 2]);
}

#[test]
fn five_point_rejects_bad_input_with_typed_errors() {
    let mut r = rng(41);
    let s = scene(&mut r, 6);
    let (b1, b2) = (&s.b1[..5], &s.b2[..5]);
    assert!(matches!(
        essential_5point(&s.b1, &s.b2),
        Err(GeomError::InvalidParameter { name: "bearings", .. })
    ));
    assert!(matches!(
        relative_pose_5point(b1, &s.b2[..4]),
        Err(GeomError::LengthMismatch { left: 5, right: 4, .. })
    ));
    let mut nan = b2.to_vec();
    nan[2].z = f64::NAN;
    assert!(matches!(essential_5point(b1, &nan), Err(GeomError::NonFinite { index: 7, .. })));
    let mut zero = b1.to_vec();
    zero[4] = Vector3::zeros();
    assert!(matches!(relative_pose_5point(&zero, b2), Err(GeomError::Degenerate { .. })));
    // Four distinct correspondences and a repeated one: rank-deficient constraints.
    let (mut rep1, mut rep2) = (b1.to_vec(), b2.to_vec());
    (rep1[4], rep2[4]) = (rep1[0], rep2[0]);
    assert!(matches!(essential_5point(&rep1, &rep2), Err(GeomError::Degenerate { .. })));
    // Pure rotation leaves E undetermined: whatever comes back still satisfies the constraints.
    let rot = rotation_by(&mut r, 0.3);
    let rotated: Vec<_> = b1.iter().map(|b| rot * b).collect();
    if let Ok(es) = essential_5point(b1, &rotated) {
        for e in es {
            assert!(e.iter().all(|v| v.is_finite()));
            let worst = b1.iter().zip(&rotated).map(|(p, q)| q.dot(&(e * p)).abs()).fold(0.0, f64::max);
            assert!(worst < 1e-6, "epipolar residual {worst}");
        }
    }
}

#[test]
fn essential_8point_and_cheirality_pick_the_true_pose() {
    let mut r = rng(33);
    for sigma in [0.0, 1e-4, 1e-3] {
        let s = scene(&mut r, 100);
        let noisy = |bs: &[Vector3<f64>], r: &mut ChaCha8Rng| -> Vec<Vector3<f64>> {
            bs.iter().map(|b| (b + gauss3(r) * sigma).normalize()).collect()
        };
        let (b1, b2) = (noisy(&s.b1, &mut r), noisy(&s.b2, &mut r));
        let e = essential_8point(&b1, &b2).unwrap();
        let pose = relative_pose_from_essential(&e, &b1, &b2).unwrap();
        let rot_err = rotation_distance(&pose.rotation, &s.rel.rotation);
        let t_err = angle_between(&pose.translation, &s.rel.translation);
        assert!(
            rot_err < 1e-9 + 1e-2 * sigma / 1e-3 && t_err < 1e-9 + 5e-2 * sigma / 1e-3,
            "σ {sigma}: {rot_err} {t_err}"
        );
        let mean_err = |e: &Matrix3<f64>| {
            b1.iter().zip(&b2).map(|(p, q)| epipolar_angular_error(e, p, q)).sum::<f64>() / 100.0
        };
        let (err, err_true) = (mean_err(&e), mean_err(&essential_of(&s.rel)));
        // The linear estimate is close to, not better than, the truth in angular error.
        assert!(err <= 1e-20 + 3.0 * err_true, "fit {err} vs truth {err_true}");
    }
}

#[test]
fn decomposition_returns_the_four_classic_candidates() {
    let mut r = rng(34);
    let s = scene(&mut r, 20);
    let cands = decompose_essential(&essential_of(&s.rel)).unwrap();
    let matches = cands
        .iter()
        .filter(|c| {
            rotation_distance(&c.rotation, &s.rel.rotation) < 1e-9
                && (c.translation - s.rel.translation).norm() < 1e-9
        })
        .count();
    assert_eq!(matches, 1);
    for c in &cands {
        assert!((c.translation.norm() - 1.0).abs() < 1e-12);
        assert!(projective_distance(&essential_of(c), &essential_of(&s.rel)) < 1e-9);
    }
    assert!(decompose_essential(&Matrix3::from_diagonal(&Vector3::new(1.0, 0.0, 0.0))).is_err());
}

#[test]
fn homography_of_a_plane() {
    let mut r = rng(35);
    // Plane z = 5 seen by two cameras.
    let rel = Se3::new(rotation_by(&mut r, 0.2), Vector3::new(0.5, 0.1, -0.2));
    let n = Vector3::new(0.0, 0.0, 1.0);
    let h_true = k()
        * (rel.rotation.to_rotation_matrix().into_inner() + rel.translation * n.transpose() / 5.0)
        * k().try_inverse().unwrap();
    let points: Vec<Vector3<f64>> =
        (0..50).map(|_| Vector3::new(uniform(&mut r, -2.0, 2.0), uniform(&mut r, -2.0, 2.0), 5.0)).collect();
    let x1: Vec<_> = points.iter().map(|p| (k() * (p / p.z)).xy()).collect();
    let x2: Vec<_> = points.iter().map(|p| rel.act(p)).map(|p| (k() * (p / p.z)).xy()).collect();
    let h4 = homography_dlt(&x1[..4], &x2[..4]).unwrap();
    assert!(projective_distance(&h4, &h_true) < 1e-8);
    let noisy: Vec<_> = x2.iter().map(|p| p + gauss2(&mut r) * 0.5).collect();
    let h = homography_dlt(&x1, &noisy).unwrap();
    let rms =
        (x1.iter().zip(&x2).map(|(p, q)| homography_transfer_error(&h, p, q)).sum::<f64>() / 50.0).sqrt();
    assert!(rms < 0.3, "transfer RMS vs truth {rms} px");
    // Collinear minimal sample.
    let line =
        [Vector2::new(0.0, 0.0), Vector2::new(1.0, 1.0), Vector2::new(2.0, 2.0), Vector2::new(0.0, 5.0)];
    assert!(matches!(homography_dlt(&line, &x2[..4]), Err(GeomError::Degenerate { .. })));
}

#[test]
fn epipolar_errors_agree_with_geometry() {
    // F for a pure x-translation between identical cameras: epipolar lines are rows y = const.
    let f = hat(&Vector3::new(1.0, 0.0, 0.0));
    let x1 = Vector2::new(3.0, 2.0);
    let x2 = Vector2::new(7.0, 2.5);
    // Distance of x2 to line y = 2 is 0.5, and of x1 to y = 2.5 is 0.5.
    assert!((symmetric_epipolar_error(&f, &x1, &x2) - 0.5).abs() < 1e-12);
    assert!((sampson_error(&f, &x1, &x2) - 0.125).abs() < 1e-12, "Sampson halves the symmetric error here");
    assert_eq!(sampson_error(&f, &x1, &Vector2::new(-4.0, 2.0)), 0.0);
}

#[test]
fn degenerate_two_view_inputs_are_typed_errors() {
    let mut r = rng(36);
    let s = scene(&mut r, 8);
    let (x1, x2) = (to_pixels(&s.b1, &mut r, 0.0), to_pixels(&s.b2, &mut r, 0.0));
    assert!(matches!(fundamental_8point(&x1[..7], &x2[..7]), Err(GeomError::TooFewPoints { .. })));
    assert!(matches!(essential_5point(&s.b1[..4], &s.b2[..4]), Err(GeomError::TooFewPoints { .. })));
    let mut bad = x1.clone();
    bad[3].y = f64::NAN;
    assert!(matches!(fundamental_8point(&bad, &x2), Err(GeomError::NonFinite { index: 3, .. })));
    // A planar scene does not determine F from 8 exact points.
    let rel = Se3::new(rotation_by(&mut r, 0.2), Vector3::new(0.5, 0.1, -0.2));
    let plane: Vec<Vector3<f64>> =
        (0..8).map(|_| Vector3::new(uniform(&mut r, -2.0, 2.0), uniform(&mut r, -2.0, 2.0), 5.0)).collect();
    let p1: Vec<_> = plane.iter().map(|p| (k() * (p / p.z)).xy()).collect();
    let p2: Vec<_> = plane.iter().map(|p| rel.act(p)).map(|p| (k() * (p / p.z)).xy()).collect();
    assert!(matches!(fundamental_8point(&p1, &p2), Err(GeomError::Degenerate { .. })));
    // Coincident points.
    let same = vec![Vector2::new(1.0, 1.0); 8];
    assert!(matches!(fundamental_8point(&same, &x2), Err(GeomError::Degenerate { .. })));
    // Repeated bearings make the 5-point system rank deficient.
    let rep = vec![s.b1[0]; 5];
    assert!(matches!(essential_5point(&rep, &s.b2[..5]), Err(GeomError::Degenerate { .. })));
}

#[test]
fn relative_pose_refinement_reaches_the_maximum_likelihood() {
    let mut r = rng(37);
    let s = scene(&mut r, 200);
    let noisy = |bs: &[Vector3<f64>], r: &mut ChaCha8Rng| -> Vec<Vector3<f64>> {
        bs.iter().map(|b| (b + gauss3(r) * 1e-3).normalize()).collect()
    };
    let (b1, b2) = (noisy(&s.b1, &mut r), noisy(&s.b2, &mut r));
    let cost = |pose: &Se3| -> f64 {
        let e = essential_of(pose);
        b1.iter().zip(&b2).map(|(p, q)| spherical_sampson(&e, p, q).powi(2)).sum()
    };
    let start = Se3::new(
        rotation_by(&mut r, 0.02) * s.rel.rotation,
        (s.rel.translation + gauss3(&mut r) * 0.05).normalize(),
    );
    let refined = refine_relative_pose(&start, &b1, &b2, 30).unwrap();
    assert!(cost(&refined) <= cost(&s.rel) * (1.0 + 1e-9), "{} > truth {}", cost(&refined), cost(&s.rel));
    assert!(rotation_distance(&refined.rotation, &s.rel.rotation) < 5e-3);
    assert!((refined.translation.norm() - 1.0).abs() < 1e-12);
    // Exact data: the truth is recovered.
    let exact = refine_relative_pose(&start, &s.b1, &s.b2, 50).unwrap();
    assert!(rotation_distance(&exact.rotation, &s.rel.rotation) < 1e-9);
    assert!(angle_between(&exact.translation, &s.rel.translation) < 1e-8);
    // The spherical Sampson error is the angle to the epipolar plane for a small offset.
    let e = essential_of(&s.rel);
    let off = (s.b2[0] + e * s.b1[0] / (e * s.b1[0]).norm() * 1e-6).normalize();
    let d = spherical_sampson(&e, &s.b1[0], &off).abs();
    assert!(d > 0.3e-6 && d < 1.01e-6, "{d}");
}

#[test]
fn five_point_terminates_on_random_outlier_samples() {
    // Uncorrelated bearing pairs (as RANSAC draws from outliers): every returned E must still
    // satisfy the five epipolar constraints and be finite.
    let mut r = rng(38);
    for _ in 0..2000 {
        let b1: Vec<_> = (0..5).map(|_| gauss3(&mut r).normalize()).collect();
        let b2: Vec<_> = (0..5).map(|_| gauss3(&mut r).normalize()).collect();
        for e in essential_5point(&b1, &b2).unwrap_or_default() {
            assert!(e.iter().all(|v| v.is_finite()));
            let worst = b1.iter().zip(&b2).map(|(p, q)| q.dot(&(e * p)).abs()).fold(0.0, f64::max);
            assert!(worst < 1e-6, "epipolar residual {worst}");
        }
    }
}

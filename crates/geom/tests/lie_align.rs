//! SO(3)/SE(3)/Sim(3), quaternions, Umeyama, Kabsch and hand–eye rotation against known answers.

mod common;

use common::*;
use markerless_geom::lie::{hat, nearest_rotation, so3_left_jacobian, Vector7};
use markerless_geom::*;
use nalgebra::{Matrix3, UnitQuaternion, Vector3, Vector6};

#[test]
fn so3_exp_log_round_trip_including_tiny_and_near_pi() {
    let mut r = rng(1);
    for angle in [0.0, 1e-12, 1e-8, 1e-5, 0.3, 1.0, 3.0, std::f64::consts::PI - 1e-9] {
        for _ in 0..20 {
            let w = gauss3(&mut r).normalize() * angle;
            let q = so3_exp(&w);
            let back = so3_log(&q);
            let err = if angle < 3.0 { (back - w).norm() } else { rotation_distance(&so3_exp(&back), &q) };
            assert!(err <= 1e-15 + 1e-12 * angle, "angle {angle}: err {err}");
            // Agreement with nalgebra's axis-angle rotation.
            let expected = UnitQuaternion::from_scaled_axis(w);
            assert!(rotation_distance(&q, &expected) < 1e-14);
        }
    }
}

#[test]
fn rotation_distance_is_accurate_for_small_angles() {
    let mut r = rng(2);
    let a = random_rotation(&mut r);
    for angle in [1e-9, 1e-6, 0.5, 2.0, 3.1] {
        let b = a * so3_exp(&(Vector3::new(0.0, 0.6, 0.8) * angle));
        assert!((rotation_distance(&a, &b) - angle).abs() < 1e-15 + 1e-12 * angle, "{angle}");
    }
}

#[test]
fn left_jacobian_matches_series() {
    let w = Vector3::new(0.3, -0.7, 0.2);
    let k = hat(&w);
    let mut series = Matrix3::identity();
    let mut term = Matrix3::identity();
    for n in 1..30 {
        term = term * k / (n as f64 + 1.0);
        series += term;
    }
    assert!((so3_left_jacobian(&w) - series).norm() < 1e-14);
    assert!((so3_left_jacobian(&(w * 1e-6)) - (Matrix3::identity() + hat(&(w * 1e-6)) * 0.5)).norm() < 1e-12);
}

#[test]
fn se3_exp_matches_matrix_exponential_and_log_inverts() {
    let mut r = rng(3);
    for scale in [1e-9, 1e-3, 0.5, 2.5] {
        let xi = Vector6::from_iterator((0..6).map(|_| uniform(&mut r, -1.0, 1.0) * scale));
        let t = Se3::exp(&xi);
        let mut m = nalgebra::Matrix4::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&hat(&xi.fixed_rows::<3>(0).into_owned()));
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&xi.fixed_rows::<3>(3));
        assert!((t.to_matrix() - m.exp()).norm() < 1e-13, "scale {scale}");
        assert!((t.log() - xi).norm() < 1e-12 * (1.0 + scale));
    }
}

#[test]
fn se3_compose_inverse_act_and_adjoint() {
    let mut r = rng(4);
    let a = Se3::new(random_rotation(&mut r), gauss3(&mut r));
    let b = Se3::new(random_rotation(&mut r), gauss3(&mut r));
    let x = gauss3(&mut r);
    assert!(((a * b).act(&x) - a.act(&b.act(&x))).norm() < 1e-14);
    assert!((a.inverse().act(&a.act(&x)) - x).norm() < 1e-14);
    assert!(a.act(&a.centre()).norm() < 1e-14, "the centre maps to the camera origin");
    let xi = Vector6::new(0.1, -0.2, 0.3, 0.5, 0.1, -0.4);
    let lhs = a * Se3::exp(&xi) * a.inverse();
    let rhs = Se3::exp(&(a.adjoint() * xi));
    assert!((lhs.to_matrix() - rhs.to_matrix()).norm() < 1e-13);
}

#[test]
fn sim3_exp_log_compose_inverse() {
    let mut r = rng(5);
    for (rot, sigma) in [(1e-9, 0.0), (0.0, 0.3), (1e-7, 1e-9), (0.8, -0.5), (2.0, 1.2)] {
        let mut xi = Vector7::zeros();
        xi.fixed_rows_mut::<3>(0).copy_from(&(gauss3(&mut r).normalize() * rot));
        xi.fixed_rows_mut::<3>(3).copy_from(&gauss3(&mut r));
        xi[6] = sigma;
        let s = Sim3::exp(&xi);
        // Compare with the 4×4 matrix exponential of the generator.
        let mut m = nalgebra::Matrix4::zeros();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(hat(&xi.fixed_rows::<3>(0).into_owned()) + Matrix3::identity() * sigma));
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&xi.fixed_rows::<3>(3));
        assert!((s.to_matrix() - m.exp()).norm() < 1e-12, "rot {rot} sigma {sigma}");
        assert!((s.log() - xi).norm() < 1e-11);
    }
    let a = Sim3::new(random_rotation(&mut r), gauss3(&mut r), 2.5);
    let b = Sim3::new(random_rotation(&mut r), gauss3(&mut r), 0.3);
    let x = gauss3(&mut r);
    assert!(((a * b).act(&x) - a.act(&b.act(&x))).norm() < 1e-13);
    assert!((a.inverse().act(&a.act(&x)) - x).norm() < 1e-13);
}

#[test]
fn sim3_transforms_poses_consistently_with_points() {
    let mut r = rng(6);
    let s = Sim3::new(random_rotation(&mut r), gauss3(&mut r), 1.7);
    let pose = Se3::new(random_rotation(&mut r), gauss3(&mut r));
    let x = gauss3(&mut r);
    let moved = s.transform_pose(&pose);
    // The same point seen from the same camera: camera coordinates scale by s.
    assert!((moved.act(&s.act(&x)) - pose.act(&x) * 1.7).norm() < 1e-13);
}

#[test]
fn quaternion_helpers_use_wxyz_and_reject_garbage() {
    let q = quat_from_wxyz(&[2.0, 0.0, 0.0, 2.0]).unwrap();
    assert!(
        rotation_distance(&q, &UnitQuaternion::from_scaled_axis(Vector3::z() * std::f64::consts::FRAC_PI_2))
            < 1e-15
    );
    let wxyz = quat_to_wxyz(&q);
    assert!((wxyz[0] - 0.5f64.sqrt()).abs() < 1e-15 && (wxyz[3] - 0.5f64.sqrt()).abs() < 1e-15);
    assert!(matches!(quat_from_wxyz(&[0.0; 4]), Err(GeomError::Degenerate { .. })));
    assert!(matches!(quat_from_wxyz(&[1.0, f64::NAN, 0.0, 0.0]), Err(GeomError::NonFinite { .. })));
}

#[test]
fn nearest_rotation_fixes_reflections_and_noise() {
    let mut r = rng(7);
    let q = random_rotation(&mut r);
    let noisy = q.to_rotation_matrix().into_inner() + Matrix3::from_fn(|_, _| uniform(&mut r, -1e-3, 1e-3));
    assert!(rotation_distance(&nearest_rotation(&noisy).unwrap(), &q) < 2e-3);
    let reflected = nearest_rotation(&Matrix3::from_diagonal(&Vector3::new(3.0, 2.0, -1.0))).unwrap();
    assert!(rotation_distance(&reflected, &UnitQuaternion::identity()) < 1e-15);
    assert!(nearest_rotation(&Matrix3::from_diagonal(&Vector3::new(1.0, 0.0, 0.0))).is_err());
}

#[test]
fn umeyama_recovers_similarity_with_noise() {
    let mut r = rng(8);
    let truth = Sim3::new(random_rotation(&mut r), gauss3(&mut r) * 5.0, 0.37);
    let src = ball_points(&mut r, 200, 10.0);
    let dst: Vec<_> = src.iter().map(|p| truth.act(p) + gauss3(&mut r) * 0.01).collect();
    let est = umeyama(&src, &dst, true).unwrap();
    let rot_err = rotation_distance(&est.rotation, &truth.rotation);
    assert!(rot_err < 1e-3, "rotation error {rot_err}");
    assert!((est.scale / truth.scale - 1.0).abs() < 1e-3, "scale {}", est.scale);
    assert!((est.translation - truth.translation).norm() < 0.01);
    // Exact data: exact answer.
    let exact: Vec<_> = src.iter().map(|p| truth.act(p)).collect();
    let e = umeyama(&src, &exact, true).unwrap();
    assert!((e.scale - truth.scale).abs() < 1e-12 && rotation_distance(&e.rotation, &truth.rotation) < 1e-12);
    // Rigid mode keeps scale 1.
    let rigid = Sim3::new(truth.rotation, truth.translation, 1.0);
    let dst_rigid: Vec<_> = src.iter().map(|p| rigid.act(p)).collect();
    let e = umeyama(&src, &dst_rigid, false).unwrap();
    assert_eq!(e.scale, 1.0);
    assert!(rotation_distance(&e.rotation, &rigid.rotation) < 1e-12);
}

#[test]
fn umeyama_rejects_degenerate_input() {
    let line: Vec<_> = (0..5).map(|i| Vector3::new(i as f64, 2.0 * i as f64, 0.0)).collect();
    assert!(matches!(umeyama(&line, &line, true), Err(GeomError::Degenerate { .. })));
    let same = vec![Vector3::new(1.0, 2.0, 3.0); 4];
    assert!(matches!(umeyama(&same, &same, true), Err(GeomError::Degenerate { .. })));
    let pts = vec![Vector3::x(), Vector3::y(), Vector3::z()];
    assert!(matches!(umeyama(&pts[..2], &pts[..2], true), Err(GeomError::TooFewPoints { .. })));
    assert!(matches!(umeyama(&pts, &pts[..2], true), Err(GeomError::LengthMismatch { .. })));
    let mut bad = pts.clone();
    bad[1].x = f64::INFINITY;
    assert!(matches!(umeyama(&bad, &pts, true), Err(GeomError::NonFinite { index: 1, .. })));
    // Three points define the plane: exact recovery from the minimum.
    let t = Sim3::new(so3_exp(&Vector3::new(0.1, 0.2, 0.3)), Vector3::new(1.0, 2.0, 3.0), 2.0);
    let dst: Vec<_> = pts.iter().map(|p| t.act(p)).collect();
    let e = umeyama(&pts, &dst, true).unwrap();
    assert!(rotation_distance(&e.rotation, &t.rotation) < 1e-12 && (e.scale - 2.0).abs() < 1e-12);
}

#[test]
fn kabsch_recovers_rotation_from_directions() {
    let mut r = rng(9);
    let q = random_rotation(&mut r);
    let a: Vec<_> = (0..30).map(|_| gauss3(&mut r).normalize()).collect();
    let b: Vec<_> = a.iter().map(|v| q * v + gauss3(&mut r) * 1e-4).collect();
    assert!(rotation_distance(&kabsch(&a, &b, &[]).unwrap(), &q) < 1e-4);
    let two = [Vector3::x(), Vector3::y()];
    let rotated = [q * two[0], q * two[1]];
    assert!(rotation_distance(&kabsch(&two, &rotated, &[2.0, 1.0]).unwrap(), &q) < 1e-14);
    assert!(kabsch(&[Vector3::x(), Vector3::x() * 2.0], &[Vector3::y(), Vector3::y()], &[]).is_err());
    assert!(kabsch(&two, &rotated, &[1.0]).is_err());
}

#[test]
fn hand_eye_rotation_of_a_rigid_rig() {
    let mut r = rng(10);
    let a_from_b = random_rotation(&mut r);
    // Rig trajectory: camera b poses; camera a = a_from_b ∘ b (rotation part).
    let rb: Vec<_> = (0..12).map(|_| random_rotation(&mut r)).collect();
    let ra: Vec<_> = rb.iter().map(|b| a_from_b * b).collect();
    let mut rel_a = Vec::new();
    let mut rel_b = Vec::new();
    for i in 1..rb.len() {
        let noise = rotation_by(&mut r, 1e-4);
        rel_a.push(noise * ra[i] * ra[i - 1].inverse());
        rel_b.push(rb[i] * rb[i - 1].inverse());
    }
    let est = hand_eye_rotation(&rel_a, &rel_b).unwrap();
    let err = rotation_distance(&est, &a_from_b);
    assert!(err < 2e-4, "hand-eye error {err} rad");
    // Rotations about a single axis leave the rotation about it unobservable.
    let axis = Vector3::new(0.0, 0.0, 1.0);
    let single_b: Vec<_> = [0.3, 0.5, 0.9].iter().map(|&t| so3_exp(&(axis * t))).collect();
    let single_a: Vec<_> = single_b.iter().map(|b| a_from_b * b * a_from_b.inverse()).collect();
    assert!(matches!(hand_eye_rotation(&single_a, &single_b), Err(GeomError::Degenerate { .. })));
}

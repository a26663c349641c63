//! Two-view classification on synthetic scenes with exactly known geometry: general 3-D scene
//! with baseline, a plane seen with baseline, and a pure rotation.

use markerless_features::*;
use markerless_geom::{rotation_distance, so3_exp, Camera, Se3};
use nalgebra::{Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Pixel pairs of `points` (world = camera 1) seen by camera 1 and by `cam2_from_cam1`, with
/// Gaussian-ish noise of about `noise` px and the first `outliers` pairs replaced by random pixels.
fn pairs(
    camera: &Camera,
    points: &[Vector3<f64>],
    pose: &Se3,
    noise: f64,
    outliers: usize,
    rng: &mut ChaCha8Rng,
) -> (Vec<Vector2<f64>>, Vec<Vector2<f64>>) {
    let mut jitter =
        |p: Vector2<f64>| p + Vector2::new(rng.gen_range(-noise..noise), rng.gen_range(-noise..noise));
    let mut x1 = Vec::new();
    let mut x2 = Vec::new();
    for p in points {
        if let (Some(a), Some(b)) = (camera.project(p), camera.project(&pose.act(p))) {
            if camera.contains(&a) && camera.contains(&b) {
                x1.push(jitter(a));
                x2.push(jitter(b));
            }
        }
    }
    for x in x2.iter_mut().take(outliers) {
        *x = Vector2::new(rng.gen_range(0.0..640.0), rng.gen_range(0.0..480.0));
    }
    (x1, x2)
}

fn setup() -> (Camera, ChaCha8Rng) {
    (Camera::pinhole(640, 480, 500.0, 500.0, 319.5, 239.5).unwrap(), ChaCha8Rng::seed_from_u64(5))
}

#[test]
fn general_scene_with_baseline_is_calibrated_with_the_true_pose() {
    let (camera, mut rng) = setup();
    let points: Vec<_> = (0..300)
        .map(|_| Vector3::new(rng.gen_range(-2.0..2.0), rng.gen_range(-1.5..1.5), rng.gen_range(3.0..8.0)))
        .collect();
    let pose = Se3::new(so3_exp(&Vector3::new(0.02, -0.15, 0.03)), Vector3::new(0.8, 0.05, 0.1));
    let (x1, x2) = pairs(&camera, &points, &pose, 0.5, 40, &mut rng);
    let g = verify_calibrated(&camera, &camera, &x1, &x2, &VerifyParams::default()).unwrap();
    assert_eq!(g.config, TwoViewConfig::Calibrated);
    assert!(g.inliers.iter().filter(|&&i| i < 40).count() <= 2, "outliers kept");
    assert!(g.inliers.len() >= x1.len() - 45, "{} of {}", g.inliers.len(), x1.len());
    let est = g.cam2_from_cam1.unwrap();
    assert!(rotation_distance(&est.rotation, &pose.rotation).to_degrees() < 0.2);
    let t_err = est.translation.normalize().angle(&pose.translation.normalize()).to_degrees();
    eprintln!(
        "rotation {}°, translation direction {t_err}°, inliers {}",
        rotation_distance(&est.rotation, &pose.rotation).to_degrees(),
        g.inliers.len()
    );
    assert!(t_err < 2.0, "translation direction off by {t_err}°");
    assert!(g.median_triangulation_angle.unwrap().to_degrees() > 3.0);
    // Without the pose polish: the same classification and inliers, no pose.
    let bare = VerifyParams { refine_pose: false, ..VerifyParams::default() };
    let b = verify_calibrated(&camera, &camera, &x1, &x2, &bare).unwrap();
    assert_eq!((b.config, &b.inliers), (g.config, &g.inliers));
    assert!(b.cam2_from_cam1.is_none() && b.median_triangulation_angle.is_none());
    let u = verify_uncalibrated(&x1, &x2, 640, 480, &VerifyParams::default()).unwrap();
    assert_eq!(u.config, TwoViewConfig::Uncalibrated);
}

#[test]
fn plane_with_baseline_is_planar() {
    let (camera, mut rng) = setup();
    // The plane z = 5 + 0.3 x.
    let points: Vec<_> = (0..300)
        .map(|_| {
            let (x, y) = (rng.gen_range(-3.0..3.0), rng.gen_range(-2.0..2.0));
            Vector3::new(x, y, 5.0 + 0.3 * x)
        })
        .collect();
    let pose = Se3::new(so3_exp(&Vector3::new(0.0, -0.1, 0.02)), Vector3::new(0.7, 0.0, 0.1));
    let (x1, x2) = pairs(&camera, &points, &pose, 0.5, 30, &mut rng);
    let g = verify_calibrated(&camera, &camera, &x1, &x2, &VerifyParams::default()).unwrap();
    assert_eq!(g.config, TwoViewConfig::Planar);
    assert!(g.inliers.iter().filter(|&&i| i < 30).count() <= 2, "outliers kept");
    let u = verify_uncalibrated(&x1, &x2, 640, 480, &VerifyParams::default()).unwrap();
    assert_eq!(u.config, TwoViewConfig::PlanarOrPureRotation);
}

#[test]
fn pure_rotation_is_recognised_with_the_true_rotation() {
    let (camera, mut rng) = setup();
    let points: Vec<_> = (0..300)
        .map(|_| Vector3::new(rng.gen_range(-3.0..3.0), rng.gen_range(-2.0..2.0), rng.gen_range(2.0..20.0)))
        .collect();
    let pose = Se3::new(so3_exp(&Vector3::new(0.05, 0.17, -0.04)), Vector3::zeros());
    let (x1, x2) = pairs(&camera, &points, &pose, 0.5, 30, &mut rng);
    let g = verify_calibrated(&camera, &camera, &x1, &x2, &VerifyParams::default()).unwrap();
    assert_eq!(g.config, TwoViewConfig::PureRotation);
    let est = g.cam2_from_cam1.unwrap();
    assert!(rotation_distance(&est.rotation, &pose.rotation).to_degrees() < 0.1);
    assert_eq!(est.translation, Vector3::zeros());
    assert!(g.median_triangulation_angle.unwrap().to_degrees() < 0.2);
}

#[test]
fn non_finite_pixels_are_a_typed_error() {
    let (camera, _) = setup();
    let mut x = vec![Vector2::new(100.0, 100.0); 20];
    x[7] = Vector2::new(f64::NAN, 3.0);
    let err = verify_calibrated(&camera, &camera, &x, &x, &VerifyParams::default()).unwrap_err();
    assert!(matches!(err, FeatureError::Unprojectable { image: 1, index: 7, .. }), "{err}");
}

#[test]
fn zero_min_inliers_is_a_typed_error_not_a_panic() {
    // Five pairs: too few for E (6) and F (8), so no model exists; with `min_inliers: 0` an
    // absent model would "count" and the classification would have nothing to take.
    let (camera, mut rng) = setup();
    let points: Vec<_> = (0..5).map(|i| Vector3::new(i as f64 * 0.1 - 0.2, 0.05 * i as f64, 4.0)).collect();
    let pose = Se3::new(so3_exp(&Vector3::new(0.0, 0.02, 0.0)), Vector3::new(0.3, 0.0, 0.0));
    let (x1, x2) = pairs(&camera, &points, &pose, 0.1, 0, &mut rng);
    assert_eq!(x1.len(), 5);
    let params = VerifyParams { min_inliers: 0, ..VerifyParams::default() };
    for err in [
        verify_calibrated(&camera, &camera, &x1, &x2, &params).unwrap_err(),
        verify_uncalibrated(&x1, &x2, 640, 480, &params).unwrap_err(),
    ] {
        assert!(matches!(err, FeatureError::BadParameter { name: "min_inliers", .. }), "{err}");
    }
}

/// Bearing pairs of `points` (world = camera 1) over the whole sphere, as a fisheye sees them.
fn bearing_pairs(points: &[Vector3<f64>], pose: &Se3) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    points.iter().map(|p| (p.normalize(), pose.act(p).normalize())).unzip()
}

#[test]
fn bearings_of_a_wide_lens_tell_general_planar_and_rotation_apart() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let units = markerless_geom::robust::ImageUnits { focal_px: 300.0, width_px: 1000.0, height_px: 1000.0 };
    let params = VerifyParams { max_error_px: 1.0, ..VerifyParams::default() };
    let around = |rng: &mut ChaCha8Rng| {
        let d = Vector3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), rng.gen_range(-0.3..1.0));
        d.normalize() * rng.gen_range(3.0..6.0)
    };
    // A room around the camera, a third of it behind the optical axes' plane z = 0.1.
    let room: Vec<Vector3<f64>> = (0..400).map(|_| around(&mut rng)).collect();
    let moved = Se3::new(so3_exp(&Vector3::new(0.05, 0.2, -0.02)), Vector3::new(0.6, 0.0, 0.1));
    let (b1, mut b2) = bearing_pairs(&room, &moved);
    for b in b2.iter_mut().take(50) {
        *b = around(&mut rng).normalize();
    }
    let g = verify_bearings(&b1, &b2, units, &params).unwrap();
    assert_eq!(g.config, TwoViewConfig::Calibrated);
    assert!(g.inliers.iter().filter(|&&i| i < 50).count() <= 2, "outliers kept");
    assert!(g.inliers.len() >= 340, "{} inliers", g.inliers.len());
    let est = g.cam2_from_cam1.unwrap();
    assert!(rotation_distance(&est.rotation, &moved.rotation).to_degrees() < 0.1);
    assert!(est.translation.angle(&moved.translation).to_degrees() < 1.0);
    // The floor alone, then a turn on the spot.
    let floor: Vec<Vector3<f64>> =
        (0..300).map(|_| Vector3::new(rng.gen_range(-4.0..4.0), 1.5, rng.gen_range(0.5..6.0))).collect();
    let (f1, f2) = bearing_pairs(&floor, &moved);
    assert_eq!(verify_bearings(&f1, &f2, units, &params).unwrap().config, TwoViewConfig::Planar);
    let turned = Se3::new(moved.rotation, Vector3::zeros());
    let (r1, r2) = bearing_pairs(&room, &turned);
    let r = verify_bearings(&r1, &r2, units, &params).unwrap();
    assert_eq!(r.config, TwoViewConfig::PureRotation);
    assert!(rotation_distance(&r.cam2_from_cam1.unwrap().rotation, &turned.rotation).to_degrees() < 0.01);
    assert!(verify_bearings(&b1, &b2[1..], units, &params).is_err());
}

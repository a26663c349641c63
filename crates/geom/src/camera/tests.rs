use super::*;
use crate::angle_between;
use markerless_image::Image;
use proptest::prelude::*;

const DEG: f64 = std::f64::consts::PI / 180.0;

/// EuRoC cam0 calibration (strong barrel distortion).
fn euroc() -> Camera {
    let distortion = [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 0.0];
    Camera::new(752, 480, 458.654, 457.296, 367.215, 248.375, CameraModel::Pinhole { distortion }).unwrap()
}

/// MYNT EYE S left camera (Kannala–Brandt, see shared/data/mynteye_fisheye_stereo).
fn mynteye() -> Camera {
    let distortion = [-0.020476443, -0.007108226, 0.002180580, -0.001192386];
    Camera::new(752, 480, 366.163, 365.631, 380.573, 225.950, CameraModel::KannalaBrandt { distortion })
        .unwrap()
}

/// A 1000×1000 equidistant fisheye whose image circle (radius 470 px) covers θ up to 100°.
fn wide_equidistant() -> Camera {
    let f = 470.0 / (100.0 * DEG);
    Camera::fisheye_equidistant(1000, 1000, f, f, 499.5, 499.5).unwrap()
}

fn all_cameras() -> Vec<Camera> {
    vec![
        euroc(),
        mynteye(),
        wide_equidistant(),
        Camera::pinhole(640, 480, 500.0, 510.0, 320.0, 240.0).unwrap(),
    ]
}

#[test]
fn pinhole_projects_known_pixel() {
    let cam = Camera::pinhole(640, 480, 500.0, 400.0, 320.0, 240.0).unwrap();
    let px = cam.project(&Vector3::new(0.2, -0.1, 2.0)).unwrap();
    assert!((px - Vector2::new(370.0, 220.0)).norm() < 1e-12);
    assert!(cam.project(&Vector3::new(0.0, 0.0, -1.0)).is_none());
    assert!(cam.project(&Vector3::new(f64::NAN, 0.0, 1.0)).is_none());
}

#[test]
fn equidistant_radius_is_focal_times_angle() {
    let cam = wide_equidistant();
    let (f, _) = cam.focal();
    for deg in [0.0, 10.0, 45.0, 89.0, 90.0, 100.0, 150.0] {
        let theta: f64 = deg * DEG;
        let px = cam.project(&Vector3::new(theta.sin(), 0.0, theta.cos())).unwrap();
        assert!((px.x - 499.5 - f * theta).abs() < 1e-9, "θ = {deg}°");
    }
    assert!(cam.project(&Vector3::new(0.0, 0.0, -1.0)).is_none(), "straight behind is undefined");
}

#[test]
fn round_trip_over_whole_image() {
    for cam in all_cameras() {
        let mut worst: f64 = 0.0;
        let mut covered = 0;
        let (w, h) = (cam.width() as f64, cam.height() as f64);
        for i in 0..=40 {
            for j in 0..=40 {
                let px = Vector2::new(-0.5 + w * i as f64 / 40.0, -0.5 + h * j as f64 / 40.0);
                let Some(bearing) = cam.unproject(&px) else { continue };
                assert!((bearing.norm() - 1.0).abs() < 1e-12);
                let back = cam.project(&bearing).expect("unprojected bearing must project");
                worst = worst.max((back - px).norm());
                covered += 1;
            }
        }
        assert!(worst < 1e-7, "{}: worst round-trip error {worst} px", cam.model().name());
        // Every pixel is invertible except the corners of the strongly distorted EuRoC camera.
        assert!(covered >= 41 * 41 - 4, "{}: only {covered} pixels unprojected", cam.model().name());
    }
}

#[test]
fn fisheye_round_trip_near_and_beyond_the_rim() {
    let cam = wide_equidistant();
    for deg in [80.0, 89.9, 90.0, 90.1, 95.0, 99.99] {
        let theta: f64 = deg * DEG;
        for phi in [0.0, 1.0, 2.5, 4.0] {
            let ray = Vector3::new(theta.sin() * f64::cos(phi), theta.sin() * f64::sin(phi), theta.cos());
            let px = cam.project(&ray).unwrap();
            assert!(cam.contains(&px), "θ = {deg}° is inside the image circle");
            let back = cam.unproject(&px).unwrap();
            assert!(angle_between(&back, &ray) < 1e-10, "θ = {deg}°, φ = {phi}");
        }
    }
}

#[test]
fn kannala_brandt_real_calibration_is_valid_past_ninety_degrees() {
    let cam = mynteye();
    assert!(cam.max_incidence_angle() > 90.0 * DEG);
    let ray = Vector3::new(1.0, 0.0, 0.0);
    let px = cam.project(&ray).unwrap();
    assert!(cam.unproject(&px).unwrap().angle(&ray) < 1e-10);
}

#[test]
fn distortion_fold_back_is_rejected() {
    // k1 < 0 alone folds back at r² = -1/(3 k1) = 1/3.
    let cam = Camera::new(
        640,
        480,
        500.0,
        500.0,
        320.0,
        240.0,
        CameraModel::Pinhole { distortion: [-1.0, 0.0, 0.0, 0.0, 0.0] },
    )
    .unwrap();
    assert!((cam.max_incidence_angle() - (1.0f64 / 3.0).sqrt().atan()).abs() < 1e-9);
    assert!(cam.project(&Vector3::new(0.5, 0.0, 1.0)).is_some());
    assert!(cam.project(&Vector3::new(0.6, 0.0, 1.0)).is_none());
    // Distorted radius peaks at r = 1/√3: beyond it no pixel has a preimage.
    let peak = (1.0f64 / 3.0).sqrt() * (1.0 - 1.0 / 3.0);
    assert!(cam.unproject(&Vector2::new(320.0 + 500.0 * peak * 1.01, 240.0)).is_none());
    assert!(cam.unproject(&Vector2::new(320.0 + 500.0 * peak * 0.99, 240.0)).is_some());
}

fn numeric_jacobians(cam: &Camera, p: &Vector3<f64>) -> (Matrix2x3<f64>, Vec<Vector2<f64>>) {
    let h = 1e-6;
    let mut d_point = Matrix2x3::zeros();
    for c in 0..3 {
        let mut dp = Vector3::zeros();
        dp[c] = h * p.norm();
        let diff = cam.project(&(p + dp)).unwrap() - cam.project(&(p - dp)).unwrap();
        d_point.set_column(c, &(diff / (2.0 * dp[c])));
    }
    let params = cam.params();
    let d_intr = (0..params.len())
        .map(|i| {
            let step = h * params[i].abs().max(1e-2);
            let mut plus = params.clone();
            let mut minus = params.clone();
            plus[i] += step;
            minus[i] -= step;
            let a = cam.with_params(&plus).unwrap().project(p).unwrap();
            let b = cam.with_params(&minus).unwrap().project(p).unwrap();
            (a - b) / (2.0 * step)
        })
        .collect();
    (d_point, d_intr)
}

#[test]
fn jacobians_match_finite_differences() {
    let points = [
        Vector3::new(0.3, -0.2, 1.5),
        Vector3::new(-0.5, 0.4, 1.0),
        Vector3::new(1e-14, 0.0, 2.0),
        Vector3::new(2.0, 1.0, 0.3),
        Vector3::new(1.0, -0.5, -0.2),
    ];
    for cam in all_cameras() {
        for p in &points {
            let Some(jac) = cam.project_jacobians(p) else { continue };
            assert_eq!(Some(jac.pixel), cam.project(p));
            let (num_point, num_intr) = numeric_jacobians(&cam, p);
            let scale = 1.0 + num_point.norm();
            assert!(
                (jac.d_point - num_point).norm() < 1e-5 * scale,
                "{} point {p:?}: {} vs {}",
                cam.model().name(),
                jac.d_point,
                num_point
            );
            for (i, num) in num_intr.iter().enumerate() {
                let analytic = jac.d_intrinsics.column(i);
                assert!(
                    (analytic - num).norm() < 1e-4 * (1.0 + num.norm()),
                    "{} param {i}",
                    cam.model().name()
                );
            }
            for i in cam.num_params()..MAX_INTRINSICS {
                assert_eq!(jac.d_intrinsics.column(i).norm(), 0.0);
            }
        }
    }
}

#[test]
fn json_round_trip_is_exact() {
    for cam in all_cameras() {
        let text = cam.to_json_string();
        assert_eq!(Camera::from_json_str(&text).unwrap(), cam, "{text}");
    }
    let design = r#"{"model": "pinhole", "width": 1920, "height": 1080,
 "fx": 1450.0, "fy": 1450.0, "cx": 959.5, "cy": 539.5,
 "distortion": [0.0, 0.0, 0.0, 0.0, 0.0]}"#;
    let cam = Camera::from_json_str(design).unwrap();
    assert_eq!(
        (cam.width(), cam.height(), cam.focal(), cam.principal_point()),
        (1920, 1080, (1450.0, 1450.0), (959.5, 539.5))
    );
    let no_dist = r#"{"model": "pinhole", "width": 4, "height": 3, "fx": 1, "fy": 1, "cx": 1, "cy": 1}"#;
    assert_eq!(
        Camera::from_json_str(no_dist).unwrap().model(),
        &CameraModel::Pinhole { distortion: [0.0; 5] }
    );
}

#[test]
fn json_file_errors_name_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("camera.json");
    let cases = [
        (r#"{"model": "pinhole", "width": 10, "height": 10, "fy": 1, "cx": 1, "cy": 1}"#, "`fx`"),
        (r#"{"model": "pinhole", "width": 10, "height": 10, "fx": -5, "fy": 1, "cx": 1, "cy": 1}"#, "`fx`"),
        (
            r#"{"model": "pinhole", "width": -10, "height": 10, "fx": 5, "fy": 1, "cx": 1, "cy": 1}"#,
            "`width`",
        ),
        (r#"{"model": "pinhole", "width": 10, "height": 10, "fx": 5, "fy": "a", "cx": 1, "cy": 1}"#, "`fy`"),
        (
            r#"{"model": "kannala_brandt", "width": 10, "height": 10, "fx": 5, "fy": 5, "cx": 1, "cy": 1, "distortion": [0, 0, 0, 0, 0]}"#,
            "`distortion`",
        ),
        (
            r#"{"model": "pinhole", "width": 10, "height": 10, "fx": 5, "fy": 5, "cx": 1, "cy": 1, "distortion": [0, 0, null, 0, 0]}"#,
            "`distortion[2]`",
        ),
        (
            r#"{"model": "orthographic", "width": 10, "height": 10, "fx": 5, "fy": 5, "cx": 1, "cy": 1}"#,
            "`model`",
        ),
        (
            r#"{"model": "pinhole", "width": 10, "height": 10, "fx": 5, "fy": 5, "cx": 1, "cy": 1e999}"#,
            "line 1",
        ),
        ("[1, 2]", "JSON object"),
        (
            r#"{"model": "pinhole", "width": 10, "height": 10, "fx": 5, "fy": 5, "cx": 1, "cy": 1, "skew": 5}"#,
            "field `skew` is not a camera.json field",
        ),
        (
            r#"{"model": "pinhole", "width": 10, "height": 10, "fx": 5, "fx": 6, "fy": 5, "cx": 1, "cy": 1}"#,
            "field `fx` appears twice",
        ),
        (
            r#"{"model": "pinhole", "width": 1920, "height": 1080, "fx": 1e9, "fy": 1450, "cx": 959.5, "cy": 539.5}"#,
            "field `fx` = 1000000000.0 is invalid: is no lens's focal length",
        ),
    ];
    for (text, needle) in cases {
        std::fs::write(&path, text).unwrap();
        let err = Camera::from_json_file(&path).unwrap_err().to_string();
        assert!(err.contains("camera.json") && err.contains(needle), "{text}\n-> {err}");
    }
    let missing = Camera::from_json_file(&dir.path().join("nope.json")).unwrap_err();
    assert!(matches!(missing.kind, CameraFileErrorKind::Io(_)));
    assert!(missing.to_string().contains("nope.json"));
}

fn any_camera() -> impl Strategy<Value = Camera> {
    let intrinsics = (100.0..2000.0f64, 0.8..1.25f64, 0.3..0.7f64, 0.3..0.7f64);
    prop_oneof![
        (intrinsics.clone(), -0.3..0.1f64, -0.05..0.05f64, -0.002..0.002f64, -0.002..0.002f64).prop_map(
            |((f, aspect, u, v), k1, k2, p1, p2)| {
                Camera::new(
                    800,
                    600,
                    f,
                    f * aspect,
                    800.0 * u,
                    600.0 * v,
                    CameraModel::Pinhole { distortion: [k1, k2, p1, p2, 0.0] },
                )
                .unwrap()
            }
        ),
        intrinsics.clone().prop_map(|(f, aspect, u, v)| {
            Camera::fisheye_equidistant(800, 600, f, f * aspect, 800.0 * u, 600.0 * v).unwrap()
        }),
        (intrinsics, -0.05..0.05f64, -0.01..0.01f64, -0.005..0.005f64, -0.002..0.002f64).prop_map(
            |((f, aspect, u, v), k1, k2, k3, k4)| {
                Camera::new(
                    800,
                    600,
                    f,
                    f * aspect,
                    800.0 * u,
                    600.0 * v,
                    CameraModel::KannalaBrandt { distortion: [k1, k2, k3, k4] },
                )
                .unwrap()
            }
        ),
    ]
}

proptest! {
    #[test]
    fn garbage_json_never_panics(text in ".{0,200}") {
        let _ = Camera::from_json_str(&text);
    }

    #[test]
    fn mutated_json_never_panics(cut in 0usize..120, byte in any::<u8>()) {
        let mut text = euroc().to_json_string().into_bytes();
        let at = cut.min(text.len() - 1);
        text[at] = byte;
        if let Ok(s) = String::from_utf8(text) {
            if let Ok(cam) = Camera::from_json_str(&s) {
                prop_assert!(cam.focal().0 > 0.0 && cam.focal().1 > 0.0);
            }
        }
    }

    #[test]
    fn pixel_round_trip(cam in any_camera(), u in -0.5..799.5f64, v in -0.5..599.5f64) {
        let px = Vector2::new(u, v);
        if let Some(b) = cam.unproject(&px) {
            let back = cam.project(&b).unwrap();
            prop_assert!((back - px).norm() < 1e-6, "{} -> {}", px, back);
        } else {
            // Only pixels beyond the image of the model's rim may fail: compare the normalized
            // radius with that of a ray just inside the rim in the same direction.
            let (f, c) = (cam.focal(), cam.principal_point());
            let m = Vector2::new((u - c.0) / f.0, (v - c.1) / f.1);
            let theta = cam.max_incidence_angle() * (1.0 - 1e-9);
            prop_assert!(theta < std::f64::consts::FRAC_PI_2 || cam.is_fisheye());
            let phi = m.y.atan2(m.x);
            let rim = Vector3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos());
            let rim_px = cam.project(&rim).unwrap();
            let rim_m = Vector2::new((rim_px.x - c.0) / f.0, (rim_px.y - c.1) / f.1);
            prop_assert!(m.norm() >= 0.99 * rim_m.norm(), "pixel {} inside the rim is not invertible", px);
        }
    }

    #[test]
    fn ray_round_trip(cam in any_camera(), theta in 0.0..1.0f64, phi in 0.0..6.3f64, depth in 0.1..100.0f64) {
        let theta = theta * cam.max_incidence_angle().min(if cam.is_fisheye() { 100.0 * DEG } else { 80.0 * DEG });
        let ray = Vector3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos());
        let px = cam.project(&(ray * depth)).unwrap();
        let back = cam.unproject(&px).unwrap();
        prop_assert!(angle_between(&back, &ray) < 1e-9, "θ = {theta}");
    }
}

/// Smooth test pattern defined on ray directions (0–255 range).
fn pattern(b: &Vector3<f64>) -> f32 {
    (127.0 + 60.0 * (8.0 * b.x).sin() + 60.0 * (6.0 * b.y).cos()) as f32
}

#[test]
fn virtual_perspective_maps_points_both_ways() {
    let fisheye = wide_equidistant();
    let view = VirtualPerspective::new(fisheye, 640, 480, 160.0 * DEG).unwrap();
    let cam = view.camera();
    assert!((cam.focal().0 - 320.0 / (80.0 * DEG).tan()).abs() < 1e-9);
    for i in 0..=16 {
        for j in 0..=12 {
            let q = Vector2::new(-0.5 + 40.0 * i as f64, -0.5 + 40.0 * j as f64);
            let f = view.virtual_to_fisheye(&q).unwrap();
            let ray = cam.unproject(&q).unwrap();
            assert!(angle_between(&view.fisheye().unproject(&f).unwrap(), &ray) < 1e-12);
            assert!((view.fisheye_to_virtual(&f).unwrap() - q).norm() < 1e-7);
        }
    }
    // Rays at 90° and beyond have no perspective image.
    let side = view.fisheye().project(&Vector3::new(1.0, 0.0, -0.01)).unwrap();
    assert!(view.fisheye_to_virtual(&side).is_none());
    assert!(VirtualPerspective::new(wide_equidistant(), 64, 64, 171.0 * DEG).is_err());
    assert!(VirtualPerspective::new(wide_equidistant(), 64, 64, 0.0).is_err());
}

#[test]
fn virtual_perspective_remap_reproduces_the_scene() {
    let f = 190.0 / (100.0 * DEG);
    let fisheye = Camera::fisheye_equidistant(400, 400, f, f, 199.5, 199.5).unwrap();
    let src = Image::from_fn(400, 400, |x, y| {
        fisheye.unproject(&Vector2::new(x as f64, y as f64)).map_or(0.0, |b| pattern(&b))
    });
    let view = VirtualPerspective::new(fisheye, 300, 300, 160.0 * DEG).unwrap();
    let table = view.remap_table();
    let out = table.apply(&src, -1.0f32);
    let (mut sum, mut worst) = (0.0f64, 0.0f32);
    for y in 0..300 {
        for x in 0..300 {
            let b = view.camera().unproject(&Vector2::new(x as f64, y as f64)).unwrap();
            let err = (out.get(x, y) - pattern(&b)).abs();
            sum += err as f64;
            worst = worst.max(err);
        }
    }
    let mean = sum / 90000.0;
    assert!(mean < 0.3 && worst < 4.0, "remap error mean {mean}, max {worst} grey levels");
    // u8 and RGB buffers go through the same table.
    let gray = table.apply(&src.map(|v| v.round().clamp(0.0, 255.0) as u8), 0u8);
    let rgb = table.apply(&src.map(|v| [v.round().clamp(0.0, 255.0) as u8; 3]), [0u8; 3]);
    assert_eq!(gray.get(150, 150), rgb.get(150, 150)[0]);
    assert!((gray.get(150, 150) as f32 - out.get(150, 150)).abs() <= 1.0 + 1e-3, "rounded source and output");
}

#[test]
fn remap_fills_pixels_seen_outside_the_source() {
    let view = VirtualPerspective::new(mynteye(), 200, 100, 170.0 * DEG).unwrap();
    let table = view.remap_table();
    let src = Image::filled(752, 480, 200u8);
    let out = table.apply(&src, 7u8);
    // The corners of a 170° view lie outside the 752×480 fisheye frame; the centre is inside.
    assert_eq!(out.get(0, 0), 7);
    assert_eq!(out.get(100, 50), 200);
    let centre = table.source(100, 50).unwrap();
    assert!(
        (view.fisheye().unproject(&centre).unwrap()
            - view.camera().unproject(&Vector2::new(100.0, 50.0)).unwrap())
        .norm()
            < 1e-5
    );
}

#[test]
fn strong_distortion_unprojects_near_the_rim_of_its_invertible_range() {
    // Found by `ray_round_trip`: a ray at 97 % of the largest incidence angle of a pinhole with
    // strong k1 and opposite k2, where full Newton steps oscillate.
    let distortion = [0.09770502625132206, -0.002425951831706692, 0.0, 0.0, 0.0];
    let cam = Camera::new(800, 600, 100.0, 80.0, 240.0, 180.0, CameraModel::Pinhole { distortion }).unwrap();
    let theta = 0.9582546477933752 * cam.max_incidence_angle().min(80.0 * DEG);
    let ray = Vector3::new(theta.sin(), 0.0, theta.cos());
    let px = cam.project(&(ray * 0.1)).unwrap();
    let back = cam.unproject(&px).expect("a projected pixel unprojects");
    assert!(angle_between(&back, &ray) < 1e-9);
}

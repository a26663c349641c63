//! Calibration of synthetic boards with known intrinsics and distortion: exact corner
//! projections with seeded noise, and boards rasterised through the camera model and detected.

mod common;

use common::{board_poses, pixel_rays, project_corners, render_board};
use markerless_calib::{calibrate, detect_chessboard, BoardSize, Lens};
use markerless_geom::{Camera, CameraModel};
use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const BOARD: BoardSize = BoardSize { cols: 9, rows: 6 };
const SQUARE: f64 = 0.03;

fn noisy(views: &[Vec<Vector2<f64>>], sigma: f64, seed: u64) -> Vec<Vec<Vector2<f64>>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma).unwrap();
    views
        .iter()
        .map(|v| v.iter().map(|p| p + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng))).collect())
        .collect()
}

/// Asserts every intrinsic is within `k` reported standard deviations (plus `floor`) of the truth.
fn assert_within_std(truth: &[f64], got: &[f64], std: &[f64], k: f64, floor: f64) {
    for (i, ((t, g), s)) in truth.iter().zip(got).zip(std).enumerate() {
        assert!(*s > 0.0 && s.is_finite(), "param {i}: std {s}");
        assert!((t - g).abs() <= k * s + floor, "param {i}: truth {t}, estimate {g}, std {s}");
    }
}

#[test]
fn recovers_pinhole_intrinsics_and_distortion_from_noisy_corners() {
    let truth = Camera::new(
        640,
        480,
        520.0,
        515.0,
        328.0,
        243.0,
        CameraModel::Pinhole { distortion: [-0.28, 0.09, 0.0012, -0.0007, -0.01] },
    )
    .unwrap();
    let poses = board_poses(BOARD, SQUARE, 12, 0.45, 0.6, 7);
    let exact: Vec<_> = poses.iter().map(|p| project_corners(&truth, p, BOARD, SQUARE)).collect();
    let sigma = 0.1;
    let cal = calibrate(&noisy(&exact, sigma, 11), BOARD, SQUARE, (640, 480), Lens::Pinhole).unwrap();
    assert!(cal.converged);
    // RMS of 2-D Gaussian noise is σ√2 per corner, less the fitted degrees of freedom.
    let expected = sigma * 2f64.sqrt();
    assert!((cal.rms_px - expected).abs() < 0.15 * expected, "rms {}", cal.rms_px);
    assert_within_std(&truth.params(), &cal.camera.params(), &cal.intrinsics_std, 4.0, 1e-9);
    assert!(cal.views.iter().all(|v| !v.outlier));
    for (v, p) in cal.views.iter().zip(&poses) {
        assert!((v.cam_from_board.translation - p.translation).norm() < 2e-3, "pose translation");
    }
}

#[test]
fn exact_corners_give_the_exact_camera() {
    let truth = Camera::new(
        800,
        600,
        610.0,
        612.0,
        401.0,
        297.0,
        CameraModel::Pinhole { distortion: [0.12, -0.2, -0.001, 0.0015, 0.05] },
    )
    .unwrap();
    let poses = board_poses(BOARD, SQUARE, 6, 0.5, 0.7, 3);
    let exact: Vec<_> = poses.iter().map(|p| project_corners(&truth, p, BOARD, SQUARE)).collect();
    let cal = calibrate(&exact, BOARD, SQUARE, (800, 600), Lens::Pinhole).unwrap();
    assert!(cal.rms_px < 1e-6, "rms {}", cal.rms_px);
    for (t, g) in truth.params().iter().zip(cal.camera.params()) {
        assert!((t - g).abs() < 1e-5 * t.abs().max(1.0), "truth {t} estimate {g}");
    }
}

#[test]
fn recovers_kannala_brandt_fisheye_from_noisy_corners() {
    let truth = Camera::new(
        800,
        800,
        300.0,
        301.0,
        402.0,
        398.0,
        CameraModel::KannalaBrandt { distortion: [0.04, -0.012, 0.003, -0.0004] },
    )
    .unwrap();
    // Close boards, so the corners reach about 60° off axis.
    let poses = board_poses(BOARD, SQUARE, 12, 0.2, 0.8, 5);
    let exact: Vec<_> = poses.iter().map(|p| project_corners(&truth, p, BOARD, SQUARE)).collect();
    let max_angle = poses
        .iter()
        .flat_map(|p| markerless_calib::board_points(BOARD, SQUARE).into_iter().map(move |x| p.act(&x)))
        .map(|x| x.xy().norm().atan2(x.z))
        .fold(0.0, f64::max);
    assert!(max_angle > 0.8, "fixture reaches {max_angle} rad only");
    let cal = calibrate(&noisy(&exact, 0.1, 13), BOARD, SQUARE, (800, 800), Lens::KannalaBrandt).unwrap();
    assert!(cal.converged);
    assert!(cal.rms_px < 0.16, "rms {}", cal.rms_px);
    assert_within_std(&truth.params(), &cal.camera.params(), &cal.intrinsics_std, 4.0, 1e-9);
}

#[test]
fn rendered_boards_are_detected_and_calibrated() {
    let (w, h) = (480usize, 360usize);
    let truth = Camera::new(
        w as u32,
        h as u32,
        400.0,
        398.0,
        243.0,
        178.0,
        CameraModel::Pinhole { distortion: [-0.2, 0.05, 0.0, 0.0, 0.0] },
    )
    .unwrap();
    let k = 3;
    let rays = pixel_rays(&truth, k);
    let poses = board_poses(BOARD, SQUARE, 5, 0.55, 0.5, 21);
    let mut views = Vec::new();
    for (i, pose) in poses.iter().enumerate() {
        let img = render_board(&rays, (w, h), k, pose, BOARD, SQUARE);
        let corners = detect_chessboard(&img, BOARD).unwrap_or_else(|e| panic!("view {i}: {e}"));
        let exact = project_corners(&truth, pose, BOARD, SQUARE);
        // Same order as the board points, up to the board's 180° symmetry.
        let errors = |c: &mut dyn Iterator<Item = &Vector2<f64>>| -> Vec<f64> {
            c.zip(&exact).map(|(a, b)| (a - b).norm()).collect()
        };
        let (direct, turned) = (errors(&mut corners.iter()), errors(&mut corners.iter().rev()));
        let e = if direct.iter().sum::<f64>() < turned.iter().sum::<f64>() { direct } else { turned };
        let rms = (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt();
        let max = e.iter().copied().fold(0.0, f64::max);
        // Unbiased (mean error < 0.02 px here) but 3×3 supersampling quantises the edges and
        // foreshortening and distortion bend the squares inside the refinement window.
        assert!(rms < 0.15 && max < 0.35, "view {i}: corner error rms {rms} max {max} px");
        views.push(corners);
    }
    let cal = calibrate(&views, BOARD, SQUARE, (w as u32, h as u32), Lens::Pinhole).unwrap();
    assert!(cal.rms_px < 0.08, "rms {}", cal.rms_px);
    let (fx, fy) = cal.camera.focal();
    let (cx, cy) = cal.camera.principal_point();
    assert!((fx / 400.0 - 1.0).abs() < 0.005 && (fy / 398.0 - 1.0).abs() < 0.005, "focal {fx} {fy}");
    assert!((cx - 243.0).abs() < 2.0 && (cy - 178.0).abs() < 2.0, "principal point {cx} {cy}");
    assert!((cal.camera.model().distortion()[0] + 0.2).abs() < 0.02);
}

//! Detection and calibration on OpenCV's real stereo chessboard photos (`../shared/data`,
//! 9x6 inner corners, 640x480): every image's board is found, in board order, and agrees with
//! the known planar geometry once undistorted with OpenCV's shipped calibration.

mod common;

use markerless_calib::{
    board_points, calibrate_folder, detect_chessboard, zhang::homography, BoardSize, Lens,
};
use markerless_geom::{Camera, CameraModel};
use nalgebra::{Vector2, Vector3};
use std::path::PathBuf;

const BOARD: BoardSize = BoardSize { cols: 9, rows: 6 };

fn data_dir() -> PathBuf {
    common::shared_data("opencv_samples/chessboard_stereo_calib")
}

fn images(prefix: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(data_dir())
        .expect("shared chessboard data")
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap().to_str().unwrap().starts_with(prefix))
        .filter(|p| p.extension().is_some_and(|e| e == "jpg"))
        .collect();
    v.sort();
    v
}

/// OpenCV's reference calibration of the left camera (`left_intrinsics.yml`).
fn left_reference() -> Camera {
    Camera::new(
        640,
        480,
        535.915_733_961_632,
        535.915_733_961_632,
        342.283_154_733_083_7,
        235.570_829_097_881_7,
        CameraModel::Pinhole {
            distortion: [
                -0.266_372_609_096_606_8,
                -0.038_588_898_922_304_65,
                0.001_783_194_704_285_296,
                -0.000_281_221_004_411_154_7,
                0.238_391_530_808_784_9,
            ],
        },
    )
    .unwrap()
}

#[test]
fn left_boards_match_the_planar_board_after_reference_undistortion() {
    let camera = left_reference();
    let planar: Vec<Vector2<f64>> = board_points(BOARD, 1.0).iter().map(|p| p.xy()).collect();
    let paths = images("left");
    assert_eq!(paths.len(), 13);
    for path in paths {
        let img = markerless_image::load_gray(&path).unwrap().to_f32();
        let corners = detect_chessboard(&img, BOARD).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(corners.len(), 54);
        // Undistorted normalised coordinates scaled back to pixels: an exact homography image of
        // the board when corners and their order are right.
        let ideal: Vec<Vector2<f64>> = corners
            .iter()
            .map(|c| {
                let b = camera.unproject(c).unwrap();
                Vector2::new(535.9 * b.x / b.z, 535.9 * b.y / b.z)
            })
            .collect();
        let h = homography(&planar, &ideal).unwrap();
        let rms = (planar
            .iter()
            .zip(&ideal)
            .map(|(x, u)| {
                let p = h * Vector3::new(x.x, x.y, 1.0);
                (Vector2::new(p.x / p.z, p.y / p.z) - u).norm_squared()
            })
            .sum::<f64>()
            / 54.0)
            .sqrt();
        assert!(rms < 0.35, "{}: homography residual {rms} px", path.display());
    }
}

#[test]
fn right_boards_are_complete_ordered_grids() {
    for path in images("right") {
        let img = markerless_image::load_gray(&path).unwrap().to_f32();
        let c = detect_chessboard(&img, BOARD).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(c.len(), 54);
        let at = |r: usize, col: usize| c[r * 9 + col];
        for r in 0..6 {
            for col in 0..9 {
                // Each interior corner is near the midpoint of its neighbours along rows and
                // columns, and rows × columns keeps the board's front side towards the camera.
                if (1..8).contains(&col) {
                    let mid = (at(r, col - 1) + at(r, col + 1)) / 2.0;
                    assert!((mid - at(r, col)).norm() < 0.15 * (at(r, col + 1) - at(r, col)).norm());
                }
                if (1..5).contains(&r) {
                    let mid = (at(r - 1, col) + at(r + 1, col)) / 2.0;
                    assert!((mid - at(r, col)).norm() < 0.15 * (at(r + 1, col) - at(r, col)).norm());
                }
            }
        }
        let (x, y) = (at(0, 8) - at(0, 0), at(5, 0) - at(0, 0));
        assert!(x.x * y.y - x.y * y.x > 0.0, "{}: mirrored grid", path.display());
    }
}

#[test]
fn left_camera_calibration_agrees_with_the_reference() {
    // Left and right photos share the folder: calibrate a copy of the left ones.
    let dir = tempfile::tempdir().unwrap();
    for p in images("left") {
        std::fs::copy(&p, dir.path().join(p.file_name().unwrap())).unwrap();
    }
    let left = calibrate_folder(dir.path(), BOARD, 0.025, Lens::Pinhole).unwrap().calibration;
    let reference = left_reference();
    let (fx, fy) = left.camera.focal();
    let (cx, cy) = left.camera.principal_point();
    // The reference fixed fx = fy and is an OpenCV run on OpenCV's own corners.
    assert!((fx / reference.focal().0 - 1.0).abs() < 0.01, "fx {fx}");
    assert!((fy / reference.focal().1 - 1.0).abs() < 0.01, "fy {fy}");
    assert!((cx - reference.principal_point().0).abs() < 3.0, "cx {cx}");
    assert!((cy - reference.principal_point().1).abs() < 3.0, "cy {cy}");
    assert!(left.rms_px < 0.3, "rms {}", left.rms_px);
    assert_eq!(left.views.len(), 13);
}

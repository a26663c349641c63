//! Bad input gives typed errors naming what is wrong: no board anywhere, a wrong board size,
//! one image only, mixed resolutions, an empty folder, invalid square and board sizes.

mod common;

use markerless_calib::{
    calibrate, calibrate_folder, detect_chessboard, BoardSize, CalibError, DetectionFailure, Lens,
};
use markerless_image::{save_gray, GrayImage};
use nalgebra::Vector2;
use std::path::{Path, PathBuf};

const BOARD: BoardSize = BoardSize { cols: 9, rows: 6 };

fn real(name: &str) -> PathBuf {
    common::shared_data("opencv_samples/chessboard_stereo_calib").join(name)
}

fn copy_real(dir: &Path, names: &[&str]) {
    for n in names {
        std::fs::copy(real(n), dir.join(n)).unwrap();
    }
}

#[test]
fn folder_without_any_board_is_rejected_naming_the_folder() {
    let dir = tempfile::tempdir().unwrap();
    for i in 0..3 {
        // Smooth gradients and a single bright disc: corners of no chessboard.
        let img = GrayImage::from_fn(160, 120, |x, y| {
            let d = ((x as f64 - 80.0).powi(2) + (y as f64 - 60.0).powi(2)).sqrt();
            if d < 20.0 + i as f64 {
                230
            } else {
                (x + y) as u8 / 2
            }
        });
        save_gray(&img, &dir.path().join(format!("{i}.png"))).unwrap();
    }
    let err = calibrate_folder(dir.path(), BOARD, 0.025, Lens::Pinhole).unwrap_err();
    assert!(matches!(err, CalibError::NoBoardFound { images: 3, .. }), "{err}");
    assert!(err.to_string().contains(&dir.path().display().to_string()));
}

#[test]
fn wrong_board_size_reports_the_grid_that_was_found() {
    let img = markerless_image::load_gray(&real("left01.jpg")).unwrap().to_f32();
    let err = detect_chessboard(&img, BoardSize { cols: 8, rows: 6 }).unwrap_err();
    assert_eq!(err, DetectionFailure::WrongGrid { found_cols: 9, found_rows: 6, cols: 8, rows: 6 });
    let dir = tempfile::tempdir().unwrap();
    copy_real(dir.path(), &["left01.jpg", "left02.jpg", "left03.jpg"]);
    let err = calibrate_folder(dir.path(), BoardSize { cols: 7, rows: 6 }, 0.025, Lens::Pinhole).unwrap_err();
    assert!(matches!(err, CalibError::NoBoardFound { cols: 7, rows: 6, .. }), "{err}");
}

#[test]
fn one_image_only_is_too_few_views() {
    let dir = tempfile::tempdir().unwrap();
    copy_real(dir.path(), &["left01.jpg"]);
    let err = calibrate_folder(dir.path(), BOARD, 0.025, Lens::Pinhole).unwrap_err();
    assert!(matches!(err, CalibError::TooFewViews { found: 1, needed: 3 }), "{err}");
}

#[test]
fn mixed_resolutions_name_the_odd_image() {
    let dir = tempfile::tempdir().unwrap();
    copy_real(dir.path(), &["left01.jpg", "left02.jpg"]);
    save_gray(&GrayImage::filled(320, 240, 90), &dir.path().join("small.png")).unwrap();
    let err = calibrate_folder(dir.path(), BOARD, 0.025, Lens::Pinhole).unwrap_err();
    match &err {
        CalibError::MixedResolution {
            path,
            width: 320,
            height: 240,
            first_width: 640,
            first_height: 480,
            ..
        } => {
            assert!(path.ends_with("small.png"))
        }
        other => panic!("unexpected {other}"),
    }
    assert!(err.to_string().contains("small.png"));
}

#[test]
fn empty_folder_unreadable_image_and_invalid_sizes() {
    let dir = tempfile::tempdir().unwrap();
    assert!(matches!(
        calibrate_folder(dir.path(), BOARD, 0.025, Lens::Pinhole),
        Err(CalibError::NoImages(_))
    ));
    std::fs::write(dir.path().join("broken.jpg"), b"not a jpeg").unwrap();
    let err = calibrate_folder(dir.path(), BOARD, 0.025, Lens::Pinhole).unwrap_err();
    assert!(matches!(&err, CalibError::Image { path, .. } if path.ends_with("broken.jpg")), "{err}");
    let err = calibrate_folder(dir.path(), BoardSize { cols: 1, rows: 6 }, 0.025, Lens::Pinhole).unwrap_err();
    assert!(matches!(err, CalibError::InvalidBoard { cols: 1, rows: 6 }));
    let views = vec![vec![Vector2::new(1.0, 1.0); 54]; 3];
    let err = calibrate(&views, BOARD, -1.0, (640, 480), Lens::Pinhole).unwrap_err();
    assert!(matches!(err, CalibError::InvalidSquare(_)));
    let short = vec![vec![Vector2::new(1.0, 1.0); 50]; 3];
    let err = calibrate(&short, BOARD, 0.025, (640, 480), Lens::Pinhole).unwrap_err();
    assert!(matches!(err, CalibError::CornerCount { view: 0, got: 50, expected: 54 }));
}

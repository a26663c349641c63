//! Calibration of a folder of chessboard photos: loading, detection in every image, rejection
//! of images without the full board (with the reason), and calibration from the rest.

use crate::calibrate::{calibrate, Calibration, Lens};
use crate::chessboard::{detect_chessboard, BoardSize, DetectionFailure};
use crate::CalibError;
use markerless_image::GrayF32Image;
use nalgebra::Vector2;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Outcome of the board detection in one image.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageDetection {
    /// The image file.
    pub path: PathBuf,
    /// The corners (pixels, [`detect_chessboard`] order), or why the board was not found.
    pub corners: Result<Vec<Vector2<f64>>, DetectionFailure>,
}

/// A folder calibration: per-image detections and the calibration from the detected views.
#[derive(Clone, Debug, PartialEq)]
pub struct FolderCalibration {
    /// Every image in name order.
    pub images: Vec<ImageDetection>,
    /// Calibration; its views are the images with `corners` found, in the same order.
    pub calibration: Calibration,
    /// Wall time of loading and detection, seconds.
    pub detection_s: f64,
    /// Wall time of initialisation and refinement, seconds.
    pub calibration_s: f64,
}

/// The `.png`, `.jpg` and `.jpeg` files of `dir` (any case), sorted by name.
pub fn list_images(dir: &Path) -> Result<Vec<PathBuf>, CalibError> {
    let entries = std::fs::read_dir(dir)
        .map_err(|e| CalibError::Folder { path: dir.to_path_buf(), message: e.to_string() })?;
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && p.extension()
                    .and_then(|e| e.to_str())
                    .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
        })
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(CalibError::NoImages(dir.to_path_buf()));
    }
    Ok(paths)
}

/// Loads `paths` as grey images and checks that they share one size.
pub fn load_images(paths: &[PathBuf]) -> Result<Vec<GrayF32Image>, CalibError> {
    let images = paths
        .par_iter()
        .map(|p| {
            markerless_image::load_gray(p)
                .map(|g| g.to_f32())
                .map_err(|e| CalibError::Image { path: p.clone(), message: e.to_string() })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let (first_width, first_height) = images[0].size();
    for (img, path) in images.iter().zip(paths) {
        let (width, height) = img.size();
        if (width, height) != (first_width, first_height) {
            return Err(CalibError::MixedResolution {
                path: path.clone(),
                width,
                height,
                first: paths[0].clone(),
                first_width,
                first_height,
            });
        }
    }
    Ok(images)
}

/// Detects `board` in every image of `dir` and calibrates a `lens` camera from the images where
/// the full board was found, with squares of `square` metres.
pub fn calibrate_folder(
    dir: &Path,
    board: BoardSize,
    square: f64,
    lens: Lens,
) -> Result<FolderCalibration, CalibError> {
    if board.cols < 2 || board.rows < 2 {
        return Err(CalibError::InvalidBoard { cols: board.cols, rows: board.rows });
    }
    let start = Instant::now();
    let paths = list_images(dir)?;
    let images = load_images(&paths)?;
    let detections: Vec<ImageDetection> = images
        .par_iter()
        .zip(&paths)
        .map(|(img, path)| ImageDetection { path: path.clone(), corners: detect_chessboard(img, board) })
        .collect();
    let detection_s = start.elapsed().as_secs_f64();
    let views: Vec<Vec<Vector2<f64>>> = detections.iter().filter_map(|d| d.corners.clone().ok()).collect();
    if views.is_empty() {
        return Err(CalibError::NoBoardFound {
            dir: dir.to_path_buf(),
            cols: board.cols,
            rows: board.rows,
            images: paths.len(),
        });
    }
    let (w, h) = images[0].size();
    let start = Instant::now();
    let calibration = calibrate(&views, board, square, (w as u32, h as u32), lens)?;
    Ok(FolderCalibration {
        images: detections,
        calibration,
        detection_s,
        calibration_s: start.elapsed().as_secs_f64(),
    })
}

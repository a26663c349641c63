//! Per-photo features: decoding, the size check against the camera, SIFT (RootSIFT) keypoints
//! and descriptors (on the photo shrunk to the feature size limit when it is larger, keypoints
//! in full-resolution pixels), and each keypoint's colour; photos run in parallel.

use std::path::{Path, PathBuf};

use markerless_features::{sift, SiftFeatures, SiftParams};
use markerless_geom::Camera;
use markerless_image::{load_rgb, RgbImage};
use rayon::prelude::*;

use super::shrink::{shrink_area, shrunk_size, to_full_resolution};
use super::PhotoSetError;

/// Features of one photo.
#[derive(Clone, Debug)]
pub struct PhotoFeatures {
    /// The file.
    pub path: PathBuf,
    /// Keypoints and descriptors.
    pub sift: SiftFeatures,
    /// RGB colour at each keypoint (nearest pixel).
    pub colours: Vec<[u8; 3]>,
}

fn extract_one(
    path: &Path,
    camera: &Camera,
    params: &SiftParams,
    max_side: usize,
) -> Result<PhotoFeatures, PhotoSetError> {
    let rgb = load_rgb(path)?;
    let (w, h) = (rgb.width(), rgb.height());
    if (w as u32, h as u32) != (camera.width(), camera.height()) {
        return Err(PhotoSetError::Size {
            path: path.to_owned(),
            width: w,
            height: h,
            camera_width: camera.width(),
            camera_height: camera.height(),
        });
    }
    let failed = |source| PhotoSetError::Features { path: path.to_owned(), source };
    let gray = rgb.to_gray_f32();
    let features = match shrunk_size(w, h, max_side) {
        None => sift(&gray, params).map_err(failed)?,
        Some(small) => {
            let mut f = sift(&shrink_area(&gray, small.0, small.1), params).map_err(failed)?;
            to_full_resolution(&mut f, small, (w, h));
            f
        }
    };
    let colours = features.keypoints.iter().map(|k| colour_at(&rgb, k.x, k.y)).collect();
    Ok(PhotoFeatures { path: path.to_owned(), sift: features, colours })
}

/// The pixel nearest `(x, y)`, clamped into the image.
fn colour_at(img: &RgbImage, x: f32, y: f32) -> [u8; 3] {
    let clamp = |v: f32, n: usize| (v.round().max(0.0) as usize).min(n - 1);
    img.get(clamp(x, img.width()), clamp(y, img.height()))
}

/// Features of every photo in `paths`, in order, found on the photo shrunk so that its larger
/// side is at most `max_side` pixels (0: never shrunk); the error of the first failing photo.
pub fn extract(
    paths: &[PathBuf],
    camera: &Camera,
    params: &SiftParams,
    max_side: usize,
) -> Result<Vec<PhotoFeatures>, PhotoSetError> {
    let results: Vec<Result<PhotoFeatures, PhotoSetError>> =
        paths.par_iter().map(|p| extract_one(p, camera, params, max_side)).collect();
    results.into_iter().collect()
}

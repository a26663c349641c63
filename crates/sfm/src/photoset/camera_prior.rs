//! A first camera for photos that come without a calibration, as COLMAP makes one: the focal
//! length from the EXIF tags of the first photo, else a fixed prior; the principal point at
//! the image centre, no distortion. The mapper then refines it.
//!
//! Focal length in pixels, in order of preference:
//! 1. `FocalLengthIn35mmFilm` (mm): `f35 / 36 × max(width, height)` (a 35 mm frame is 36 mm
//!    wide on its long side);
//! 2. `FocalLength` (mm) with `FocalPlaneXResolution` and `FocalPlaneResolutionUnit` (sensor
//!    pixels per inch, cm, mm or µm);
//! 3. [`PRIOR_FOCAL_FACTOR`] `× max(width, height)`.
//!
//! A focal length found in EXIF outside `[0.1, 10] × max(width, height)` is not believed.
//!
//! Pixels are used as stored in the file: the EXIF `Orientation` tag is not applied (the
//! cameras of the model are those of the sensor as it recorded the image; a photo stored
//! landscape and shown portrait stays landscape here, with the matching focal).

use std::path::{Path, PathBuf};

use exif::{In, Tag, Value};
use markerless_geom::Camera;
use serde::Serialize;

use super::PhotoSetError;

/// The focal length, as a multiple of the larger image side, of a photo without EXIF focal
/// (COLMAP's prior).
pub const PRIOR_FOCAL_FACTOR: f64 = 1.2;

/// Where the focal length of a [`CameraPrior`] came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FocalSource {
    /// EXIF `FocalLengthIn35mmFilm`.
    #[serde(rename = "exif_35mm")]
    Exif35mm,
    /// EXIF `FocalLength` and the focal-plane resolution.
    ExifSensor,
    /// No usable EXIF: [`PRIOR_FOCAL_FACTOR`] × the larger side.
    Prior,
}

/// The camera assumed for a photo set before refinement.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraPrior {
    /// Pinhole camera, principal point at the centre, no distortion.
    pub camera: Camera,
    /// Where `fx = fy` came from.
    pub source: FocalSource,
    /// The photo whose EXIF was read (the first).
    pub photo: PathBuf,
}

fn rational(exif: &exif::Exif, tag: Tag) -> Option<f64> {
    match &exif.get_field(tag, In::PRIMARY)?.value {
        Value::Rational(v) => v.first().map(|r| r.to_f64()),
        Value::SRational(v) => v.first().map(|r| r.to_f64()),
        other => other.get_uint(0).map(f64::from),
    }
}

fn unsigned(exif: &exif::Exif, tag: Tag) -> Option<u32> {
    exif.get_field(tag, In::PRIMARY)?.value.get_uint(0)
}

/// The EXIF focal length of the photo `path` of `width` × `height` pixels, in pixels, and its
/// source; `None` when the file has no EXIF or no believable focal tags.
pub fn exif_focal_px(path: &Path, width: u32, height: u32) -> Option<(f64, FocalSource)> {
    let file = std::fs::File::open(path).ok()?;
    let exif = exif::Reader::new().read_from_container(&mut std::io::BufReader::new(file)).ok()?;
    let side = width.max(height) as f64;
    let believable = |f: f64| (f.is_finite() && (0.1 * side..=10.0 * side).contains(&f)).then_some(f);
    let from_35mm = unsigned(&exif, Tag::FocalLengthIn35mmFilm)
        .filter(|&f| f > 0)
        .and_then(|f35| believable(f35 as f64 / 36.0 * side))
        .map(|f| (f, FocalSource::Exif35mm));
    from_35mm.or_else(|| {
        let focal_mm = rational(&exif, Tag::FocalLength)?;
        let per_unit = rational(&exif, Tag::FocalPlaneXResolution)?;
        let unit_mm = match unsigned(&exif, Tag::FocalPlaneResolutionUnit).unwrap_or(2) {
            2 => 25.4,
            3 => 10.0,
            4 => 1.0,
            5 => 1e-3,
            _ => return None,
        };
        believable(focal_mm * per_unit / unit_mm).map(|f| (f, FocalSource::ExifSensor))
    })
}

/// Width and height of an image file, from its header.
fn dimensions(path: &Path) -> Result<(u32, u32), PhotoSetError> {
    image::image_dimensions(path).map_err(|source| {
        PhotoSetError::Decode(markerless_image::CodecError { path: path.to_owned(), source })
    })
}

/// The camera of the photos `paths` (at least one), from the first photo's EXIF or the prior.
/// Every photo must have the first one's size (one camera per set this round).
pub fn camera_prior(paths: &[PathBuf]) -> Result<CameraPrior, PhotoSetError> {
    let Some(first) = paths.first() else { return Err(PhotoSetError::NoImages { dir: PathBuf::new() }) };
    let (width, height) = dimensions(first)?;
    for path in &paths[1..] {
        let (w, h) = dimensions(path)?;
        if (w, h) != (width, height) {
            return Err(PhotoSetError::MixedSizes {
                path: path.clone(),
                width: w,
                height: h,
                first: first.clone(),
                first_width: width,
                first_height: height,
            });
        }
    }
    let (f, source) = exif_focal_px(first, width, height)
        .unwrap_or((PRIOR_FOCAL_FACTOR * width.max(height) as f64, FocalSource::Prior));
    let (cx, cy) = ((width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0);
    let camera = Camera::pinhole(width, height, f, f, cx, cy)
        .map_err(|source| PhotoSetError::Prior { path: first.clone(), source })?;
    Ok(CameraPrior { camera, source, photo: first.clone() })
}

/// Whether the `camera.json` text says the camera is calibrated (`"calibrated": true`); any
/// other value or its absence means not calibrated.
pub fn declared_calibrated(camera_json: &str) -> bool {
    serde_json::from_str::<serde_json::Value>(camera_json)
        .ok()
        .and_then(|v| v.get("calibrated").and_then(serde_json::Value::as_bool))
        .unwrap_or(false)
}

/// How far the refined intrinsics `refined` (`[fx, fy, cx, cy, distortion…]`, as the mapper
/// reports them) move a pixel through distortion alone, compared with `given`: the largest
/// shift, pixels, over a 9 × 9 grid of the image, both with `given`'s focal length and
/// principal point. `None` when `refined` does not fit `given`'s model.
pub fn distortion_change_px(given: &Camera, refined: &[f64]) -> Option<f64> {
    let mut params = given.params();
    if refined.len() != params.len() {
        return None;
    }
    params[4..].copy_from_slice(&refined[4..]);
    let other = given.with_params(&params).ok()?;
    let (w, h) = (given.width() as f64 - 1.0, given.height() as f64 - 1.0);
    let mut worst: f64 = 0.0;
    for i in 0..9 {
        for j in 0..9 {
            let pixel = nalgebra::Vector2::new(w * i as f64 / 8.0, h * j as f64 / 8.0);
            let Some(ray) = given.unproject(&pixel) else { continue };
            if let Some(p) = other.project(&ray) {
                worst = worst.max((p - pixel).norm());
            }
        }
    }
    Some(worst)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calibrated_flag() {
        assert!(declared_calibrated(r#"{"model": "pinhole", "calibrated": true}"#));
        assert!(!declared_calibrated(r#"{"model": "pinhole", "calibrated": false}"#));
        assert!(!declared_calibrated(r#"{"model": "pinhole"}"#));
        assert!(!declared_calibrated(r#"{"calibrated": "yes"}"#));
    }

    #[test]
    fn distortion_change_is_zero_for_the_same_lens_and_grows_with_k1() {
        let cam = Camera::pinhole(4032, 3024, 3136.0, 3136.0, 2015.5, 1511.5).unwrap();
        let same = cam.params();
        assert!(distortion_change_px(&cam, &same).unwrap() < 1e-9);
        let mut k1 = same.clone();
        k1[4] = 0.04;
        // Corner: normalised radius r = 2520 / 3136, shift ≈ k1 r³ f ≈ 65 px.
        let shift = distortion_change_px(&cam, &k1).unwrap();
        assert!((shift - 0.04 * (2520.0f64 / 3136.0).powi(3) * 3136.0).abs() < 1.0, "{shift}");
        assert!(distortion_change_px(&cam, &same[..4]).is_none());
    }
}

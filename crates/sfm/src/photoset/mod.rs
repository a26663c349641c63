//! Structure from motion for an unordered set of photos taken with one known camera: SIFT
//! (RootSIFT) per photo, pair selection, matching and geometric verification, tracks from the
//! correspondence graph, then the incremental mapper in next-best-view order.

mod camera_prior;
mod extract;
mod graph;
mod matching;
mod shrink;

use std::path::{Path, PathBuf};
use std::time::Instant;

use markerless_features::{FeatureError, MatchParams, SiftParams, VerifyParams};
use markerless_geom::{Camera, CameraError};
use markerless_image::{image_files, CodecError};
use nalgebra::Vector2;
use serde::Serialize;

pub use camera_prior::{
    camera_prior, declared_calibrated, distortion_change_px, exif_focal_px, CameraPrior, FocalSource,
    PRIOR_FOCAL_FACTOR,
};
pub use extract::{extract, PhotoFeatures};
pub use graph::{build_tracks, same_position, GraphTracks, PairMatches};
pub use matching::{match_pairs, select_pairs};

use crate::mapper::{map_photos, MapError, MapReport, MapperOptions, PhotoTracks};
use crate::scene::Scene;

/// Settings of [`reconstruct`].
#[derive(Clone, Debug, PartialEq)]
pub struct PhotoSetOptions {
    /// Detector and descriptor: RootSIFT, contrast threshold 0.02 (COLMAP's peak threshold
    /// 0.02 / 3 scales, half OpenCV's default: wide baselines need the weaker features too),
    /// lowered down to 0.005 for a photo with fewer than 500 keypoint positions (a weakly
    /// textured object: its few strong corners alone rarely chain through three photos); at
    /// most 8192 keypoints per photo (COLMAP's cap), the strongest spread over the photo.
    pub sift: SiftParams,
    /// SIFT runs on photos shrunk so that their larger side is at most this many pixels
    /// (COLMAP's 3200; 0: never shrunk); keypoints are in full-resolution pixels.
    pub max_image_size: usize,
    /// Descriptor matching (ratio 0.8 and mutual test by default).
    pub matching: MatchParams,
    /// Two-view verification (no relative-pose polish by default); its seed is replaced per
    /// pair from the mapper's.
    pub verify: VerifyParams,

    /// Sets of at most this many photos match every pair.
    pub exhaustive_max: usize,
    /// Larger sets match each photo with this many successors by file name …
    pub sequential_overlap: usize,
    /// … and with this many most similar photos by VLAD vector.
    pub retrieval_top_k: usize,
    /// The incremental mapper. Defaults as COLMAP's: 4 px errors accepted (its triangulation
    /// and filtering threshold; wide-baseline SIFT positions are noisier than KLT tracks) and
    /// an initial pair seeing its points under 16° or more (a narrow baseline leaves rotation
    /// and translation confused and the first points' depths poor); a photo seeing 5 to 19
    /// landmarks may register on them and its two-view tracks' rays together (20 in all);
    /// adjustments stop after 10 iterations (measured on the Middlebury rings: 20 or 40 give
    /// the same poses to 0.01°, at 1.5–2.5× the mapping time).
    pub mapper: MapperOptions,
}

impl Default for PhotoSetOptions {
    fn default() -> Self {
        Self {
            sift: SiftParams {
                contrast_threshold: 0.02,
                min_features: 500,
                min_contrast_threshold: 0.005,
                max_features: Some(8192),
                ..SiftParams::default()
            },
            max_image_size: 3200,
            matching: MatchParams::default(),
            // The mapper estimates its own initial pose: the pairs' poses are not needed.
            verify: VerifyParams { refine_pose: false, ..VerifyParams::default() },
            exhaustive_max: 50,
            sequential_overlap: 10,
            retrieval_top_k: 10,
            mapper: MapperOptions {
                max_error_px: 4.0,
                min_initial_angle_deg: 16.0,
                min_points_with_rays: 5,
                ba_max_iterations: 10,
                ..MapperOptions::default()
            },
        }
    }
}

/// Wall time per stage, seconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct StageTimes {
    /// Decoding and SIFT.
    pub features: f64,
    /// Pair selection, matching and verification.
    pub matching: f64,
    /// Tracks from the correspondence graph.
    pub tracks: f64,
    /// Incremental mapping.
    pub mapping: f64,
}

/// What [`reconstruct`] did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PhotoSetReport {
    /// Photo file names; scene frame `i` is photo `i`.
    pub images: Vec<String>,
    /// Keypoints over all photos.
    pub keypoints: usize,
    /// Pairs matched.
    pub pairs_matched: usize,
    /// Pairs with a verified geometry.
    pub pairs_verified: usize,
    /// Tracks (of two or more photos) given to the mapper.
    pub tracks: usize,
    /// Tracks dropped for seeing one photo twice.
    pub ambiguous_tracks: usize,
    /// The mapper's report.
    pub map: MapReport,
    /// Wall time per stage.
    pub timings_s: StageTimes,
}

/// Why a photo set could not be reconstructed.
#[derive(Debug, thiserror::Error)]
pub enum PhotoSetError {
    /// The folder could not be listed.
    #[error("{dir}: {source}")]
    ReadDir {
        /// The folder.
        dir: PathBuf,
        /// What the file system said.
        #[source]
        source: std::io::Error,
    },
    /// The folder holds no images.
    #[error("{dir}: no .png/.jpg/.jpeg images in this folder; pass the folder that holds the photos")]
    NoImages {
        /// The folder.
        dir: PathBuf,
    },
    /// A single photo cannot be reconstructed.
    #[error("{path}: the only image; structure from motion needs at least two overlapping photos")]
    OneImage {
        /// The photo.
        path: PathBuf,
    },
    /// A photo could not be decoded.
    #[error(transparent)]
    Decode(#[from] CodecError),
    /// A photo's size differs from the camera's.
    #[error(
        "{path}: image is {width}x{height} but the camera is {camera_width}x{camera_height}; pass the camera.json calibrated for these photos (unresized)"
    )]
    Size {
        /// The photo.
        path: PathBuf,
        /// Its width, pixels.
        width: usize,
        /// Its height, pixels.
        height: usize,
        /// The camera's width, pixels.
        camera_width: u32,
        /// The camera's height, pixels.
        camera_height: u32,
    },
    /// The photos differ in size (one camera per set this round).
    #[error(
        "{path}: image is {width}x{height} but {first} is {first_width}x{first_height}; photos of different sizes need one camera each, which is not supported yet: reconstruct each size in its own folder"
    )]
    MixedSizes {
        /// The photo of another size.
        path: PathBuf,
        /// Its width, pixels.
        width: u32,
        /// Its height, pixels.
        height: u32,
        /// The first photo.
        first: PathBuf,
        /// Its width, pixels.
        first_width: u32,
        /// Its height, pixels.
        first_height: u32,
    },
    /// No camera could be made from a photo's size and focal length.
    #[error("{path}: no camera from its size and EXIF focal length: {source}")]
    Prior {
        /// The photo.
        path: PathBuf,
        /// What the camera model said.
        #[source]
        source: CameraError,
    },
    /// Feature extraction failed.
    #[error("{path}: features: {source}")]
    Features {
        /// The photo.
        path: PathBuf,
        /// What failed.
        #[source]
        source: FeatureError,
    },
    /// Retrieval of similar photos failed.
    #[error("choosing photo pairs by similarity: {source}")]
    Retrieval {
        /// What failed.
        #[source]
        source: FeatureError,
    },
    /// Matching or verifying a pair failed.
    #[error("{} / {}: {what}: {source}", .a.display(), .b.display())]
    Matching {
        /// First photo.
        a: PathBuf,
        /// Second photo.
        b: PathBuf,
        /// The stage.
        what: &'static str,
        /// What failed.
        #[source]
        source: FeatureError,
    },
    /// The mapper failed.
    #[error("mapping: {0}")]
    Map(#[from] MapError),
}

/// The photos of `dir` (`.png`/`.jpg`/`.jpeg`, sorted by name); at least two.
pub fn list_photos(dir: &Path) -> Result<Vec<PathBuf>, PhotoSetError> {
    let files = image_files(dir).map_err(|source| PhotoSetError::ReadDir { dir: dir.to_owned(), source })?;
    match files.as_slice() {
        [] => Err(PhotoSetError::NoImages { dir: dir.to_owned() }),
        [one] => Err(PhotoSetError::OneImage { path: one.clone() }),
        _ => Ok(files),
    }
}

fn file_name(p: &Path) -> String {
    p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned())
}

/// The mapper's input: pixels and colours of the graph's tracks (colour of the first view).
fn photo_tracks(photos: &[PhotoFeatures], graph: &GraphTracks) -> PhotoTracks {
    let kp = |i: u32, k: u32| photos[i as usize].sift.keypoints[k as usize];
    PhotoTracks {
        names: photos.iter().map(|p| file_name(&p.path)).collect(),
        tracks: graph
            .tracks
            .iter()
            .map(|t| {
                t.iter().map(|&(i, k)| (i, Vector2::new(kp(i, k).x as f64, kp(i, k).y as f64))).collect()
            })
            .collect(),
        colours: graph.tracks.iter().map(|t| photos[t[0].0 as usize].colours[t[0].1 as usize]).collect(),
    }
}

/// Reconstructs the photos `paths` (at least two) taken with `camera`.
pub fn reconstruct(
    paths: &[PathBuf],
    camera: &Camera,
    opts: &PhotoSetOptions,
) -> Result<(Scene, PhotoSetReport), PhotoSetError> {
    match paths {
        [] => return Err(PhotoSetError::NoImages { dir: PathBuf::new() }),
        [one] => return Err(PhotoSetError::OneImage { path: one.clone() }),
        _ => {}
    }
    let clock = Instant::now();
    let photos = extract(paths, camera, &opts.sift, opts.max_image_size)?;
    let features = clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    let pairs = select_pairs(&photos, opts)?;
    let verified = match_pairs(&photos, &pairs, camera, opts)?;
    let matching = clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    let point_of: Vec<Vec<u32>> = photos
        .iter()
        .map(|p| same_position(&p.sift.keypoints.iter().map(|k| (k.x, k.y)).collect::<Vec<_>>()))
        .collect();
    let graph = build_tracks(&point_of, &verified);
    let input = photo_tracks(&photos, &graph);
    let tracks = clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    let (scene, map) = map_photos(&input, camera, &opts.mapper)?;
    let mapping = clock.elapsed().as_secs_f64();
    let report = PhotoSetReport {
        images: input.names,
        keypoints: point_of.iter().map(Vec::len).sum(),
        pairs_matched: pairs.len(),
        pairs_verified: verified.len(),
        tracks: graph.tracks.len(),
        ambiguous_tracks: graph.ambiguous,
        map,
        timings_s: StageTimes { features, matching, tracks, mapping },
    };
    Ok((scene, report))
}

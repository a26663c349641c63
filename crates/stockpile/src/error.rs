//! What can go wrong while measuring a pile; every message names the file or frame and says what
//! to do.

use std::path::PathBuf;

use markerless_geom::CameraFileError;
use markerless_imu::{ImuLogError, ScaleError};
use markerless_sfm::{MapError, WorkspaceError};
use markerless_track::VideoInputError;
use markerless_video::VideoError;
use markerless_volume::{RulerError, VolumeError};

/// Why the stockpile job stopped.
#[derive(Debug, thiserror::Error)]
pub enum StockpileError {
    /// The video or its camera could not be read, do not fit, or tracking stopped.
    #[error(transparent)]
    Input(#[from] VideoInputError),
    /// Tracking ran but left nothing a model can be built from.
    #[error("{}: {problem}", video.display())]
    Untrackable {
        /// The video.
        video: PathBuf,
        /// What is missing.
        problem: Untrackable,
    },
    /// Mapping found no model.
    #[error("{}: reconstruction failed: {source}", video.display())]
    Map {
        /// The video.
        video: PathBuf,
        /// Why.
        source: MapError,
    },
    /// A workspace file could not be read or written.
    #[error(transparent)]
    Workspace(#[from] WorkspaceError),
    /// Neither an IMU log nor a ruler length was given.
    #[error(
        "reconstructed {registered} of {keyframes} keyframes up to scale (model in {}); a metric volume needs the phone's IMU log (--imu imu.csv) or a ruler of known length in view (--ruler-length M)",
        sparse.display()
    )]
    NoScaleSource {
        /// Keyframes registered.
        registered: usize,
        /// Keyframes tracked.
        keyframes: usize,
        /// Where the up-to-scale model was written.
        sparse: PathBuf,
    },
    /// Re-scaling was asked for with neither an IMU log nor a ruler.
    #[error("a metric scale needs --imu imu.csv or --ruler-length M with --video V")]
    NoScaleInput,
    /// The IMU log could not be read.
    #[error(transparent)]
    ImuLog(#[from] ImuLogError),
    /// The IMU gave no scale.
    #[error("metric scale from {}: {source}", imu.display())]
    Scale {
        /// The IMU log.
        imu: PathBuf,
        /// Why.
        source: ScaleError,
    },
    /// The ruler was not measured.
    #[error("{}: --ruler-length {length_m}: {source}", video.display())]
    Ruler {
        /// The video the keyframes come from.
        video: PathBuf,
        /// The ruler's length given, m.
        length_m: f64,
        /// Why.
        source: RulerError,
    },
    /// Without an IMU, up comes from the ground plane, and none was found.
    #[error("orienting the ruler-scaled model: up comes from the ground plane without an IMU: {0}")]
    Orientation(VolumeError),
    /// A registered frame has no time.
    #[error("frame {frame} of the model has no timestamp ({known} known); is frames.csv for this video?")]
    NoTimestamp {
        /// Frame index.
        frame: u32,
        /// Frame times known.
        known: usize,
    },
    /// The video has fewer frames than the model registered.
    #[error(
        "{}: the model has {registered} registered keyframes but the video yielded only {yielded}; pass the video the workspace was built from",
        video.display()
    )]
    MissingViews {
        /// The video.
        video: PathBuf,
        /// Frames the model registered.
        registered: usize,
        /// Of them, frames found in the video.
        yielded: usize,
    },
    /// The model holds no camera.
    #[error("{}: the model has no camera; run reconstruct again", scene.display())]
    NoCamera {
        /// The model file.
        scene: PathBuf,
    },
    /// The volume stage failed.
    #[error(transparent)]
    Volume(#[from] VolumeError),
    /// A report file could not be written.
    #[error("writing {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// Why a tracked video cannot be mapped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Untrackable {
    /// A single frame.
    #[error("only {0} frame: tracking needs a video of at least 2 frames")]
    OneFrame(usize),
    /// No corner was tracked from one frame to the next.
    #[error("no corner could be tracked through the {frames} frames of {width}x{height} pixels: the video is too small, blurred or featureless")]
    NoTracks {
        /// Frames tracked.
        frames: usize,
        /// Frame width, pixels.
        width: u32,
        /// Frame height, pixels.
        height: u32,
    },
    /// The camera never moves enough for a second keyframe.
    #[error(
        "only 1 keyframe in {0} frames: there is no camera motion; film while walking around the subject"
    )]
    NoMotion(usize),
}

impl From<CameraFileError> for StockpileError {
    fn from(e: CameraFileError) -> Self {
        Self::Input(e.into())
    }
}

impl From<VideoError> for StockpileError {
    fn from(e: VideoError) -> Self {
        Self::Input(e.into())
    }
}

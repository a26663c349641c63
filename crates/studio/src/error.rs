//! What can go wrong while learning a studio; every message names the file or stream and says
//! what to do.

use std::path::PathBuf;

use markerless_container::ContainerError;
use markerless_geom::CameraFileError;
use markerless_sfm::{MapError, ModelFileError};
use markerless_track::VideoInputError;
use markerless_video::VideoError;

/// Why the studio job stopped.
#[derive(Debug, thiserror::Error)]
pub enum StudioError {
    /// The video or its camera could not be read, do not fit, or tracking stopped.
    #[error(transparent)]
    Input(#[from] VideoInputError),
    /// Mapping found no model.
    #[error("{}: reconstruction failed: {source}", video.display())]
    Map {
        /// The video.
        video: PathBuf,
        /// Why.
        source: MapError,
    },
    /// The options do not fit the input.
    #[error("options: {0}")]
    Options(String),
    /// The two streams could not be aligned in time.
    #[error("time alignment of the TV and fisheye streams: {0}")]
    TimeAlignment(String),
    /// The rig between the two cameras could not be found.
    #[error("rig between the TV camera and the fisheye: {0}")]
    Rig(String),
    /// A model file could not be read or written.
    #[error(transparent)]
    Model(#[from] ModelFileError),
    /// A map file could not be read or written.
    #[error("{}: {reason}", path.display())]
    MapFile {
        /// The file.
        path: PathBuf,
        /// What is wrong and what to do.
        reason: String,
    },
    /// A flag of `place` does not fit the map or the keyframe.
    #[error("{flag}: {reason}")]
    Place {
        /// The flag.
        flag: &'static str,
        /// What is wrong and what to do.
        reason: String,
    },
    /// A frame could not be placed against the map.
    #[error("relocalisation failed: {0}")]
    Lost(String),
    /// The virtual object's OBJ file could not be read.
    #[error("{}: {reason}", path.display())]
    Object {
        /// The OBJ file.
        path: PathBuf,
        /// What is wrong and what to do.
        reason: String,
    },
    /// No plane could be fitted inside the rectangle.
    #[error("--rect: no plane: {0}")]
    NoPlane(String),
    /// The binary map file is damaged or of another version.
    #[error("{}: {source}", path.display())]
    MapContainer {
        /// The file.
        path: PathBuf,
        /// Why it cannot be read.
        source: ContainerError,
    },
}

impl From<CameraFileError> for StudioError {
    fn from(e: CameraFileError) -> Self {
        Self::Input(e.into())
    }
}

impl From<VideoError> for StudioError {
    fn from(e: VideoError) -> Self {
        Self::Input(e.into())
    }
}

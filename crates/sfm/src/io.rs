//! Shared pieces of the model readers and writers: the file error types.

use std::path::{Path, PathBuf};

use markerless_container::ContainerError;
use markerless_geom::GeomError;

use crate::scene::SceneError;

/// Why a model file could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum ModelFileError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A binary file is damaged, truncated or of an unknown version.
    #[error("{path}: corrupt model file: {reason}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the offset or field.
        reason: CorruptReason,
    },
    /// A text file has a malformed line.
    #[error("{path}:{line}: {reason}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// The model is not consistent (dangling ids, non-finite values) or not representable.
    #[error("{path}: {source}")]
    Invalid {
        /// The file or folder.
        path: PathBuf,
        /// The inconsistency.
        source: SceneError,
    },
}

impl ModelFileError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io { path: path.to_owned(), source }
    }

    pub(crate) fn invalid(path: &Path, reason: impl Into<String>) -> Self {
        Self::Invalid { path: path.to_owned(), source: SceneError(reason.into()) }
    }
}

/// Reads a whole file, naming it in the error.
pub(crate) fn read(path: &Path) -> Result<Vec<u8>, ModelFileError> {
    std::fs::read(path).map_err(|e| ModelFileError::io(path, e))
}

/// Writes a whole file, naming it in the error.
pub(crate) fn write(path: &Path, bytes: &[u8]) -> Result<(), ModelFileError> {
    std::fs::write(path, bytes).map_err(|e| ModelFileError::io(path, e))
}

/// What is wrong inside a damaged binary model file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CorruptReason {
    /// The container or a field is damaged, truncated or of another version.
    #[error(transparent)]
    Container(#[from] ContainerError),
    /// A `scene.bin` camera has a model code this build does not know.
    #[error("camera {camera}: unknown camera model code {code}")]
    CameraModel {
        /// Camera index.
        camera: usize,
        /// The code.
        code: u8,
    },
    /// A camera has the wrong number of parameters for its model.
    #[error("camera {camera}: camera model {code} needs {needed} parameters, file has {found}")]
    CameraParams {
        /// Camera index.
        camera: usize,
        /// Model code.
        code: u8,
        /// Parameters the model needs.
        needed: usize,
        /// Parameters in the file.
        found: usize,
    },
    /// The camera's values are unusable.
    #[error("camera {camera}: {source}")]
    Camera {
        /// Camera index.
        camera: usize,
        /// What the camera model rejected.
        source: markerless_geom::CameraError,
    },
    /// A COLMAP camera has a model id this build does not read.
    #[error("camera {camera}: unsupported COLMAP model id {model}")]
    ColmapModel {
        /// COLMAP camera id.
        camera: u32,
        /// COLMAP model id.
        model: i32,
    },
    /// A frame's registered flag is neither 0 nor 1.
    #[error("frame {frame}: registered flag {value} is not 0 or 1")]
    RegisteredFlag {
        /// Frame index in the file.
        frame: usize,
        /// The byte found.
        value: u8,
    },
    /// A frame's name is not UTF-8.
    #[error("frame {frame}: name is not UTF-8")]
    FrameName {
        /// Frame index in the file.
        frame: usize,
    },
    /// A frame's rotation is zero or not finite.
    #[error("frame {frame}: {source}")]
    Rotation {
        /// Frame index in the file.
        frame: usize,
        /// Why the quaternion is unusable.
        source: GeomError,
    },
}

/// A unit quaternion from stored `[w, x, y, z]`: kept bit for bit when already unit length
/// (within 1e-9), else normalized; fails on zero or non-finite values.
pub(crate) fn unit_quaternion(q: &[f64; 4]) -> Result<nalgebra::UnitQuaternion<f64>, GeomError> {
    let normalized = markerless_geom::quat_from_wxyz(q)?;
    let raw = nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]);
    Ok(if (raw.norm() - 1.0).abs() < 1e-9 {
        nalgebra::UnitQuaternion::new_unchecked(raw)
    } else {
        normalized
    })
}

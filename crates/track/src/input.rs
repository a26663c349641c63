//! A video opened together with the camera that filmed it, and the errors of that input that
//! every job shares.

use std::path::{Path, PathBuf};

use markerless_geom::{Camera, CameraFileError};
use markerless_video::{FrameSource, OpenOptions, VideoError};

use crate::TrackVideoError;

/// Why a video and its camera could not be read or tracked; every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum VideoInputError {
    /// A camera file is missing or malformed.
    #[error(transparent)]
    Camera(#[from] CameraFileError),
    /// The camera and the video differ in size.
    #[error(
        "{}: camera is {}x{} but {} is {}x{}; pass the camera file calibrated for this video",
        camera.display(), camera_size.0, camera_size.1, video.display(), video_size.0, video_size.1
    )]
    CameraSize {
        /// The camera file.
        camera: PathBuf,
        /// Its width and height, pixels.
        camera_size: (u32, u32),
        /// The video.
        video: PathBuf,
        /// Its width and height, pixels.
        video_size: (usize, usize),
    },
    /// The video or its frame CSV could not be read.
    #[error(transparent)]
    Video(#[from] VideoError),
    /// Tracking stopped.
    #[error("{}: {source}", video.display())]
    Track {
        /// The video.
        video: PathBuf,
        /// Why.
        source: TrackVideoError,
    },
}

/// Opens `video` (frame times from `frames`, a `frame,t` CSV in seconds, when given) and checks
/// that `camera`, read from `camera_path`, has the video's size.
pub fn open_with_camera(
    video: &Path,
    frames: Option<&Path>,
    camera: &Camera,
    camera_path: &Path,
) -> Result<FrameSource, VideoInputError> {
    let options = OpenOptions { frames_csv: frames.map(Path::to_path_buf), ..OpenOptions::default() };
    let source = markerless_video::open(video, &options)?;
    let info = source.info();
    if (camera.width() as usize, camera.height() as usize) != (info.width, info.height) {
        return Err(VideoInputError::CameraSize {
            camera: camera_path.to_path_buf(),
            camera_size: (camera.width(), camera.height()),
            video: video.to_path_buf(),
            video_size: (info.width, info.height),
        });
    }
    Ok(source)
}

//! Tracking a whole video: frames are decoded and converted to grey on their own thread a few
//! frames ahead of the tracker, and the pictures of the keyframes are kept for later stages.

use markerless_image::{GrayF32Image, GrayImage, RgbImage};
use markerless_video::{Frame, VideoError};

use crate::{FrameStats, TrackError, Tracker, TrackerConfig, Tracks};

/// Frames decoded ahead of the tracker.
const DECODE_AHEAD: usize = 4;

/// The tracks of a whole video with the pictures of its keyframes.
pub struct TrackedVideo {
    /// Tracks, keyframes and frame times.
    pub tracks: Tracks,
    /// Grey picture of each keyframe, in keyframe order.
    pub keyframe_gray: Vec<GrayImage>,
    /// Colour picture of each keyframe, in keyframe order.
    pub keyframe_colour: Vec<RgbImage>,
    /// Tracks still alive after the last frame.
    pub alive: usize,
}

/// Why a video could not be tracked.
#[derive(Debug, thiserror::Error)]
pub enum TrackVideoError {
    /// The decoder failed.
    #[error(transparent)]
    Video(#[from] VideoError),
    /// The tracker refused its configuration.
    #[error(transparent)]
    Config(TrackError),
    /// The tracker refused a frame.
    #[error("frame {frame}: {source}")]
    Frame {
        /// Index of the frame in the video.
        frame: usize,
        /// What was wrong with it.
        source: TrackError,
    },
    /// The video yielded no frame.
    #[error("the video has no frames")]
    NoFrames,
}

/// A decoded frame ready for the tracker: its colour, grey and float grey pictures.
struct Prepared {
    index: usize,
    t: f64,
    colour: RgbImage,
    gray: GrayImage,
    gray_f32: GrayF32Image,
}

/// Tracks every frame of `source` (a [`markerless_video::FrameSource`] or any other stream of
/// decoded frames; times as it gives them); `on_frame` sees each frame's statistics as it is
/// tracked.
pub fn track_video(
    source: impl Iterator<Item = Result<Frame, VideoError>> + Send,
    config: TrackerConfig,
    on_frame: &mut dyn FnMut(&FrameStats),
) -> Result<TrackedVideo, TrackVideoError> {
    let mut tracker = Tracker::new(config).map_err(TrackVideoError::Config)?;
    let (mut keyframe_gray, mut keyframe_colour) = (Vec::new(), Vec::new());
    std::thread::scope(|scope| -> Result<(), TrackVideoError> {
        let (send, frames) = std::sync::mpsc::sync_channel(DECODE_AHEAD);
        scope.spawn(move || {
            for frame in source {
                let prepared = frame.map(|f| {
                    let gray = f.image.to_gray();
                    let gray_f32 = gray.to_f32();
                    Prepared { index: f.index, t: f.t, colour: f.image, gray, gray_f32 }
                });
                // A closed channel means the tracker stopped on an error: stop decoding.
                if send.send(prepared).is_err() {
                    break;
                }
            }
        });
        for frame in frames {
            let frame = frame?;
            let stats = tracker
                .push(&frame.gray_f32, frame.t)
                .map_err(|source| TrackVideoError::Frame { frame: frame.index, source })?;
            if stats.keyframe {
                keyframe_gray.push(frame.gray);
                keyframe_colour.push(frame.colour);
            }
            on_frame(&stats);
        }
        Ok(())
    })?;
    let alive = tracker.alive();
    let tracks = tracker.into_tracks();
    if tracks.timestamps.is_empty() {
        return Err(TrackVideoError::NoFrames);
    }
    Ok(TrackedVideo { tracks, keyframe_gray, keyframe_colour, alive })
}

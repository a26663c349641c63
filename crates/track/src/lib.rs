//! KLT feature tracking front end: pyramidal Lucas–Kanade with forward–backward checking and
//! affine refinement against each track's first window, Shi–Tomasi corners replenished per grid
//! cell, keyframes whose matches are filtered by a fundamental matrix (RANSAC), and the
//! `tracks.bin` format; [`track_video`] runs it over a whole video.
//!
//! Coordinates are pixels with pixel `(0, 0)`'s centre at `(0.0, 0.0)`; times are seconds.
//! Parallel parts use rayon; run inside a one-thread `rayon::ThreadPool` to stay single-threaded.

mod anchor;
mod epipolar;
mod input;
mod keyframe;
mod lk;
mod tracker;
mod tracks;
mod video;

pub use epipolar::{epipolar_inliers, MIN_MATCHES};
pub use input::{open_with_camera, VideoInputError};
pub use keyframe::{KeyframePolicy, KeyframePolicyError};
pub use lk::{track_points, track_points_fb, track_points_fb_predicted, LkParams, LkParamsError};
pub use tracker::{FrameStats, ImageCircle, TrackError, Tracker, TrackerConfig};
pub use tracks::{Observation, Track, Tracks, TracksCorruption, TracksFileError, TracksRuleError};
pub use video::{track_video, TrackVideoError, TrackedVideo};

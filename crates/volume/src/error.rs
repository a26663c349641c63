//! Typed errors of the volume stage.

/// What went wrong while measuring a pile; every message says what to do.
#[derive(Debug, thiserror::Error)]
pub enum VolumeError {
    /// Too few keyframes to see the pile from around it.
    #[error("{given} keyframes given, need at least 3 around the pile")]
    TooFewKeyframes {
        /// Keyframes given.
        given: usize,
    },
    /// Too few sparse points to bound the scene.
    #[error("{given} sparse points given, need at least {needed} to bound the scene")]
    TooFewPoints {
        /// Points given.
        given: usize,
        /// Points needed.
        needed: usize,
    },
    /// A keyframe's picture differs from the camera in size.
    #[error("keyframe {keyframe} is {width}x{height} but the camera is {camera_width}x{camera_height}; pass the matching camera.json")]
    KeyframeSize {
        /// Keyframe index (walk order).
        keyframe: usize,
        /// Its width, pixels.
        width: usize,
        /// Its height, pixels.
        height: usize,
        /// The camera's width, pixels.
        camera_width: usize,
        /// The camera's height, pixels.
        camera_height: usize,
    },
    /// A keyframe's pose holds NaN or infinity.
    #[error("keyframe {keyframe} has a non-finite pose")]
    NonFinitePose {
        /// Keyframe index (walk order).
        keyframe: usize,
    },
    /// A sparse point holds NaN or infinity.
    #[error("sparse point {index} is not finite")]
    NonFinitePoint {
        /// Point index.
        index: usize,
    },
    /// Without gravity, up could not be told from the keyframes.
    #[error("the keyframes' image-up directions cancel out; cannot tell up from down without an IMU")]
    UpUnknown,
    /// A setting is out of range.
    #[error("{setting} = {value} is invalid: {requirement}")]
    Setting {
        /// The setting's name.
        setting: &'static str,
        /// Its value as given.
        value: String,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// A keyframe could not get a depth map.
    #[error("keyframe {keyframe} has no depth map: {reason}")]
    NoDepth {
        /// Keyframe index (into the views given).
        keyframe: usize,
        /// Why, and what to do.
        reason: &'static str,
    },
    /// No plane with a normal near gravity fits enough points.
    #[error("no ground plane found: {0}; film more ground around the pile")]
    NoGround(String),
    /// Nothing stands above the ground inside the walk.
    #[error("no pile found: {0}; check that the pile is in view and the walk goes around it")]
    NoPile(String),
    /// Writing a report or PLY file failed.
    #[error("cannot write {path}: {source}")]
    Write {
        /// File being written.
        path: String,
        /// Underlying I/O error.
        source: std::io::Error,
    },
}

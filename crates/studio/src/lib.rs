//! The studio AR job as a library. Before the show, [`learn`] turns a learn sequence — a TV
//! camera's video and the video of an upward 180° fisheye rigidly mounted on it, each with its
//! own clock — into a [`StudioMap`]: both reconstructions (every frame posed), the offset
//! between the clocks, the rig between the cameras, the lamps triangulated from the fisheye and
//! the TV landmarks with descriptors; [`MapFolder`] saves and reloads it exactly.
//!
//! Frames and units: the map frame is the TV reconstruction's (up to scale until a known length
//! is given); poses are `cam_from_world` ([`markerless_geom::Se3`]); times are seconds on each
//! stream's own clock with `t_tv = t_fisheye + offset`.

mod augment;
pub mod composite;
mod error;
pub mod freed;
pub mod lamps;
mod learn;
mod localize;
mod map;
pub mod place;
mod progress;
pub mod rig;
mod stream;
pub mod time_align;
mod trajectory;

pub use augment::{AugmentOptions, AugmentedFrame, Augmenter, PoseSource, TrackedPose, Tracker};
pub use error::StudioError;
pub use learn::{learn, LearnInputs, LearnOptions, LearnReport, LearnTimings, StreamSummary};
pub use localize::{LandmarkIndex, LocalizeOptions, Localized};
pub use map::{
    decode_map_bin, decode_map_json, describe_landmarks, poses_csv, Landmark, MapBody, MapFolder, MapHeader,
    StudioMap,
};
pub use markerless_video::{Progress, Silent};
pub use place::{
    place, preview, KnownLength, PlaceOptions, PlaceReport, PlaceRequest, PlacedObject, PlacedPlane,
};
pub use progress::Stage;
pub use stream::{image_circle, reconstruct_stream, FisheyeRoute, StreamInput, StreamModel};
pub use trajectory::{interpolate, PosedFrame, Trajectory};

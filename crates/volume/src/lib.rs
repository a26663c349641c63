//! Stockpile volume from posed keyframes: the ground (base) surface, the pile's toe, a dense
//! height field of the pile from multi-view stereo (its unseen cells capped by a voting visual
//! hull), the volume with a 95 % interval, and the report writers (`report.json` fields, a
//! self-contained `report.html`, PLY files).
//!
//! Frames: the input world frame is metric with `gravity_up` pointing away from gravity; poses
//! are `cam_from_world` (x_cam = R·X + t). Heights are measured along `gravity_up` in metres,
//! horizontal grid coordinates along two unit vectors orthogonal to it ([`GravityFrame`]).

mod base;
mod carve;
mod error;
mod frame;
mod heightfield;
mod hull;
mod input;
mod level;
mod pairing;
mod ply;
mod report;
mod ruler;
mod stereo;
mod toe;
mod volume;

pub use base::{fit_ground_plane, BaseChoice, GroundPlane, PlaneFitParams};
pub use carve::{carve_threshold_volume, threshold_mask, CarveParams};
pub use error::VolumeError;
pub use frame::GravityFrame;
pub use heightfield::HeightField;
pub use hull::{hull_tops, silhouettes, HullColumns, HullParams, PileGeometry, Silhouette};
pub use input::{View, Views};
pub use level::ground_up;
pub use ply::{write_points_ply, write_surface_ply};
pub use report::{write_report_html, Plot, Series, VolumeReport};
pub use ruler::{red_blobs, ruler_scale, MarkBlob, RulerError, RulerParams, RulerScale};
pub use stereo::{dense_points, keyframe_depth, DensePoint, KeyframeDepth, StereoParams};
pub use toe::{select_pile, PileRegion, ToeParams};
pub use volume::{estimate_volume, Method, PhaseTimes, VolumeEstimate, VolumeParams, Warning};

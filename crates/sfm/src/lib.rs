//! Structure from motion for markerless: the scene model (cameras, frames with
//! `cam_from_world` poses, 3D points with colours and tracks), its compact binary file and JSON
//! summary, COLMAP text/binary and PLY export/import, and an incremental mapper for video tracks
//! and for unordered photo sets (with their SIFT matching front end in [`photoset`]).
//!
//! Conventions (see `DESIGN.md`): camera x right, y down, z forward; `x_cam = R·X + t`; pixel
//! `(0, 0)` is the centre of the top-left pixel (COLMAP files use `(0.5, 0.5)`, converted on
//! export and import); quaternions Hamilton `[w, x, y, z]`.

pub mod binary;
pub mod colmap;
mod io;
pub mod mapper;
pub mod photoset;
pub mod ply;
pub mod scene;
pub mod summary;
pub mod workspace;

pub use colmap::ColmapCameraError;
pub use io::{CorruptReason, ModelFileError};
pub use mapper::{
    map_photos, map_tracks, LoopImagesError, LoopOptions, LoopPair, LoopReport, MapError, MapReport,
    MapperOptions, PhotoTracks, PhotoTracksError, RefineIntrinsics, RegistrationFailure, RegistrationOrder,
};
pub use scene::{Frame, Keypoint, Point3D, ReprojectionStats, Scene, SceneError, TrackElement};
pub use summary::SceneSummary;
pub use workspace::{Inputs, Workspace, WorkspaceError};

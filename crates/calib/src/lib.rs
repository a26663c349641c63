//! Camera calibration from chessboard images: inner-corner detection with sub-pixel
//! refinement, Zhang's closed-form initialisation from homographies, and bundle-adjustment
//! refinement of the intrinsics and board poses (pinhole with OpenCV distortion or
//! Kannala–Brandt fisheye), with reprojection errors and intrinsics standard deviations.
//!
//! Conventions (`DESIGN.md`): pixels with `(0, 0)` the centre of the top-left pixel; camera
//! frame x right, y down, z forward; board poses are `cam_from_board`; board points in metres.

mod chessboard;
mod grid;
mod saddle;
mod subpix;

pub use chessboard::{detect_chessboard, BoardSize, DetectionFailure};
pub use subpix::{refine_corner, SubpixParams};

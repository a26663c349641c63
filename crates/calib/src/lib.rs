//! Camera calibration from chessboard images: inner-corner detection with sub-pixel
//! refinement, Zhang's closed-form initialisation from homographies, and bundle-adjustment
//! refinement of the intrinsics and board poses (pinhole with OpenCV distortion or
//! Kannala–Brandt fisheye), with reprojection errors and intrinsics standard deviations.
//!
//! Conventions (`DESIGN.md`): pixels with `(0, 0)` the centre of the top-left pixel; camera
//! frame x right, y down, z forward; board poses are `cam_from_board`; board points in metres.

mod calibrate;
mod chessboard;
mod error;
mod folder;
mod grid;
mod refine;
mod saddle;
mod subpix;
pub mod zhang;

pub use calibrate::{board_points, calibrate, Calibration, Lens, ViewResult, MIN_VIEWS, OUTLIER_FACTOR};
pub use chessboard::{detect_chessboard, BoardSize, DetectionFailure};
pub use error::CalibError;
pub use folder::{calibrate_folder, list_images, load_images, FolderCalibration, ImageDetection};
pub use refine::BoardReprojection;
pub use subpix::{refine_corner, SubpixParams};

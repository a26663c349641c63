//! Typed errors of the calibration.

use std::path::PathBuf;

/// Why a calibration could not be computed; each names the file, view or value and what to do.
#[derive(Debug, thiserror::Error)]
pub enum CalibError {
    /// The square size is not a positive finite length.
    #[error("square size {0} is invalid: give the side of one chessboard square in metres (e.g. 0.025)")]
    InvalidSquare(f64),
    /// The board size has fewer than 2 inner corners along a side.
    #[error(
        "board {cols}x{rows} is invalid: give the inner-corner counts COLSxROWS, each at least 2 (e.g. 9x6)"
    )]
    InvalidBoard {
        /// Inner corners per row.
        cols: usize,
        /// Rows of inner corners.
        rows: usize,
    },
    /// Too few views to calibrate.
    #[error("{found} view(s) with the full board, at least {needed} are needed: add images showing the whole board at different angles")]
    TooFewViews {
        /// Views available.
        found: usize,
        /// Views needed.
        needed: usize,
    },
    /// A view has the wrong number of corners.
    #[error("view {view} has {got} corners, the board has {expected}")]
    CornerCount {
        /// View index.
        view: usize,
        /// Corners given.
        got: usize,
        /// Corners of the board.
        expected: usize,
    },
    /// The views do not determine the camera (e.g. all boards parallel to the image plane).
    #[error("{}the views do not determine the camera: tilt the board in different directions between images", .view.map_or(String::new(), |v| format!("view {v}: ")))]
    Degenerate {
        /// The view at fault, when one is.
        view: Option<usize>,
    },
    /// The folder holds no images.
    #[error("{}: no .png/.jpg/.jpeg images found: point --images at the folder of chessboard photos", .0.display())]
    NoImages(PathBuf),
    /// The folder could not be listed.
    #[error("{}: cannot list folder: {message}", .path.display())]
    Folder {
        /// The folder.
        path: PathBuf,
        /// The system's message.
        message: String,
    },
    /// An image could not be decoded.
    #[error("{}: cannot read image: {message}", .path.display())]
    Image {
        /// The image.
        path: PathBuf,
        /// The decoder's message.
        message: String,
    },
    /// Images of different sizes were given.
    #[error("{}: image is {width}x{height} but {} is {first_width}x{first_height}: calibrate one camera resolution at a time", .path.display(), .first.display())]
    MixedResolution {
        /// The image whose size differs.
        path: PathBuf,
        /// Its width, pixels.
        width: usize,
        /// Its height, pixels.
        height: usize,
        /// The first image.
        first: PathBuf,
        /// Width of the first image.
        first_width: usize,
        /// Height of the first image.
        first_height: usize,
    },
    /// No image showed the full board.
    #[error("{}: the {cols}x{rows} board was found in none of the {images} images: check --board (inner corners, e.g. 9x6 for a 10x7-square board) and that the whole board is visible", .dir.display())]
    NoBoardFound {
        /// The folder.
        dir: PathBuf,
        /// Inner corners per row.
        cols: usize,
        /// Rows of inner corners.
        rows: usize,
        /// Images searched.
        images: usize,
    },
    /// The optimiser failed.
    #[error("refinement failed: {0}")]
    Solver(#[from] markerless_optim::OptimError),
}

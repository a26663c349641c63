//! Typed errors of the volume stage.

/// What went wrong while measuring a pile; every message says what to do.
#[derive(Debug, thiserror::Error)]
pub enum VolumeError {
    /// The input views or points are unusable as given.
    #[error("bad volume input: {0}")]
    BadInput(String),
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

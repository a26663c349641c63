//! Synthetic recordings with exact ground truth: stockpiles (below) and a TV studio
//! ([`studio`]).
//!
//! A seeded generator builds an irregular gravel pile (5–40 m³) on the ground plane z = 0 (world
//! +z up, metres), a 1 m ruler with red ends, grey distractor blocks, and a person's walk once
//! around the pile holding a phone. It renders the video frames with `markerless-render`,
//! computes a 100 Hz phone IMU from the walk's exact derivatives, and writes the dataset:
//! `frames/NNNNNN.png` and/or `video.mp4`, `frames.csv`, `imu.csv`, `camera.json` and `gt.json`
//! (see [`GroundTruth`], [`write_recording`]).
//! Everything is deterministic per seed.

mod dataset;
pub mod imu;
mod jet;
pub mod pile;
mod recording;
pub mod scene;
pub mod studio;
pub mod walk;

pub use dataset::{
    write_dataset, Config, FrameTruth, GroundPlane, GroundTruth, ImuTruth, PileSim, PileTruth, RulerTruth,
    SimError,
};
pub use jet::Jet;
pub use recording::{write_recording, ImageFormat, Recorded};

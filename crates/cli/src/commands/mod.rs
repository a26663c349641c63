//! One module per subcommand; each exposes `Args` and `run`.

mod augment;
mod ba;
mod calibrate;
mod demo;
mod export;
mod imu_check;
mod learn;
mod place;
mod reconstruct;
mod scale;
mod simulate;
mod track;
mod volume;

use clap::Subcommand;

use crate::output::Output;

/// The subcommands.
#[derive(Subcommand)]
pub enum Command {
    /// Measure a pile: track, reconstruct, scale from the IMU, volume and report, from one walk.
    Volume(volume::Args),
    /// Metric scale, gravity and IMU–video offset of a reconstruction; writes DIR/metric/.
    Scale(scale::Args),
    /// Bundle-adjust a BAL problem and report initial/final cost, iterations and time.
    Ba(ba::Args),
    /// Calibrate a camera from chessboard photos and write camera.json.
    Calibrate(calibrate::Args),
    /// Simulate the default synthetic pile and measure it, printing the estimate against the truth.
    Demo(demo::Args),
    /// Write a synthetic recording (video, frames, IMU log, camera, exact ground truth).
    Simulate(simulate::Args),
    /// Export a workspace's sparse model as a COLMAP model or a PLY file.
    Export(export::Args),
    /// Track a video and build its sparse model (DIR/tracks.bin, DIR/sparse/).
    Reconstruct(reconstruct::Args),
    /// Read an IMU log (markerless CSV, EuRoC, Sensor Logger) and check its rate, gaps and units.
    ImuCheck(imu_check::Args),
    /// Track features through a video (KLT, keyframes) and write DIR/tracks.bin.
    Track(track::Args),
    /// Learn a studio from a TV camera's video and its upward fisheye's: both reconstructions,
    /// time offset, rig and lamps, into the map folder MAP/.
    Learn(learn::Args),
    /// Find the table plane in a rectangle of a TV keyframe, make the map metric from a known
    /// length, and place a virtual object (OBJ) on the plane; updates MAP/map.json.
    Place(place::Args),
    /// Track a show video against the map and composite the placed object with its shadows
    /// (DIR/composite.mp4, DIR/poses.csv, DIR/report.json).
    Augment(augment::Args),
}

/// Runs one subcommand.
pub fn run(command: &Command, out: &Output) -> anyhow::Result<()> {
    match command {
        Command::Volume(args) => volume::run(args, out),
        Command::Scale(args) => scale::run(args, out),
        Command::Ba(args) => ba::run(args, out),
        Command::Demo(args) => demo::run(args, out),
        Command::Calibrate(args) => calibrate::run(args, out),
        Command::Simulate(args) => simulate::run(args, out),
        Command::Export(args) => export::run(args, out),
        Command::Reconstruct(args) => reconstruct::run(args, out),
        Command::ImuCheck(args) => imu_check::run(args, out),
        Command::Track(args) => track::run(args, out),
        Command::Learn(args) => learn::run(args, out),
        Command::Place(args) => place::run(args, out),
        Command::Augment(args) => augment::run(args, out),
    }
}

//! One module per subcommand; each exposes `Args` and `run`.

mod ba;
mod demo;
mod imu_check;
mod simulate;
mod track;

use clap::Subcommand;

use crate::output::Output;

/// The subcommands.
#[derive(Subcommand)]
pub enum Command {
    /// Bundle-adjust a BAL problem and report initial/final cost, iterations and time.
    Ba(ba::Args),
    /// Simulate the default synthetic pile and measure it, printing the estimate against the truth.
    Demo(demo::Args),
    /// Write a synthetic recording (video, frames, IMU log, camera, exact ground truth).
    Simulate(simulate::Args),
    /// Read an IMU log (markerless CSV, EuRoC, Sensor Logger) and check its rate, gaps and units.
    ImuCheck(imu_check::Args),
    /// Track features through a video (KLT, keyframes) and write DIR/tracks.bin.
    Track(track::Args),
}

/// Runs one subcommand.
pub fn run(command: &Command, out: &Output) -> anyhow::Result<()> {
    match command {
        Command::Ba(args) => ba::run(args, out),
        Command::Demo(args) => demo::run(args, out),
        Command::Simulate(args) => simulate::run(args, out),
        Command::ImuCheck(args) => imu_check::run(args, out),
        Command::Track(args) => track::run(args, out),
    }
}

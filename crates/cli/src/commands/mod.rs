//! One module per subcommand; each exposes `Args` and `run`.

mod imu_check;

use clap::Subcommand;

use crate::output::Output;

/// The subcommands.
#[derive(Subcommand)]
pub enum Command {
    /// Read an IMU log (markerless CSV, EuRoC, Sensor Logger) and check its rate, gaps and units.
    ImuCheck(imu_check::Args),
}

/// Runs one subcommand.
pub fn run(command: &Command, out: &Output) -> anyhow::Result<()> {
    match command {
        Command::ImuCheck(args) => imu_check::run(args, out),
    }
}

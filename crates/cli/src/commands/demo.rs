//! `markerless demo`: the main job on a built-in synthetic pile.

use std::path::PathBuf;

use crate::commands::simulate::{write_recording, Format};
use crate::output::Output;

/// Arguments of `demo`.
#[derive(clap::Args)]
pub struct Args {
    /// Seed of the synthetic pile.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder for the recording; a folder under the system's temporary directory by default.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Simulates the default pile and says what it wrote.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| std::env::temp_dir().join(format!("markerless-demo-{}", args.seed)));
    let config = markerless_sim::Config { seed: args.seed, ..markerless_sim::Config::default() };
    eprintln!("simulating a walk around a synthetic pile (seed {}) into {}", args.seed, dir.display());
    let (summary, truth) = write_recording(&config, &dir, Format::Both, out)?;
    let human = format!(
        "wrote {} frames, the phone's IMU log and the ground truth to {}\n\
         true pile volume: {:.3} m³; true IMU–video offset: {:.3} s\n\
         (the measuring pipeline — track, reconstruct, scale, volume — runs on it as its stages land)",
        summary.frames,
        dir.display(),
        truth.volume_m3,
        truth.time_offset_s
    );
    out.emit(&summary, &human)
}

//! `markerless imu-check`: is this IMU log usable?

use std::path::PathBuf;

use markerless_imu::read_checked;

use crate::output::Output;

/// Arguments of `imu-check`.
#[derive(clap::Args)]
pub struct Args {
    /// The phone's IMU log: `t,gx,gy,gz,ax,ay,az` CSV (s, rad/s, m/s²), EuRoC `imu0/data.csv`, or
    /// a Sensor Logger export.
    #[arg(long)]
    imu: PathBuf,
}

/// Reads and checks the log, printing its rate, span and any warnings; refuses a log whose units
/// are implausible (the same check every command reading a log makes).
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    let (log, report) = read_checked(&args.imu)?;
    let mut human = format!(
        "{}: {} ({} samples, {:.1} Hz, {:.3}–{:.3} s, longest gap {:.4} s)",
        args.imu.display(),
        log.format,
        report.samples,
        report.rate_hz,
        report.span_s[0],
        report.span_s[1],
        report.max_gap_s
    );
    for w in &report.warnings {
        human.push_str(&format!("\nwarning: {w}"));
    }
    out.emit(&report, &human)
}

//! `markerless`: metric 3D geometry from ordinary video.
//!
//! Argument parsing, progress and reports only; every algorithm lives in the library crates.

mod args;
mod commands;
mod output;

use std::process::ExitCode;

use clap::{ArgAction, Parser};

use output::Output;

/// Metric 3D geometry from ordinary video (and a phone's IMU log): stockpile volumes and
/// markerless studio AR.
#[derive(Parser)]
#[command(name = "markerless", version, about, long_about = None, propagate_version = true)]
#[command(
    after_help = "First run on your own video: `markerless calibrate --images CHESSBOARD_PHOTOS --board 9x6 \
--square 0.025 --out camera.json`, then `markerless volume --video walk.mp4 --camera camera.json --imu imu.csv \
--out ws`. File formats: docs/FORMATS.md."
)]
struct Cli {
    /// Print the command's result as one JSON object on stdout (human text still goes to stderr).
    #[arg(long, global = true)]
    json: bool,

    /// More log output on stderr (-v info, -vv debug, -vvv trace; or a filter in
    /// MARKERLESS_LOG or RUST_LOG, e.g. `markerless_sfm=debug`).
    #[arg(short, long, action = ArgAction::Count, global = true)]
    verbose: u8,

    #[command(subcommand)]
    command: commands::Command,
}

fn init_logging(verbose: u8) {
    let level = match verbose {
        0 => "warn",
        1 => "info",
        2 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_env("MARKERLESS_LOG")
        .or_else(|_| tracing_subscriber::EnvFilter::try_from_default_env())
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).init();
}

/// The error and its causes on one line, outermost first, skipping causes the message above
/// already quotes; an operating-system error gets what to do about it.
fn one_line(err: &anyhow::Error) -> String {
    let mut line = err.to_string();
    for cause in err.chain().skip(1) {
        let text = cause.to_string();
        if !line.contains(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
    }
    if let Some(advice) = err.chain().find_map(|c| c.downcast_ref::<std::io::Error>()).and_then(io_advice) {
        line.push_str("; ");
        line.push_str(advice);
    }
    line
}

/// What to do about an operating-system error, for the kinds a user can fix.
fn io_advice(e: &std::io::Error) -> Option<&'static str> {
    use std::io::ErrorKind::*;
    match e.kind() {
        NotFound => Some("check the path (relative paths start in the current folder)"),
        PermissionDenied => Some("check the file's permissions"),
        IsADirectory => Some("give a file, not a folder"),
        NotADirectory => Some("a file is in the way of that path; give another one"),
        StorageFull => Some("free some disk space"),
        _ => None,
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.verbose);
    let out = Output::new(cli.json);
    match commands::run(&cli.command, &out) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {}", one_line(&err));
            ExitCode::FAILURE
        }
    }
}

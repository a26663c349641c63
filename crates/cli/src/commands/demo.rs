//! `markerless demo`: the main job on a built-in synthetic pile, against its ground truth.

use std::path::PathBuf;

use markerless_sim::{write_recording, ImageFormat};
use markerless_stockpile::{measure, MeasureOptions, Recording, VideoInput, Workspace};
use serde::Serialize;

use crate::output::Output;

/// Arguments of `demo`.
#[derive(clap::Args)]
pub struct Args {
    /// Seed of the synthetic pile.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder for the recording and the workspace; under the system's temporary directory by default.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// What `demo` prints under `--json`.
#[derive(Serialize)]
struct Summary {
    volume_m3: f64,
    volume_ci95_m3: [f64; 2],
    true_volume_m3: f64,
    error_percent: f64,
    true_time_offset_s: f64,
    report: PathBuf,
}

/// Simulates the default pile, measures it from the video and IMU alone, and compares.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| std::env::temp_dir().join(format!("markerless-demo-{}", args.seed)));
    let recording = dir.join("recording");
    let config = markerless_sim::Config { seed: args.seed, ..markerless_sim::Config::default() };
    eprintln!("simulating a walk around a synthetic pile (seed {}) into {}", args.seed, recording.display());
    let bar = out.progress(config.frame_count() as u64, "rendering");
    let recorded =
        write_recording(&config, &recording, ImageFormat::Mp4, &mut |done| bar.set_position(done as u64));
    bar.finish_and_clear();
    let truth = recorded?.truth;
    eprintln!("measuring it from video.mp4 and imu.csv alone (the offset and scale are estimated; the ruler is a cross-check)");
    let walk = Recording {
        input: VideoInput {
            video: recording.join("video.mp4"),
            camera: recording.join("camera.json"),
            frames: None,
        },
        imu: Some(recording.join("imu.csv")),
    };
    let options = MeasureOptions { ruler_length_m: Some(truth.ruler.length_m), ..MeasureOptions::default() };
    let measured = measure(&walk, &options, &Workspace::at(&dir.join("workspace")), &out.bars())?;
    let report = &measured.report;
    let error_percent = 100.0 * (report.volume_m3() / truth.volume_m3 - 1.0);
    let summary = Summary {
        volume_m3: report.volume_m3(),
        volume_ci95_m3: report.ci95_m3(),
        true_volume_m3: truth.volume_m3,
        error_percent,
        true_time_offset_s: truth.time_offset_s,
        report: measured.report_html,
    };
    let [lo, hi] = summary.volume_ci95_m3;
    let human = format!(
        "estimated volume {:.2} m³ (95%: {lo:.2} – {hi:.2} m³); true volume {:.2} m³; error {error_percent:+.1}%\nreport: {}",
        summary.volume_m3,
        summary.true_volume_m3,
        summary.report.display()
    );
    out.emit(&summary, &human)
}

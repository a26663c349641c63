//! `markerless volume`: the whole stockpile job — track, reconstruct, scale, measure, report.

use std::path::PathBuf;

use markerless_stockpile::{measure, MeasureOptions, Recording, Workspace};
use markerless_volume::{BaseChoice, Method, VolumeParams};

use crate::args::{ImuArgs, VideoArgs};
use crate::output::Output;

/// Arguments of `volume`.
#[derive(clap::Args)]
pub struct Args {
    /// The walk around the pile, its camera and frame times.
    #[command(flatten)]
    input: VideoArgs,
    /// The phone's IMU log recorded with the video (markerless CSV, EuRoC, Sensor Logger); a
    /// metric volume needs it or --ruler-length.
    #[arg(long)]
    imu: Option<PathBuf>,
    #[command(flatten)]
    imu_args: ImuArgs,
    /// Tip-to-tip length (m) of a ruler with red end marks lying on the ground in view: gives the
    /// scale without an IMU (up from the ground plane), or a cross-check with one.
    #[arg(long, value_parser = crate::args::positive_metres, allow_hyphen_values = true)]
    ruler_length: Option<f64>,
    /// Base surface the volume is measured against: plane, lowest or triangulated.
    #[arg(long, default_value = "plane", value_parser = clap::value_parser!(BaseChoice))]
    base: BaseChoice,
    /// How the volume is measured: height-field (dense stereo, default) or carve-threshold (the
    /// published colour-threshold carving baseline, for comparison).
    #[arg(long, default_value = "height-field", value_parser = clap::value_parser!(Method))]
    method: Method,
    /// Which pile to measure when several are in view: `X,Y`, a point on it in the metric,
    /// gravity-aligned world frame (m, as in `metric/points3D.txt`); default: the pile the walk
    /// goes around.
    #[arg(long, value_parser = parse_region, allow_hyphen_values = true)]
    region: Option<[f64; 2]>,
    /// Workspace folder for all outputs.
    #[arg(long)]
    out: PathBuf,
    /// Seed of the robust estimators.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// `X,Y` in metres.
fn parse_region(s: &str) -> Result<[f64; 2], String> {
    crate::args::finite_numbers(s, "--region", "X,Y in metres, e.g. --region 2.5,-1.0")
}

/// Measures the pile and prints the volume.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    let recording = Recording { input: args.input.input(), imu: args.imu.clone() };
    let mut volume = VolumeParams { base: args.base, method: args.method, ..VolumeParams::default() };
    volume.toe.at = args.region;
    let options = MeasureOptions {
        seed: args.seed,
        imu: args.imu_args.options(),
        ruler_length_m: args.ruler_length,
        volume,
        ..MeasureOptions::default()
    };
    let measured = measure(&recording, &options, &Workspace::at(&args.out), &out.bars())?;
    let report = &measured.report;
    let [lo, hi] = report.ci95_m3();
    let human = format!(
        "pile volume {:.2} m³ (95%: {:.2} – {:.2} m³); report: {}",
        report.volume_m3(),
        lo,
        hi,
        measured.report_html.display()
    );
    out.emit(report, &human)
}

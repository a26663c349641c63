//! `markerless scale`: metric scale, gravity and time offset of a reconstruction from the IMU,
//! from a ruler of known length in view, or from the IMU with the ruler as a cross-check.

use std::path::PathBuf;

use markerless_stockpile::{scale_workspace, RulerReport, ScaleInputs, ScaleReport, ScaleSource, Workspace};
use serde::Serialize;

use crate::args::ImuArgs;
use crate::output::Output;

/// Arguments of `scale`: an IMU log, or a ruler length with the video, or both.
#[derive(clap::Args)]
#[command(
    after_help = "Needs --imu (the phone's IMU log), or --ruler-length M with --video V, or both. DIR comes \
from `markerless reconstruct --video V --camera camera.json --out DIR` (camera.json from `markerless calibrate`)."
)]
pub struct Args {
    /// Workspace of `reconstruct` (holds `tracks.bin` and `sparse/scene.bin`).
    dir: PathBuf,
    /// The phone's IMU log recorded with the video (markerless CSV, EuRoC, Sensor Logger); gives
    /// the scale and gravity.
    #[arg(long, required_unless_present = "ruler_length")]
    imu: Option<PathBuf>,
    /// Frame timestamps on the IMU clock (`frames.csv` from the recording app, header `frame,t`,
    /// seconds); without it the offset is estimated.
    #[arg(long)]
    frames: Option<PathBuf>,
    #[command(flatten)]
    imu_args: ImuArgs,
    /// Tip-to-tip length (m) of a ruler with red end marks lying on the ground in view: gives the
    /// scale without an IMU (up from the ground plane), or a cross-check with one.
    #[arg(long, requires = "video", value_parser = crate::args::positive_metres, allow_hyphen_values = true)]
    ruler_length: Option<f64>,
    /// The workspace's video (MP4/MOV or image folder, as given to `reconstruct`), to find the
    /// ruler in the keyframes.
    #[arg(long)]
    video: Option<PathBuf>,
}

/// What `scale` prints.
#[derive(Serialize)]
struct Summary {
    scale: ScaleReport,
    imu_time_offset_s: Option<f64>,
    gravity_up_in_model: Option<[f64; 3]>,
    cam_from_imu: Option<[[f64; 3]; 3]>,
    keyframes_used: usize,
    ruler: Option<RulerReport>,
    metric: PathBuf,
}

/// Loads the workspace, estimates the scale (IMU, ruler or both) and writes `DIR/metric/`.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    let inputs = ScaleInputs {
        imu: args.imu.clone(),
        frames: args.frames.clone(),
        imu_options: args.imu_args.options(),
        ruler: args.ruler_length.zip(args.video.clone()),
    };
    let (m, metric) = scale_workspace(&Workspace::at(&args.dir), &inputs)?;
    let summary = Summary {
        scale: m.scale,
        imu_time_offset_s: m.imu.as_ref().map(|i| i.time_offset_s),
        gravity_up_in_model: m.up_in_model.map(Into::into),
        cam_from_imu: m.imu.as_ref().map(|i| i.cam_from_imu.matrix().transpose().into()),
        keyframes_used: m.keyframes_used,
        ruler: m.ruler,
        metric,
    };
    let s = &summary.scale;
    let mut human = format!(
        "scale {:.5} m/unit{} ({})",
        s.metres_per_unit,
        s.std.map_or(String::new(), |d| format!(" ± {:.5} ({:.2}%)", d, 100.0 * d / s.metres_per_unit)),
        s.source.describe(),
    );
    if let Some(offset) = summary.imu_time_offset_s {
        human.push_str(&format!(", IMU–video offset {offset:.4} s"));
    }
    if let (Some(r), ScaleSource::Imu) = (&summary.ruler, s.source) {
        human.push_str(&format!("; {}", r.human()));
    }
    human.push_str(&format!(" -> {}", summary.metric.display()));
    out.emit(&summary, &human)
}

//! `markerless volume`: the whole stockpile job — track, reconstruct, scale, measure, report.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use markerless_geom::Camera;
use markerless_imu::{estimate_scale, ImuLog};
use markerless_sfm::{map_tracks, MapperOptions, Scene};
use markerless_video::OpenOptions;
use markerless_volume::{
    estimate_volume, write_points_ply, write_report_html, write_surface_ply, BaseChoice, View, Views,
    VolumeParams, VolumeReport,
};
use nalgebra::{Isometry3, Translation3, Vector3};
use serde::Serialize;

use super::scale::{metric_from_model, metric_scene, timed_poses, write_metric, ImuArgs, ScaleReport};
use super::track::{track_video, Tracked};
use crate::output::Output;

/// Arguments of `volume`.
#[derive(clap::Args)]
pub struct Args {
    /// The walk around the pile: an MP4/MOV file or a folder of images.
    #[arg(long)]
    pub video: PathBuf,
    /// Camera intrinsics (`camera.json`).
    #[arg(long)]
    pub camera: PathBuf,
    /// The phone's IMU log; metric volume needs it.
    #[arg(long)]
    pub imu: Option<PathBuf>,
    /// Frame timestamps on the IMU clock (`frames.csv`); without it the offset is estimated.
    #[arg(long)]
    pub frames: Option<PathBuf>,
    #[command(flatten)]
    pub imu_args: ImuArgs,
    /// Base surface the volume is measured against: plane, lowest or triangulated.
    #[arg(long, default_value = "plane", value_parser = clap::value_parser!(BaseChoice))]
    pub base: BaseChoice,
    /// Workspace folder for all outputs.
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the robust estimators.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Wall time per stage, seconds.
#[derive(Serialize)]
struct Timings {
    track: f64,
    sfm: f64,
    scale: f64,
    volume: f64,
}

/// `report.json`.
#[derive(Serialize)]
pub struct Report {
    #[serde(flatten)]
    volume: VolumeReport,
    scale: ScaleReport,
    imu_time_offset_s: f64,
    keyframes: usize,
    registered_keyframes: usize,
    reprojection_rmse_px: f64,
    timings_s: Timings,
}

impl Report {
    /// Net volume, m³.
    pub fn volume_m3(&self) -> f64 {
        self.volume.volume_m3
    }

    /// 95% interval, m³.
    pub fn ci95_m3(&self) -> [f64; 2] {
        self.volume.volume_ci95_m3
    }
}

/// The registered keyframes' images, decoded again from the video.
fn keyframe_views(video: &Path, frames: Option<PathBuf>, scene: &Scene) -> anyhow::Result<Vec<View>> {
    let wanted: std::collections::BTreeMap<u32, Isometry3<f64>> = scene
        .frames
        .iter()
        .filter(|f| f.registered)
        .map(|f| {
            let p = &f.cam_from_world;
            (f.index, Isometry3::from_parts(Translation3::from(p.translation), p.rotation))
        })
        .collect();
    let mut source =
        markerless_video::open(video, &OpenOptions { frames_csv: frames, ..OpenOptions::default() })?;
    let mut views = Vec::with_capacity(wanted.len());
    while let Some(frame) = source.next_frame()? {
        if let Some(pose) = wanted.get(&(frame.index as u32)) {
            views.push(View { image: frame.image, cam_from_world: *pose });
        }
        if views.len() == wanted.len() {
            break;
        }
    }
    Ok(views)
}

/// Runs the whole job and writes the workspace; returns the report.
pub fn measure(args: &Args, out: &Output) -> anyhow::Result<Report> {
    let camera = Camera::from_json_file(&args.camera)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let Tracked { tracks, seconds: track_s, .. } =
        track_video(&args.video, &args.camera, args.frames.clone(), 1100, out)?;
    tracks.save(&args.out.join("tracks.bin"))?;

    let start = Instant::now();
    let (scene, map) =
        map_tracks(&tracks, &camera, &MapperOptions { seed: args.seed, ..MapperOptions::default() })
            .with_context(|| format!("{}: reconstruction failed", args.video.display()))?;
    let sparse = args.out.join("sparse");
    std::fs::create_dir_all(&sparse).with_context(|| format!("creating {}", sparse.display()))?;
    scene.save(&sparse.join("scene.bin"))?;
    let sfm_s = start.elapsed().as_secs_f64();

    let Some(imu) = &args.imu else {
        bail!(
            "reconstructed {} of {} keyframes (up to scale, in {}), but a metric volume needs the phone's IMU log: pass --imu",
            map.registered,
            map.keyframes,
            sparse.display()
        );
    };
    let start = Instant::now();
    let log = ImuLog::read(imu)?;
    let poses = timed_poses(&scene, &tracks.timestamps)?;
    let m = estimate_scale(&poses, &log, &args.imu_args.options(args.frames.is_some()))
        .with_context(|| format!("metric scale from {}", imu.display()))?;
    let metric = metric_scene(&scene, &metric_from_model(&m));
    write_metric(&args.out, &metric)?;
    let scale_s = start.elapsed().as_secs_f64();

    let start = Instant::now();
    let views = Views {
        camera: camera.clone(),
        views: keyframe_views(&args.video, args.frames.clone(), &metric)?,
        points: metric.points.iter().map(|p| p.xyz).collect(),
        gravity_up: Vector3::z(),
        scale_rel_sigma: m.std.map_or(0.05, |s| s / m.metres_per_unit),
    };
    let params = VolumeParams { base: args.base, ..VolumeParams::default() };
    let estimate = estimate_volume(&views, &params)?;
    let volume_s = start.elapsed().as_secs_f64();

    let report = Report {
        volume: VolumeReport::from(&estimate),
        scale: ScaleReport { metres_per_unit: m.metres_per_unit, std: m.std, source: "imu" },
        imu_time_offset_s: m.time_offset_s,
        keyframes: map.keyframes,
        registered_keyframes: map.registered,
        reprojection_rmse_px: map.reprojection_rmse_px,
        timings_s: Timings { track: track_s, sfm: sfm_s, scale: scale_s, volume: volume_s },
    };
    let json_path = args.out.join("report.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", json_path.display()))?;
    let extra = [
        ("Scale".to_string(), format!("{:.5} m per model unit (IMU)", m.metres_per_unit)),
        ("IMU–video offset".to_string(), format!("{:.4} s", m.time_offset_s)),
        ("Keyframes registered".to_string(), format!("{} of {}", map.registered, map.keyframes)),
        (
            "Time per stage".to_string(),
            format!("track {track_s:.1} s, reconstruct {sfm_s:.1} s, scale {scale_s:.1} s, volume {volume_s:.1} s"),
        ),
    ];
    write_report_html(&args.out.join("report.html"), &views, &estimate, &extra)?;
    write_points_ply(&args.out.join("points.ply"), &estimate.dense)?;
    write_surface_ply(&args.out.join("pile.ply"), &estimate)?;
    Ok(report)
}

/// Measures the pile and prints the volume.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    let report = measure(args, out)?;
    let [lo, hi] = report.ci95_m3();
    let human = format!(
        "pile volume {:.2} m³ (95%: {:.2} – {:.2} m³); report: {}",
        report.volume_m3(),
        lo,
        hi,
        args.out.join("report.html").display()
    );
    out.emit(&report, &human)
}

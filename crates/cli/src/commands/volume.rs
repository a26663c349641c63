//! `markerless volume`: the whole stockpile job — track, reconstruct, scale, measure, report.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};
use markerless_geom::lie::Sim3;
use markerless_geom::{Camera, Se3};
use markerless_imu::{estimate_scale, ImuLog};
use markerless_sfm::{map_tracks, MapperOptions};
use markerless_volume::{
    estimate_volume, write_points_ply, write_report_html, write_surface_ply, BaseChoice, Method, View, Views,
    VolumeParams, VolumeReport,
};
use nalgebra::{Isometry3, Translation3, Vector3};
use serde::Serialize;

use super::scale::{
    imu_fit_plot, measure_ruler, metric_from_model, metric_from_ruler, metric_scene, timed_poses, views_of,
    write_metric, ImuArgs, RulerReport, ScaleReport,
};
use super::track::{track_video, Tracked, VideoArgs};
use crate::output::Output;

/// Arguments of `volume`.
#[derive(clap::Args)]
pub struct Args {
    /// The walk around the pile, its camera and frame times.
    #[command(flatten)]
    pub input: VideoArgs,
    /// The phone's IMU log; a metric volume needs it or --ruler-length.
    #[arg(long)]
    pub imu: Option<PathBuf>,
    #[command(flatten)]
    pub imu_args: ImuArgs,
    /// Tip-to-tip length (m) of a ruler with red end marks lying on the ground in view: gives the
    /// scale without an IMU (up from the ground plane), or a cross-check with one.
    #[arg(long)]
    pub ruler_length: Option<f64>,
    /// Base surface the volume is measured against: plane, lowest or triangulated.
    #[arg(long, default_value = "plane", value_parser = clap::value_parser!(BaseChoice))]
    pub base: BaseChoice,
    /// How the volume is measured: height-field (dense stereo, default) or carve-threshold (the
    /// published colour-threshold carving baseline, for comparison).
    #[arg(long, default_value = "height-field", value_parser = clap::value_parser!(Method))]
    pub method: Method,
    /// Which pile to measure when several are in view: `X,Y`, a point on it in the metric,
    /// gravity-aligned world frame (m, as in `metric/points3D.txt`); default: the pile the walk
    /// goes around.
    #[arg(long, value_parser = parse_region, allow_hyphen_values = true)]
    pub region: Option<[f64; 2]>,
    /// Workspace folder for all outputs.
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the robust estimators.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// `X,Y` in metres.
fn parse_region(s: &str) -> Result<[f64; 2], String> {
    let xy: Vec<f64> = s
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("--region {s}: {e}; give X,Y in metres, e.g. --region 2.5,-1.0"))?;
    match xy[..] {
        [x, y] if x.is_finite() && y.is_finite() => Ok([x, y]),
        _ => Err(format!("--region {s}: give two finite numbers X,Y in metres, e.g. --region 2.5,-1.0")),
    }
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
    imu_time_offset_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    ruler: Option<RulerReport>,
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

/// A model-frame keyframe moved into the metric frame of `sim`.
fn metric_view(sim: &Sim3, v: View) -> View {
    let p = &v.cam_from_world;
    let q = sim.transform_pose(&Se3::new(p.rotation, p.translation.vector));
    View {
        image: v.image,
        cam_from_world: Isometry3::from_parts(Translation3::from(q.translation), q.rotation),
    }
}

/// Runs the whole job and writes the workspace; returns the report.
pub fn measure(args: &Args, out: &Output) -> anyhow::Result<Report> {
    let camera = Camera::from_json_file(&args.input.camera)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let Tracked { tracks, keyframe_images, keyframe_colour, seconds: track_s, .. } =
        track_video(&args.input, 1100, out)?;
    tracks.save(&args.out.join("tracks.bin"))?;

    let start = Instant::now();
    let (scene, map) = map_tracks(
        &tracks,
        &camera,
        Some(&keyframe_images),
        &MapperOptions { seed: args.seed, ..MapperOptions::default() },
    )
    .with_context(|| format!("{}: reconstruction failed", args.input.video.display()))?;
    let sparse = args.out.join("sparse");
    std::fs::create_dir_all(&sparse).with_context(|| format!("creating {}", sparse.display()))?;
    scene.save(&sparse.join("scene.bin"))?;
    let sfm_s = start.elapsed().as_secs_f64();

    if args.imu.is_none() && args.ruler_length.is_none() {
        bail!(
            "reconstructed {} of {} keyframes up to scale (model in {}); a metric volume needs the phone's IMU log (--imu imu.csv) or a ruler of known length in view (--ruler-length M)",
            map.registered,
            map.keyframes,
            sparse.display()
        );
    }
    let start = Instant::now();
    let keyframes = tracks.keyframes.iter().map(|&k| k as usize).zip(keyframe_colour).map(Ok);
    let views = views_of(&scene, keyframes, &args.input.video)?;
    let ruler = args.ruler_length.map(|length| measure_ruler(&camera, &views, length, &args.input.video));
    let (sim, scale, imu_time_offset_s, ruler, plots) = match &args.imu {
        Some(imu) => {
            let log = ImuLog::read(imu)?;
            let poses = timed_poses(&scene, &tracks.timestamps)?;
            let m = estimate_scale(&poses, &log, &args.imu_args.options(args.input.frames.is_some()))
                .with_context(|| format!("metric scale from {}", imu.display()))?;
            let ruler = ruler.map(|r| match r {
                Ok(r) => RulerReport::measured(&r, Some(m.metres_per_unit)),
                Err(e) => RulerReport::Failed { error: format!("{e:#}") },
            });
            let scale = ScaleReport { metres_per_unit: m.metres_per_unit, std: m.std, source: "imu" };
            let plots: Vec<_> = imu_fit_plot(&m, &poses).into_iter().collect();
            (metric_from_model(&m), scale, Some(m.time_offset_s), ruler, plots)
        }
        None => {
            let r = ruler.context("--ruler-length checked above")??;
            let (sim, _) = metric_from_ruler(&r, &scene, &views)?;
            let scale = ScaleReport { metres_per_unit: r.metres_per_unit, std: Some(r.std), source: "ruler" };
            (sim, scale, None, Some(RulerReport::measured(&r, None)), Vec::new())
        }
    };
    let metric = metric_scene(&scene, &sim);
    write_metric(&args.out, &metric)?;
    let scale_s = start.elapsed().as_secs_f64();

    let start = Instant::now();
    let views = Views {
        camera: camera.clone(),
        views: views.into_iter().map(|v| metric_view(&sim, v)).collect(),
        points: metric.points.iter().map(|p| p.xyz).collect(),
        gravity_up: Vector3::z(),
        scale_rel_sigma: scale.std.map_or(0.05, |s| s / scale.metres_per_unit),
    };
    let mut params = VolumeParams { base: args.base, method: args.method, ..VolumeParams::default() };
    params.toe.at = args.region;
    let estimate = estimate_volume(&views, &params)?;
    let volume_s = start.elapsed().as_secs_f64();

    let report = Report {
        volume: VolumeReport::from(&estimate),
        scale: scale.clone(),
        imu_time_offset_s,
        ruler: ruler.clone(),
        keyframes: map.keyframes,
        registered_keyframes: map.registered,
        reprojection_rmse_px: map.reprojection_rmse_px,
        timings_s: Timings { track: track_s, sfm: sfm_s, scale: scale_s, volume: volume_s },
    };
    let json_path = args.out.join("report.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", json_path.display()))?;
    let source = if scale.source == "imu" { "IMU" } else { "ruler; up from the ground plane" };
    let mut extra = vec![(
        "Scale".to_string(),
        format!(
            "{:.5}{} m per model unit ({source})",
            scale.metres_per_unit,
            scale.std.map_or(String::new(), |s| format!(" ± {s:.5}"))
        ),
    )];
    if let Some(offset) = imu_time_offset_s {
        extra.push(("IMU–video offset".to_string(), format!("{offset:.4} s")));
    }
    if let (Some(r), Some(_)) = (&ruler, imu_time_offset_s) {
        extra.push(("Ruler cross-check".to_string(), r.human()));
    }
    extra.extend([
        ("Keyframes registered".to_string(), format!("{} of {}", map.registered, map.keyframes)),
        (
            "Time per stage".to_string(),
            format!("track {track_s:.1} s, reconstruct {sfm_s:.1} s, scale {scale_s:.1} s, volume {volume_s:.1} s"),
        ),
    ]);
    write_report_html(&args.out.join("report.html"), &views, &estimate, &extra, &plots)?;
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

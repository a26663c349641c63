//! `markerless scale`: metric scale, gravity and time offset of a reconstruction from the IMU.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use markerless_geom::lie::Sim3;
use markerless_imu::{
    estimate_scale, ImuLog, ImuToCamera, MetricScale, ScaleMethod, ScaleOptions, TimedPose,
};
use markerless_sfm::{colmap, Scene};
use markerless_track::Tracks;
use markerless_video::FrameTimes;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use serde::Serialize;

use crate::output::Output;

/// Which scale estimator to use.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Method {
    /// Visual–inertial alignment with biases and covariance (default).
    VisualInertial,
    /// The published baseline: double integration over the first 100 keyframes.
    Integrate,
}

/// The IMU options shared by `scale` and `volume`.
#[derive(clap::Args, Clone)]
pub struct ImuArgs {
    /// IMU-to-camera rotation: android (rear camera, default), identity, estimate, or nine
    /// numbers (row-major R_cam_imu).
    #[arg(long, default_value = "android", value_parser = clap::value_parser!(ImuToCamera))]
    pub imu_to_camera: ImuToCamera,
    /// Scale estimator.
    #[arg(long, value_enum, default_value_t = Method::VisualInertial)]
    pub scale_method: Method,
}

impl ImuArgs {
    /// Scale options; a `frames.csv` puts frames on the IMU clock, so the offset is zero.
    pub fn options(&self, frames_on_imu_clock: bool) -> ScaleOptions {
        ScaleOptions {
            method: match self.scale_method {
                Method::VisualInertial => ScaleMethod::VisualInertial,
                Method::Integrate => ScaleMethod::Integrate,
            },
            imu_to_camera: self.imu_to_camera,
            time_offset_s: frames_on_imu_clock.then_some(0.0),
            ..ScaleOptions::default()
        }
    }
}

/// Arguments of `scale`.
#[derive(clap::Args)]
pub struct Args {
    /// Workspace of `reconstruct` (holds `tracks.bin` and `sparse/scene.bin`).
    dir: PathBuf,
    /// The IMU log (markerless CSV, EuRoC, Sensor Logger).
    #[arg(long)]
    imu: PathBuf,
    /// Frame timestamps on the IMU clock (`frames.csv`); without it the offset is estimated.
    #[arg(long)]
    frames: Option<PathBuf>,
    #[command(flatten)]
    imu_args: ImuArgs,
}

/// The `scale` part of `report.json`.
#[derive(Serialize, Clone)]
pub struct ScaleReport {
    /// Metres per model unit.
    pub metres_per_unit: f64,
    /// Its standard deviation (absent for the baseline).
    pub std: Option<f64>,
    /// Where the scale came from.
    pub source: &'static str,
}

/// What `scale` prints.
#[derive(Serialize)]
struct Summary {
    scale: ScaleReport,
    imu_time_offset_s: f64,
    gravity_up_in_model: Option<[f64; 3]>,
    cam_from_imu: [[f64; 3]; 3],
    keyframes_used: usize,
    metric: PathBuf,
}

/// Camera poses of the registered frames with their times, sorted by time.
pub fn timed_poses(scene: &Scene, times: &[f64]) -> anyhow::Result<Vec<TimedPose>> {
    let mut poses = Vec::new();
    for f in scene.frames.iter().filter(|f| f.registered) {
        let Some(&t) = times.get(f.index as usize) else {
            bail!(
                "frame {} of the model has no timestamp ({} known); is frames.csv for this video?",
                f.index,
                times.len()
            );
        };
        let p = &f.cam_from_world;
        let cam_from_world = Isometry3::from_parts(Translation3::from(p.translation), p.rotation);
        poses.push(TimedPose { t, cam_from_world });
    }
    poses.sort_by(|a, b| a.t.total_cmp(&b.t));
    Ok(poses)
}

/// The similarity taking model coordinates to metres with +z up, from a scale result.
pub fn metric_from_model(m: &MetricScale) -> Sim3 {
    let rotation = m
        .alignment
        .as_ref()
        .map_or_else(UnitQuaternion::identity, |a| UnitQuaternion::from_rotation_matrix(&a.up_from_world()));
    Sim3::new(rotation, nalgebra::Vector3::zeros(), m.metres_per_unit)
}

/// The scene in metric, gravity-aligned coordinates, with frames named by their index.
pub fn metric_scene(scene: &Scene, sim: &Sim3) -> Scene {
    let mut out = scene.clone();
    for f in &mut out.frames {
        f.cam_from_world = sim.transform_pose(&f.cam_from_world);
        f.name = f.index.to_string();
    }
    for p in &mut out.points {
        p.xyz = sim.act(&p.xyz);
    }
    out
}

/// Writes `dir/metric/` (COLMAP text model and `scene.bin`).
pub fn write_metric(dir: &Path, scene: &Scene) -> anyhow::Result<PathBuf> {
    let metric = dir.join("metric");
    std::fs::create_dir_all(&metric).with_context(|| format!("creating {}", metric.display()))?;
    colmap::export(scene, &metric, colmap::Format::Text)?;
    scene.save(&metric.join("scene.bin"))?;
    Ok(metric)
}

/// Loads the workspace, estimates the scale and writes `DIR/metric/`.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    let scene = Scene::load(&args.dir.join("sparse/scene.bin"))?;
    let times = match &args.frames {
        Some(f) => FrameTimes::read(f)?.rows().iter().map(|r| r.t).collect(),
        None => Tracks::load(&args.dir.join("tracks.bin"))?.timestamps,
    };
    let poses = timed_poses(&scene, &times)?;
    let log = ImuLog::read(&args.imu)?;
    let m = estimate_scale(&poses, &log, &args.imu_args.options(args.frames.is_some()))
        .with_context(|| format!("{}: scale from {}", args.dir.display(), args.imu.display()))?;
    let metric = write_metric(&args.dir, &metric_scene(&scene, &metric_from_model(&m)))?;
    let summary = Summary {
        scale: ScaleReport { metres_per_unit: m.metres_per_unit, std: m.std, source: "imu" },
        imu_time_offset_s: m.time_offset_s,
        gravity_up_in_model: m.alignment.as_ref().map(|a| (-a.gravity_world.normalize()).into()),
        cam_from_imu: m.cam_from_imu.matrix().transpose().into(),
        keyframes_used: m.alignment.as_ref().map_or(poses.len(), |a| a.keyframes.len()),
        metric,
    };
    let human = format!(
        "scale {:.5} m/unit{} (IMU), IMU–video offset {:.4} s -> {}",
        m.metres_per_unit,
        m.std.map_or(String::new(), |s| format!(" ± {:.5} ({:.2}%)", s, 100.0 * s / m.metres_per_unit)),
        m.time_offset_s,
        summary.metric.display()
    );
    out.emit(&summary, &human)
}

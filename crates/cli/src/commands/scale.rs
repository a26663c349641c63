//! `markerless scale`: metric scale, gravity and time offset of a reconstruction from the IMU,
//! from a ruler of known length in view, or from the IMU with the ruler as a cross-check.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use markerless_geom::lie::Sim3;
use markerless_geom::Camera;
use markerless_image::RgbImage;
use markerless_imu::{
    estimate_scale, ImuLog, ImuToCamera, MetricScale, ScaleMethod, ScaleOptions, TimedPose,
};
use markerless_sfm::{colmap, Scene};
use markerless_track::Tracks;
use markerless_video::{FrameTimes, OpenOptions, VideoError};
use markerless_volume::{
    ground_up, ruler_scale, PlaneFitParams, Plot, RulerParams, RulerScale, Series, View,
};
use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};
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
    /// The IMU log (markerless CSV, EuRoC, Sensor Logger); gives the scale and gravity.
    #[arg(long, required_unless_present = "ruler_length")]
    imu: Option<PathBuf>,
    /// Frame timestamps on the IMU clock (`frames.csv`); without it the offset is estimated.
    #[arg(long)]
    frames: Option<PathBuf>,
    #[command(flatten)]
    imu_args: ImuArgs,
    /// Tip-to-tip length (m) of a ruler with red end marks lying on the ground in view: gives the
    /// scale without an IMU (up from the ground plane), or a cross-check with one.
    #[arg(long, requires = "video")]
    ruler_length: Option<f64>,
    /// The workspace's video (MP4/MOV or image folder), to find the ruler in the keyframes.
    #[arg(long)]
    video: Option<PathBuf>,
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

/// The ruler's measurement (`ruler` in `report.json` and in `scale`'s output).
#[derive(Serialize, Clone)]
#[serde(untagged)]
pub enum RulerReport {
    /// Both ends found and triangulated.
    Measured {
        /// Metres per model unit from the ruler.
        metres_per_unit: f64,
        /// Its standard deviation.
        std: f64,
        /// Tip-to-tip length in model units.
        length_units: f64,
        /// Keyframes that see each end.
        keyframes_per_end: [usize; 2],
        /// Keyframes whose tip measurement was used, per end.
        side_on_keyframes_per_end: [usize; 2],
        /// RMS reprojection error of the mark centres (px).
        reprojection_rmse_px: f64,
        /// Ruler scale / IMU scale − 1, when the IMU gave the scale.
        relative_to_imu: Option<f64>,
    },
    /// The ruler was asked for but not measured (the IMU gave the scale).
    Failed {
        /// Why, and what to do.
        error: String,
    },
}

impl RulerReport {
    /// The report of a measured ruler, compared with the IMU scale when there is one.
    pub fn measured(r: &RulerScale, imu_metres_per_unit: Option<f64>) -> Self {
        Self::Measured {
            metres_per_unit: r.metres_per_unit,
            std: r.std,
            length_units: r.length_units,
            keyframes_per_end: r.views_per_end,
            side_on_keyframes_per_end: r.tip_views,
            reprojection_rmse_px: r.rmse_px,
            relative_to_imu: imu_metres_per_unit.map(|s| r.metres_per_unit / s - 1.0),
        }
    }

    /// One line for people.
    pub fn human(&self) -> String {
        match self {
            Self::Measured { metres_per_unit, std, relative_to_imu, .. } => format!(
                "ruler {metres_per_unit:.5} ± {std:.5} m/unit{}",
                relative_to_imu.map_or(String::new(), |d| format!(" ({:+.2}% from the IMU)", 100.0 * d))
            ),
            Self::Failed { error } => format!("ruler not measured: {error}"),
        }
    }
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

/// The registered frames of `scene` with their colour pictures, decoded again from `video`.
pub fn model_views(video: &Path, frames: Option<PathBuf>, scene: &Scene) -> anyhow::Result<Vec<View>> {
    let source =
        markerless_video::open(video, &OpenOptions { frames_csv: frames, ..OpenOptions::default() })?;
    views_of(scene, source.map(|f| f.map(|f| (f.index, f.image))), video)
}

/// The registered frames of `scene` with their pictures, taken from `(frame index, picture)`
/// pairs in video order (a decoder, or the keyframes kept while tracking `video`); fails when a
/// registered frame is missing.
pub fn views_of(
    scene: &Scene,
    images: impl Iterator<Item = Result<(usize, RgbImage), VideoError>>,
    video: &Path,
) -> anyhow::Result<Vec<View>> {
    let wanted: std::collections::BTreeMap<u32, Isometry3<f64>> = scene
        .frames
        .iter()
        .filter(|f| f.registered)
        .map(|f| {
            let p = &f.cam_from_world;
            (f.index, Isometry3::from_parts(Translation3::from(p.translation), p.rotation))
        })
        .collect();
    let mut views = Vec::with_capacity(wanted.len());
    for item in images {
        let (index, image) = item?;
        if let Some(pose) = wanted.get(&(index as u32)) {
            views.push(View { image, cam_from_world: *pose });
        }
        if views.len() == wanted.len() {
            break;
        }
    }
    if views.len() < wanted.len() {
        bail!(
            "{}: the model has {} registered keyframes but the video yielded only {}; pass the video the workspace was built from",
            video.display(),
            wanted.len(),
            views.len()
        );
    }
    Ok(views)
}

/// The IMU scale fit for the report: keyframe speed from the scaled camera path (central
/// differences) against the speed the visual–inertial alignment estimated, over IMU time.
pub fn imu_fit_plot(m: &MetricScale, poses: &[TimedPose]) -> Option<Plot> {
    let a = m.alignment.as_ref()?;
    let used: Vec<(f64, Vector3<f64>)> = a
        .keyframes
        .iter()
        .filter_map(|&k| poses.get(k))
        .map(|p| (p.t + m.time_offset_s, (p.cam_from_world.inverse().translation.vector) * m.metres_per_unit))
        .collect();
    let visual: Vec<[f64; 2]> = used
        .windows(3)
        .filter(|w| w[2].0 > w[0].0)
        .map(|w| [w[1].0, (w[2].1 - w[0].1).norm() / (w[2].0 - w[0].0)])
        .collect();
    let inertial: Vec<[f64; 2]> = used.iter().zip(&a.velocities).map(|((t, _), v)| [*t, v.norm()]).collect();
    Some(Plot {
        id: "imu-fit".into(),
        title: "Scale fit (IMU)".into(),
        caption: format!(
            "Walking speed from the camera path scaled by {:.5} m/unit (grey) and from the visual–inertial alignment (blue); they agree when the scale fits.",
            m.metres_per_unit
        ),
        x_label: "IMU time (s)".into(),
        y_label: "speed (m/s)".into(),
        series: vec![
            Series { name: "camera path × scale".into(), colour: "#888".into(), points: visual },
            Series { name: "IMU alignment".into(), colour: "#27c".into(), points: inertial },
        ],
    })
}

/// The ruler's scale from the model-frame keyframes.
pub fn measure_ruler(
    camera: &Camera,
    views: &[View],
    length_m: f64,
    video: &Path,
) -> anyhow::Result<RulerScale> {
    ruler_scale(camera, views, length_m, &RulerParams::default())
        .with_context(|| format!("{}: --ruler-length {length_m}", video.display()))
}

/// The similarity taking model coordinates to metres with +z up from a ruler scale: up is the
/// normal of the ground plane fitted to the scaled sparse points. Also returns up in the model.
pub fn metric_from_ruler(
    r: &RulerScale,
    scene: &Scene,
    views: &[View],
) -> anyhow::Result<(Sim3, Vector3<f64>)> {
    let s = r.metres_per_unit;
    let points: Vec<Vector3<f64>> = scene.points.iter().map(|p| p.xyz * s).collect();
    let poses: Vec<Isometry3<f64>> = views
        .iter()
        .map(|v| {
            Isometry3::from_parts(
                Translation3::from(v.cam_from_world.translation.vector * s),
                v.cam_from_world.rotation,
            )
        })
        .collect();
    let up = ground_up(&points, &poses, &PlaneFitParams::default())
        .context("orienting the ruler-scaled model: up comes from the ground plane without an IMU")?;
    let rotation = Rotation3::rotation_between(&up, &Vector3::z())
        .unwrap_or_else(|| Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI));
    Ok((Sim3::new(UnitQuaternion::from_rotation_matrix(&rotation), Vector3::zeros(), s), up))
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

/// Loads the workspace, estimates the scale (IMU, ruler or both) and writes `DIR/metric/`.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    let scene = Scene::load(&args.dir.join("sparse/scene.bin"))?;
    let Some(camera) = scene.cameras.first() else {
        bail!(
            "{}: the model has no camera; run reconstruct again",
            args.dir.join("sparse/scene.bin").display()
        );
    };
    let ruler = match (args.ruler_length, &args.video) {
        (Some(length), Some(video)) => {
            let views = model_views(video, args.frames.clone(), &scene)?;
            Some((measure_ruler(camera, &views, length, video), views))
        }
        _ => None,
    };
    let imu = match &args.imu {
        Some(imu) => {
            let times = match &args.frames {
                Some(f) => FrameTimes::read(f)?.rows().iter().map(|r| r.t).collect(),
                None => Tracks::load(&args.dir.join("tracks.bin"))?.timestamps,
            };
            let poses = timed_poses(&scene, &times)?;
            let log = ImuLog::read(imu)?;
            let m = estimate_scale(&poses, &log, &args.imu_args.options(args.frames.is_some()))
                .with_context(|| format!("{}: scale from {}", args.dir.display(), imu.display()))?;
            Some((m, poses.len()))
        }
        None => None,
    };
    let summary = match (imu, ruler) {
        (Some((m, poses)), ruler) => {
            let metric = write_metric(&args.dir, &metric_scene(&scene, &metric_from_model(&m)))?;
            Summary {
                scale: ScaleReport { metres_per_unit: m.metres_per_unit, std: m.std, source: "imu" },
                imu_time_offset_s: Some(m.time_offset_s),
                gravity_up_in_model: m.alignment.as_ref().map(|a| (-a.gravity_world.normalize()).into()),
                cam_from_imu: Some(m.cam_from_imu.matrix().transpose().into()),
                keyframes_used: m.alignment.as_ref().map_or(poses, |a| a.keyframes.len()),
                ruler: ruler.map(|(r, _)| match r {
                    Ok(r) => RulerReport::measured(&r, Some(m.metres_per_unit)),
                    Err(e) => RulerReport::Failed { error: format!("{e:#}") },
                }),
                metric,
            }
        }
        (None, Some((r, views))) => {
            let r = r?;
            let (sim, up) = metric_from_ruler(&r, &scene, &views)?;
            let metric = write_metric(&args.dir, &metric_scene(&scene, &sim))?;
            Summary {
                scale: ScaleReport { metres_per_unit: r.metres_per_unit, std: Some(r.std), source: "ruler" },
                imu_time_offset_s: None,
                gravity_up_in_model: Some(up.into()),
                cam_from_imu: None,
                keyframes_used: views.len(),
                ruler: Some(RulerReport::measured(&r, None)),
                metric,
            }
        }
        (None, None) => bail!("a metric scale needs --imu imu.csv or --ruler-length M with --video V"),
    };
    let s = &summary.scale;
    let mut human = format!(
        "scale {:.5} m/unit{} ({})",
        s.metres_per_unit,
        s.std.map_or(String::new(), |d| format!(" ± {:.5} ({:.2}%)", d, 100.0 * d / s.metres_per_unit)),
        if s.source == "imu" { "IMU" } else { "ruler; up from the ground plane" },
    );
    if let Some(offset) = summary.imu_time_offset_s {
        human.push_str(&format!(", IMU–video offset {offset:.4} s"));
    }
    if let (Some(r), "imu") = (&summary.ruler, s.source) {
        human.push_str(&format!("; {}", r.human()));
    }
    human.push_str(&format!(" -> {}", summary.metric.display()));
    out.emit(&summary, &human)
}

//! Metric scale and gravity: from the IMU (visual–inertial alignment, with a ruler in view as a
//! cross-check) or from a ruler alone (up from the ground plane). The decision between the two
//! is made here and nowhere else.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use markerless_geom::lie::Sim3;
use markerless_geom::{Camera, Se3};
use markerless_image::RgbImage;
use markerless_imu::{
    check_overlap, estimate_scale, read_checked, ImuLog, ImuLogError, MetricScale, ScaleOptions, TimedPose,
};
use markerless_sfm::Scene;
use markerless_video::VideoError;
use markerless_volume::{ground_up, ruler_scale, PlaneFitParams, RulerParams, RulerScale, View};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::StockpileError;

/// Where the metric scale came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ScaleSource {
    /// The phone's IMU log.
    Imu,
    /// A ruler of known length in view (up from the ground plane).
    Ruler,
}

impl ScaleSource {
    /// How the report names it for people.
    pub fn describe(self) -> &'static str {
        match self {
            ScaleSource::Imu => "IMU",
            ScaleSource::Ruler => "ruler; up from the ground plane",
        }
    }
}

/// The `scale` part of `report.json`.
#[derive(Clone, Debug, Serialize)]
pub struct ScaleReport {
    /// Metres per model unit.
    pub metres_per_unit: f64,
    /// Its standard deviation (absent for the published baseline).
    pub std: Option<f64>,
    /// Where the scale came from.
    pub source: ScaleSource,
}

impl ScaleReport {
    /// One line for people: the scale, its σ and its source.
    pub fn human(&self) -> String {
        format!(
            "{:.5}{} m per model unit ({})",
            self.metres_per_unit,
            self.std.map_or(String::new(), |s| format!(" ± {s:.5}")),
            self.source.describe()
        )
    }
}

/// The ruler's measurement (`ruler` in `report.json` and in `scale`'s output).
#[derive(Clone, Debug, Serialize)]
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

/// The IMU input of the scale stage.
pub struct ImuInput<'a> {
    /// The log.
    pub log: &'a ImuLog,
    /// Its file, for messages.
    pub path: &'a Path,
    /// Registered camera poses with their video times, sorted by time ([`timed_poses`]).
    pub poses: &'a [TimedPose],
    /// Estimator, IMU-to-camera rotation, known offset.
    pub options: ScaleOptions,
}

/// Reads an IMU log and refuses it when its units are implausible or, with the video's first and
/// last frame time `video` (s) when known, when its time range misses the video's
/// ([`markerless_imu::check_overlap`]).
pub fn read_imu(
    path: &Path,
    video: Option<(f64, f64)>,
    frames_on_imu_clock: bool,
) -> Result<ImuLog, StockpileError> {
    let (log, _) = read_checked(path)?;
    if let Some(video) = video {
        check_overlap(&log, video, frames_on_imu_clock)
            .map_err(|problem| ImuLogError::Implausible { path: path.to_owned(), problem })?;
    }
    Ok(log)
}

/// The ruler input of the scale stage.
pub struct RulerInput<'a> {
    /// Tip-to-tip length, m.
    pub length_m: f64,
    /// Registered frames with their pictures, model frame ([`views_of`]).
    pub views: &'a [View],
    /// The camera of the views.
    pub camera: &'a Camera,
    /// The video the views come from, for messages.
    pub video: &'a Path,
}

/// A model made metric.
#[derive(Clone, Debug)]
pub struct Metric {
    /// Model coordinates to metres with +z up (opposite to gravity).
    pub sim: Sim3,
    /// The scale and where it came from.
    pub scale: ScaleReport,
    /// The IMU's estimate (offset, rotation, alignment), when the IMU gave the scale.
    pub imu: Option<MetricScale>,
    /// The ruler's measurement, when a ruler length was given.
    pub ruler: Option<RulerReport>,
    /// Up (opposite to gravity) in the model frame, when known.
    pub up_in_model: Option<Vector3<f64>>,
    /// Keyframes the estimate used.
    pub keyframes_used: usize,
}

/// The metric scale of `scene`: from the IMU when a log is given (the ruler, if any, is then a
/// cross-check whose failure is reported, not fatal), else from the ruler; `None` when neither
/// is given.
pub fn metric_scale(
    scene: &Scene,
    imu: Option<ImuInput>,
    ruler: Option<RulerInput>,
) -> Result<Option<Metric>, StockpileError> {
    let measured = ruler.as_ref().map(|r| {
        ruler_scale(r.camera, r.views, r.length_m, &RulerParams::default()).map_err(|source| {
            StockpileError::Ruler { video: r.video.to_owned(), length_m: r.length_m, source }
        })
    });
    let metric = match (imu, measured) {
        (Some(imu), measured) => {
            let m = estimate_scale(imu.poses, imu.log, &imu.options)
                .map_err(|source| StockpileError::Scale { imu: imu.path.to_owned(), source })?;
            let ruler = measured.map(|r| match r {
                Ok(r) => RulerReport::measured(&r, Some(m.metres_per_unit)),
                Err(e) => RulerReport::Failed { error: e.to_string() },
            });
            tracing::info!(
                metres_per_unit = m.metres_per_unit,
                std = m.std,
                offset_s = m.time_offset_s,
                "scale from {}",
                imu.path.display()
            );
            Metric {
                sim: metric_from_imu(&m),
                scale: ScaleReport {
                    metres_per_unit: m.metres_per_unit,
                    std: m.std,
                    source: ScaleSource::Imu,
                },
                up_in_model: m.alignment.as_ref().map(|a| -a.gravity_world.normalize()),
                keyframes_used: m.alignment.as_ref().map_or(imu.poses.len(), |a| a.keyframes.len()),
                ruler,
                imu: Some(m),
            }
        }
        (None, Some(r)) => {
            let r = r?;
            let views = ruler.as_ref().map_or(&[][..], |input| input.views);
            let (sim, up) = metric_from_ruler(&r, scene, views)?;
            tracing::info!(metres_per_unit = r.metres_per_unit, std = r.std, "scale from the ruler");
            Metric {
                sim,
                scale: ScaleReport {
                    metres_per_unit: r.metres_per_unit,
                    std: Some(r.std),
                    source: ScaleSource::Ruler,
                },
                imu: None,
                ruler: Some(RulerReport::measured(&r, None)),
                up_in_model: Some(up),
                keyframes_used: views.len(),
            }
        }
        (None, None) => return Ok(None),
    };
    Ok(Some(metric))
}

/// The similarity taking model coordinates to metres with +z up from the IMU's estimate.
pub fn metric_from_imu(m: &MetricScale) -> Sim3 {
    let rotation = m
        .alignment
        .as_ref()
        .map_or_else(UnitQuaternion::identity, |a| UnitQuaternion::from_rotation_matrix(&a.up_from_world()));
    Sim3::new(rotation, Vector3::zeros(), m.metres_per_unit)
}

/// The similarity taking model coordinates to metres with +z up from a ruler scale: up is the
/// normal of the ground plane fitted to the scaled sparse points. Also returns up in the model.
pub fn metric_from_ruler(
    r: &RulerScale,
    scene: &Scene,
    views: &[View],
) -> Result<(Sim3, Vector3<f64>), StockpileError> {
    let s = r.metres_per_unit;
    let points: Vec<Vector3<f64>> = scene.points.iter().map(|p| p.xyz * s).collect();
    let poses: Vec<Se3> =
        views.iter().map(|v| Se3::new(v.cam_from_world.rotation, v.cam_from_world.translation * s)).collect();
    let up = ground_up(&points, &poses, &PlaneFitParams::default()).map_err(StockpileError::Orientation)?;
    let rotation = Rotation3::rotation_between(&up, &Vector3::z())
        .unwrap_or_else(|| Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI));
    Ok((Sim3::new(UnitQuaternion::from_rotation_matrix(&rotation), Vector3::zeros(), s), up))
}

/// The scene in metric, gravity-aligned coordinates, with frames named by their index (as
/// `metric/images.txt` names them).
pub fn metric_scene(scene: &Scene, sim: &Sim3) -> Scene {
    let mut out = scene.transformed(sim);
    for f in &mut out.frames {
        f.name = f.index.to_string();
    }
    out
}

/// Camera poses of the registered frames with their times (`times[frame index]`, s), sorted by
/// time.
pub fn timed_poses(scene: &Scene, times: &[f64]) -> Result<Vec<TimedPose>, StockpileError> {
    let mut poses = Vec::new();
    for f in scene.frames.iter().filter(|f| f.registered) {
        let Some(&t) = times.get(f.index as usize) else {
            return Err(StockpileError::NoTimestamp { frame: f.index, known: times.len() });
        };
        poses.push(TimedPose { t, cam_from_world: f.cam_from_world });
    }
    poses.sort_by(|a, b| a.t.total_cmp(&b.t));
    Ok(poses)
}

/// The registered frames of `scene` with their pictures, taken from `(frame index, picture)`
/// pairs in video order (a decoder, or the keyframes kept while tracking `video`); fails when a
/// registered frame is missing.
pub fn views_of(
    scene: &Scene,
    images: impl Iterator<Item = Result<(usize, RgbImage), VideoError>>,
    video: &Path,
) -> Result<Vec<View>, StockpileError> {
    let wanted: BTreeMap<u32, Se3> =
        scene.frames.iter().filter(|f| f.registered).map(|f| (f.index, f.cam_from_world)).collect();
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
        return Err(StockpileError::MissingViews {
            video: video.to_owned(),
            registered: wanted.len(),
            yielded: views.len(),
        });
    }
    Ok(views)
}

/// The registered frames of `scene` with their pictures decoded again from `video`.
pub fn video_views(
    video: &Path,
    frames: Option<PathBuf>,
    scene: &Scene,
) -> Result<Vec<View>, StockpileError> {
    let options = markerless_video::OpenOptions { frames_csv: frames, ..Default::default() };
    let source = markerless_video::open(video, &options)?;
    views_of(scene, source.map(|f| f.map(|f| (f.index, f.image))), video)
}

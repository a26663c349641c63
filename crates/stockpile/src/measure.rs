//! The whole job in one call: track → map → metric scale → volume → report, every stage's
//! files written into a workspace folder.

use std::path::PathBuf;
use std::time::Instant;

use markerless_geom::Camera;
use markerless_imu::{ImuToCamera, ScaleMethod, ScaleOptions};
use markerless_sfm::{Inputs, MapReport, MapperOptions, Scene, Workspace, WorkspaceError};
use markerless_track::TrackedVideo;
use markerless_volume::{estimate_volume, View, Views, VolumeEstimate, VolumeParams, VolumeReport};
use nalgebra::Vector3;

use crate::report::{imu_fit_plot, write_report, Report, Timings};
use crate::scale::{
    metric_scale, metric_scene, read_imu, timed_poses, video_views, views_of, ImuInput, Metric, RulerInput,
};
use crate::track::{map, track, video_span, VideoInput};
use crate::{Progress, Stage, StockpileError};

/// How the IMU log is read into a scale.
#[derive(Clone, Copy, Debug)]
pub struct ImuOptions {
    /// IMU-to-camera rotation, or how to find it.
    pub imu_to_camera: ImuToCamera,
    /// Scale estimator.
    pub method: ScaleMethod,
}

impl Default for ImuOptions {
    fn default() -> Self {
        Self { imu_to_camera: ImuToCamera::Android, method: ScaleMethod::VisualInertial }
    }
}

impl ImuOptions {
    /// Adds these options to a stage's recorded settings.
    pub fn record(&self, inputs: &mut Inputs) {
        inputs.setting("imu_to_camera", format!("{:?}", self.imu_to_camera));
        inputs.setting("scale_method", format!("{:?}", self.method));
    }

    /// The scale stage's options; frame times from a `frames.csv` are on the IMU clock, so the
    /// offset is then zero instead of estimated.
    pub fn scale_options(&self, frames_on_imu_clock: bool) -> ScaleOptions {
        ScaleOptions {
            method: self.method,
            imu_to_camera: self.imu_to_camera,
            time_offset_s: frames_on_imu_clock.then_some(0.0),
            ..ScaleOptions::default()
        }
    }
}

/// A walk around a pile as recorded.
#[derive(Clone, Debug)]
pub struct Recording {
    /// The video, its camera and frame times.
    pub input: VideoInput,
    /// The phone's IMU log (markerless CSV, EuRoC, Sensor Logger).
    pub imu: Option<PathBuf>,
}

/// How to measure a pile.
#[derive(Clone, Debug)]
pub struct MeasureOptions {
    /// Live tracks aimed for.
    pub max_corners: usize,
    /// Seed of the robust estimators.
    pub seed: u64,
    /// How the IMU log gives the scale.
    pub imu: ImuOptions,
    /// Tip-to-tip length (m) of a ruler with red end marks on the ground in view: the scale
    /// without an IMU, or a cross-check with one.
    pub ruler_length_m: Option<f64>,
    /// Base surface, method, pile selection.
    pub volume: VolumeParams,
}

impl Default for MeasureOptions {
    fn default() -> Self {
        Self {
            max_corners: 1100,
            seed: 0,
            imu: ImuOptions::default(),
            ruler_length_m: None,
            volume: VolumeParams::default(),
        }
    }
}

/// An up-to-scale model of a video and what made it.
pub struct Reconstruction {
    /// The tracks and keyframe pictures.
    pub tracked: TrackedVideo,
    /// The model.
    pub scene: Scene,
    /// How mapping went.
    pub map: MapReport,
    /// Tracking time, s.
    pub track_s: f64,
    /// Mapping time, s.
    pub sfm_s: f64,
    /// The video, camera and frame times as recorded inputs (for the later stages' records).
    pub inputs: Inputs,
}

/// Tracks and maps a video, writing `tracks.bin` and `sparse/` into the workspace.
pub fn reconstruct(
    input: &VideoInput,
    camera: &Camera,
    max_corners: usize,
    mapper: &MapperOptions,
    workspace: &Workspace,
    progress: &dyn Progress,
) -> Result<Reconstruction, StockpileError> {
    workspace.check_writable()?;
    let start = Instant::now();
    let tracked = track(input, camera, max_corners, progress)?;
    let track_s = start.elapsed().as_secs_f64();
    let inputs = input.inputs()?;
    let mut tracking = inputs.clone();
    tracking.setting("max_corners", max_corners);
    workspace.save_tracks(&tracked.tracks, &tracking)?;
    let start = Instant::now();
    let (scene, map) = map(&tracked, camera, mapper, &input.video, progress)?;
    let mut mapping = inputs.clone();
    mapping.mapper(mapper);
    workspace.save_sparse(&scene, &mapping)?;
    Ok(Reconstruction { tracked, scene, map, track_s, sfm_s: start.elapsed().as_secs_f64(), inputs })
}

/// A measured pile.
pub struct Measurement {
    /// What `report.json` holds.
    pub report: Report,
    /// The volume stage's full result (surface, region, dense points).
    pub estimate: VolumeEstimate,
    /// `report.html` in the workspace.
    pub report_html: PathBuf,
}

/// Measures the pile of `recording`: writes `tracks.bin`, `sparse/`, `metric/`, `report.json`,
/// `report.html`, `points.ply` and `pile.ply` into `workspace`. Needs an IMU log or a ruler
/// length for the metric scale (without either it stops after `sparse/`).
pub fn measure(
    recording: &Recording,
    options: &MeasureOptions,
    workspace: &Workspace,
    progress: &dyn Progress,
) -> Result<Measurement, StockpileError> {
    let input = &recording.input;
    // Every input is read and checked before the first expensive stage.
    let camera = Camera::from_json_file(&input.camera)?;
    if let Some(length_m) = options.ruler_length_m.filter(|l| !(l.is_finite() && *l > 0.0)) {
        let source = markerless_volume::RulerError::BadLength(length_m);
        return Err(StockpileError::Ruler { video: input.video.clone(), length_m, source });
    }
    let span = video_span(input)?;
    let log = recording.imu.as_deref().map(|p| read_imu(p, span, input.frames.is_some())).transpose()?;
    workspace.check_writable()?;
    workspace.create()?;
    let mapper = MapperOptions { seed: options.seed, ..MapperOptions::default() };
    let Reconstruction { tracked, scene, map, track_s, sfm_s, mut inputs } =
        reconstruct(input, &camera, options.max_corners, &mapper, workspace, progress)?;
    let no_scale = || StockpileError::NoScaleSource {
        registered: map.registered,
        keyframes: map.keyframes,
        sparse: workspace.sparse_dir(),
    };
    if recording.imu.is_none() && options.ruler_length_m.is_none() {
        return Err(no_scale());
    }

    let start = Instant::now();
    progress.begin(Stage::Scale.name(), None);
    let TrackedVideo { tracks, keyframe_colour, .. } = tracked;
    let keyframes = tracks.keyframes.iter().map(|&k| k as usize).zip(keyframe_colour).map(Ok);
    let views = views_of(&scene, keyframes, &input.video)?;
    let poses = match &log {
        Some(_) => timed_poses(&scene, &tracks.timestamps)?,
        None => Vec::new(),
    };
    let imu = log.as_ref().zip(recording.imu.as_deref()).map(|(log, path)| ImuInput {
        log,
        path,
        poses: &poses,
        options: options.imu.scale_options(input.frames.is_some()),
    });
    let ruler = options.ruler_length_m.map(|length_m| RulerInput {
        length_m,
        views: &views,
        camera: &camera,
        video: &input.video,
    });
    let metric = metric_scale(&scene, imu, ruler)?.ok_or_else(no_scale)?;
    let metric_model = metric_scene(&scene, &metric.sim);
    if let Some(imu) = &recording.imu {
        inputs.file("imu", imu)?;
    }
    options.imu.record(&mut inputs);
    inputs.setting("ruler_length_m", options.ruler_length_m);
    workspace.save_metric(&metric_model, &inputs)?;
    progress.end();
    let scale_s = start.elapsed().as_secs_f64();

    let start = Instant::now();
    progress.begin(Stage::Volume.name(), None);
    let views = metric_views(camera, views, &metric, &metric_model);
    let estimate = estimate_volume(&views, &options.volume)?;
    progress.end();
    let volume_s = start.elapsed().as_secs_f64();
    tracing::info!(volume_m3 = estimate.volume_m3, "measured the pile");

    let report = Report {
        volume: VolumeReport::from(&estimate),
        scale: metric.scale.clone(),
        imu_time_offset_s: metric.imu.as_ref().map(|m| m.time_offset_s),
        ruler: metric.ruler.clone(),
        keyframes: map.keyframes,
        registered_keyframes: map.registered,
        reprojection_rmse_px: map.reprojection_rmse_px,
        timings_s: Timings { track: track_s, sfm: sfm_s, scale: scale_s, volume: volume_s },
    };
    let plots: Vec<_> = metric.imu.as_ref().and_then(|m| imu_fit_plot(m, &poses)).into_iter().collect();
    let report_html = write_report(workspace.dir(), &report, &views, &estimate, &plots)?;
    let volume = &options.volume;
    inputs.setting("base", volume.base);
    inputs.setting("method", volume.method);
    inputs.setting("region", volume.toe.at);
    workspace.record_report(&inputs)?;
    Ok(Measurement { report, estimate, report_html })
}

/// The volume stage's input: the model-frame keyframes moved into the metric frame, with the
/// metric sparse points.
fn metric_views(camera: Camera, views: Vec<View>, metric: &Metric, metric_model: &Scene) -> Views {
    let s = &metric.scale;
    Views {
        camera,
        views: views
            .into_iter()
            .map(|v| View { image: v.image, cam_from_world: metric.sim.transform_pose(&v.cam_from_world) })
            .collect(),
        points: metric_model.points.iter().map(|p| p.xyz).collect(),
        gravity_up: Vector3::z(),
        scale_rel_sigma: s.std.map_or(0.05, |d| d / s.metres_per_unit),
    }
}

/// What re-scaling a workspace needs: an IMU log and/or a ruler length with the video.
#[derive(Clone, Debug, Default)]
pub struct ScaleInputs {
    /// The IMU log.
    pub imu: Option<PathBuf>,
    /// Frame times on the IMU clock (`frames.csv`); without it, `tracks.bin`'s times and an
    /// estimated offset.
    pub frames: Option<PathBuf>,
    /// How the IMU log gives the scale.
    pub imu_options: ImuOptions,
    /// Ruler length (m) and the workspace's video to find it in.
    pub ruler: Option<(f64, PathBuf)>,
}

impl ScaleInputs {
    /// The metric stage's recorded inputs: the IMU log, frame times and video, hashed, and the
    /// settings.
    fn record(&self) -> Result<Inputs, WorkspaceError> {
        let mut inputs = Inputs::default();
        let files = [("imu", self.imu.as_ref()), ("frames.csv", self.frames.as_ref())];
        for (role, path) in files.into_iter().chain([("video", self.ruler.as_ref().map(|(_, v)| v))]) {
            if let Some(path) = path {
                inputs.file(role, path)?;
            }
        }
        self.imu_options.record(&mut inputs);
        inputs.setting("ruler_length_m", self.ruler.as_ref().map(|(l, _)| *l));
        Ok(inputs)
    }
}

/// The metric scale of a workspace's model (`sparse/`), written as `metric/`; returns the scale
/// and the `metric/` folder.
pub fn scale_workspace(
    workspace: &Workspace,
    inputs: &ScaleInputs,
) -> Result<(Metric, PathBuf), StockpileError> {
    // The model first: its check against the record names a mixed workspace before anything else.
    let scene = workspace.load_sparse()?;
    let frame_times = match (&inputs.imu, &inputs.frames) {
        (None, _) => Vec::new(),
        (Some(_), Some(f)) => markerless_video::FrameTimes::read(f)?.rows().iter().map(|r| r.t).collect(),
        (Some(_), None) => workspace.load_tracks()?.timestamps,
    };
    let span = frame_times.first().zip(frame_times.last()).map(|(a, b)| (*a, *b));
    let log = inputs.imu.as_deref().map(|p| read_imu(p, span, inputs.frames.is_some())).transpose()?;
    let Some(camera) = scene.cameras.first() else {
        return Err(StockpileError::NoCamera { scene: workspace.scene_file() });
    };
    let views = match &inputs.ruler {
        Some((_, video)) => video_views(video, inputs.frames.clone(), &scene)?,
        None => Vec::new(),
    };
    let poses = match &log {
        Some(_) => timed_poses(&scene, &frame_times)?,
        None => Vec::new(),
    };
    let imu = log.as_ref().zip(inputs.imu.as_deref()).map(|(log, path)| ImuInput {
        log,
        path,
        poses: &poses,
        options: inputs.imu_options.scale_options(inputs.frames.is_some()),
    });
    let ruler = inputs.ruler.as_ref().map(|(length_m, video)| RulerInput {
        length_m: *length_m,
        views: &views,
        camera,
        video,
    });
    let metric = metric_scale(&scene, imu, ruler)?.ok_or(StockpileError::NoScaleInput)?;
    let dir = workspace.save_metric(&metric_scene(&scene, &metric.sim), &inputs.record()?)?;
    Ok((metric, dir))
}

//! The first stages: a video tracked (KLT, keyframes) and its keyframes mapped into an
//! up-to-scale model.

use std::path::{Path, PathBuf};

use markerless_geom::Camera;
use markerless_sfm::{map_tracks, Inputs, MapReport, MapperOptions, Scene, WorkspaceError};
use markerless_track::{open_with_camera, track_video, TrackedVideo, TrackerConfig, VideoInputError};
use markerless_video::{FrameTimes, OpenOptions};

use crate::{Progress, Stage, StockpileError, Untrackable};

/// A video, the camera that filmed it and, optionally, its frame times.
#[derive(Clone, Debug)]
pub struct VideoInput {
    /// An MP4/MOV file or a folder of images (sorted by name).
    pub video: PathBuf,
    /// Its `camera.json`; width and height must match the video's.
    pub camera: PathBuf,
    /// `frames.csv` (header `frame,t`, seconds) replacing the video's own times; times on the
    /// IMU clock make the IMU–video offset zero.
    pub frames: Option<PathBuf>,
}

impl VideoInput {
    /// The video, `camera.json` and `frames.csv` as a stage's recorded inputs (hashed).
    pub fn inputs(&self) -> Result<Inputs, WorkspaceError> {
        let mut inputs = Inputs::default();
        inputs.file("video", &self.video)?;
        inputs.file("camera.json", &self.camera)?;
        if let Some(frames) = &self.frames {
            inputs.file("frames.csv", frames)?;
        }
        Ok(inputs)
    }
}

/// The first and last frame time of the video (s), from its `frames.csv` (given, or inside an
/// image folder), else from
/// the container's frame count and rate (times from 0); `None` when the count is unknown. Opens
/// the video, so a missing or unreadable one fails here, before any work.
pub fn video_span(input: &VideoInput) -> Result<Option<(f64, f64)>, StockpileError> {
    let options = OpenOptions { frames_csv: input.frames.clone(), ..OpenOptions::default() };
    let info = markerless_video::open(&input.video, &options)?.info().clone();
    let folder_csv = input.video.join("frames.csv");
    if let Some(frames) = input.frames.as_ref().or(folder_csv.is_file().then_some(&folder_csv)) {
        let times = FrameTimes::read(frames)?;
        let rows = times.rows();
        return Ok(rows.first().zip(rows.last()).map(|(a, b)| (a.t, b.t)));
    }
    Ok(info.frame_count.filter(|&n| n > 0).map(|n| (0.0, (n - 1) as f64 / info.fps)))
}

/// Tracks every frame of the video (timestamps from `frames.csv` when given) aiming at
/// `max_corners` live tracks; fails when the camera's size differs from the video's, and when
/// the result cannot be mapped (one frame, no track, no camera motion).
pub fn track(
    input: &VideoInput,
    camera: &Camera,
    max_corners: usize,
    progress: &dyn Progress,
) -> Result<TrackedVideo, StockpileError> {
    let source = open_with_camera(&input.video, input.frames.as_deref(), camera, &input.camera)?;
    let info = source.info().clone();
    let mut config = TrackerConfig::default();
    config.detector.max_corners = max_corners;
    progress.begin(Stage::Track.name(), info.frame_count.map(|n| n as u64));
    let tracked = track_video(source, config, &mut |stats| {
        progress.step(&format!("{} tracks", stats.tracked + stats.started))
    });
    progress.end();
    let tracked = tracked.map_err(|source| VideoInputError::Track { video: input.video.clone(), source })?;
    let t = &tracked.tracks;
    let frames = t.timestamps.len();
    let problem = if frames < 2 {
        Some(Untrackable::OneFrame(frames))
    } else if t.tracks.is_empty() {
        Some(Untrackable::NoTracks { frames, width: t.width, height: t.height })
    } else if t.keyframes.len() < 2 {
        Some(Untrackable::NoMotion(frames))
    } else {
        None
    };
    if let Some(problem) = problem {
        return Err(StockpileError::Untrackable { video: input.video.clone(), problem });
    }
    tracing::info!(
        frames = t.timestamps.len(),
        keyframes = t.keyframes.len(),
        tracks = t.tracks.len(),
        "tracked {}",
        input.video.display()
    );
    Ok(tracked)
}

/// Maps the keyframes of a tracked video into an up-to-scale model.
pub fn map(
    tracked: &TrackedVideo,
    camera: &Camera,
    options: &MapperOptions,
    video: &Path,
    progress: &dyn Progress,
) -> Result<(Scene, MapReport), StockpileError> {
    progress.begin(Stage::Map.name(), None);
    let mapped = map_tracks(&tracked.tracks, camera, Some(&tracked.keyframe_gray), options);
    progress.end();
    let (scene, report) = mapped.map_err(|source| StockpileError::Map { video: video.to_owned(), source })?;
    tracing::info!(
        registered = report.registered,
        keyframes = report.keyframes,
        points = report.points,
        rmse_px = report.reprojection_rmse_px,
        "mapped {}",
        video.display()
    );
    Ok((scene, report))
}

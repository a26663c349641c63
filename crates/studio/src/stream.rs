//! One camera stream reconstructed on its own: KLT tracks (inside the image circle for a
//! fisheye), the incremental mapper on the keyframes, then every other frame posed against the
//! model, so that the whole stream has a [`Trajectory`].

use std::path::PathBuf;

use markerless_geom::camera::VirtualPerspective;
use markerless_geom::{Camera, CameraModel};
use markerless_image::{GrayImage, RgbImage};
use markerless_sfm::{map_tracks, MapReport, MapperOptions, Scene};
use markerless_track::{open_with_camera, track_video, ImageCircle, TrackerConfig, VideoInputError};
use markerless_video::FrameSource;
use nalgebra::Vector3;

use crate::error::StudioError;
use crate::trajectory::{PosedFrame, Trajectory};
use crate::{Progress, Stage};

/// Where one stream's recording is.
#[derive(Clone, Debug, PartialEq)]
pub struct StreamInput {
    /// An MP4/MOV file or a folder of images.
    pub video: PathBuf,
    /// The camera file it was read from (for messages).
    pub camera_path: PathBuf,
    /// Its intrinsics; width and height must match the video's.
    pub camera: Camera,
    /// `frame,t` CSV on the stream's own clock (seconds) replacing the video's times.
    pub frames: Option<PathBuf>,
}

/// A stream's model, the pose of every frame it could place, and the keyframe pictures.
#[derive(Clone, Debug)]
pub struct StreamModel {
    /// Keyframes, other registered frames and points (the stream's own frame and scale).
    pub scene: Scene,
    /// What the mapper did.
    pub report: MapReport,
    /// Every registered frame, on the stream's clock.
    pub trajectory: Trajectory,
    /// Frames in the video.
    pub frame_count: usize,
    /// Grey picture of each keyframe, keyed by frame index.
    pub keyframe_gray: Vec<(u32, GrayImage)>,
    /// Colour picture of each keyframe as the stream gave it, keyed by frame index.
    pub keyframe_colour: Vec<(u32, RgbImage)>,
}

/// The image circle of a fisheye camera: the disc of rays up to 90° from the axis (or the
/// model's limit), or `None` for a pinhole camera.
pub fn image_circle(camera: &Camera) -> Option<ImageCircle> {
    if matches!(camera.model(), CameraModel::Pinhole { .. }) {
        return None;
    }
    let (cx, cy) = camera.principal_point();
    let radius = (0..180)
        .map(|i| (90.0 - 0.5 * i as f64).to_radians())
        .find_map(|theta| camera.project(&Vector3::new(theta.sin(), 0.0, theta.cos())))
        .map(|px| (px.x - cx).hypot(px.y - cy))?;
    Some(ImageCircle { cx: cx as f32, cy: cy as f32, radius: radius as f32 })
}

/// Opens the video of `input` (with its frame CSV) and checks that the camera fits it.
pub fn open_checked(input: &StreamInput) -> Result<FrameSource, StudioError> {
    Ok(open_with_camera(&input.video, input.frames.as_deref(), &input.camera, &input.camera_path)?)
}

/// How the fisheye stream is reconstructed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum FisheyeRoute {
    /// On the fisheye images themselves, with bearings (the whole 180° view).
    #[default]
    Native,
    /// On a virtual perspective view of each frame (the published route): a pinhole camera
    /// of this horizontal field of view (radians) on the fisheye's axis, the frame's size.
    VirtualPerspective(f64),
}

/// Tracks and maps `input`, then poses every frame; `stage` names it in progress reports. A
/// fisheye stream goes by `route`.
pub fn reconstruct_stream(
    input: &StreamInput,
    route: FisheyeRoute,
    stage: Stage,
    seed: u64,
    progress: &dyn Progress,
) -> Result<StreamModel, StudioError> {
    let source = open_checked(input)?;
    let info = source.info().clone();
    let view = match route {
        FisheyeRoute::VirtualPerspective(fov) if image_circle(&input.camera).is_some() => {
            let view =
                VirtualPerspective::new(input.camera.clone(), info.width as u32, info.height as u32, fov)
                    .map_err(|e| StudioError::Options(format!("virtual perspective view: {e}")))?;
            Some((view.camera().clone(), view.remap_table()))
        }
        _ => None,
    };
    let camera = view.as_ref().map_or(&input.camera, |(c, _)| c);
    let source = source.map(|frame| {
        frame.map(|mut f| {
            if let Some((_, table)) = &view {
                f.image = table.apply(&f.image, [0, 0, 0]);
            }
            f
        })
    });
    let circle = image_circle(camera);
    let config = TrackerConfig {
        image_circle: circle,
        // A fundamental matrix does not hold between fisheye pixels; the mapper's robust
        // registration on bearings rejects the outliers instead.
        epipolar_threshold: circle.is_none().then_some(1.0),
        seed,
        ..TrackerConfig::default()
    };
    progress.begin(stage.name(), info.frame_count.map(|n| n as u64));
    let tracked = track_video(source, config, &mut |stats| {
        progress.step(&format!("{} tracks", stats.tracked + stats.started))
    });
    progress.end();
    let tracked = tracked.map_err(|source| VideoInputError::Track { video: input.video.clone(), source })?;
    let mapper = MapperOptions { seed, register_non_keyframes: true, ..MapperOptions::default() };
    let (scene, report) = map_tracks(&tracked.tracks, camera, Some(&tracked.keyframe_gray), &mapper)
        .map_err(|source| StudioError::Map { video: input.video.clone(), source })?;
    let times = &tracked.tracks.timestamps;
    let trajectory = Trajectory::new(
        scene
            .frames
            .iter()
            .filter(|f| f.registered)
            .map(|f| PosedFrame {
                frame: f.index,
                t: times[f.index as usize],
                cam_from_world: f.cam_from_world,
            })
            .collect(),
    );
    tracing::info!(
        video = %input.video.display(),
        keyframes = report.keyframes,
        registered = report.registered + report.non_keyframes_registered,
        frames = times.len(),
        rmse_px = report.reprojection_rmse_px,
        "reconstructed"
    );
    let keyframes = &tracked.tracks.keyframes;
    let keyframe_gray = keyframes.iter().copied().zip(tracked.keyframe_gray).collect();
    let keyframe_colour = keyframes.iter().copied().zip(tracked.keyframe_colour).collect();
    Ok(StreamModel { scene, report, trajectory, frame_count: times.len(), keyframe_gray, keyframe_colour })
}

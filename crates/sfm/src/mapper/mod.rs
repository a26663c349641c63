//! Incremental mapper for video tracks and photo sets: initial pair, registration of views by
//! P3P + RANSAC with refinement in a sequential or next-best-view order, triangulation of new
//! tracks with angle/reprojection/depth checks, local bundle adjustment around each new view,
//! periodic and final global adjustment, loop closure when keyframe images are given
//! ([`loops`]), outlier filtering and re-triangulation, then sanity checks of the result.

mod bundle;
mod init;
mod loops;
mod order;
mod photos;
mod state;

use std::time::Instant;

use markerless_geom::robust::{ransac, AbsolutePoseEstimator, ImageUnits, RansacOptions};
use markerless_geom::Camera;
use markerless_image::GrayImage;
use markerless_track::Tracks;
use nalgebra::Vector3;
use serde::Serialize;

use crate::scene::Scene;
pub use loops::{LoopOptions, LoopPair, LoopReport};
pub use order::RegistrationOrder;
pub use photos::{map_photos, PhotoTracks};
use state::Map;

/// Mapper settings (pixels, degrees).
#[derive(Clone, Debug, PartialEq)]
pub struct MapperOptions {
    /// Seed of every RANSAC.
    pub seed: u64,
    /// RANSAC inlier threshold and largest accepted reprojection error, pixels.
    pub max_error_px: f64,
    /// Huber scale of the bundle adjustment, pixels.
    pub huber_px: f64,
    /// Smallest triangulation angle of a new point, degrees.
    pub min_triangulation_angle_deg: f64,
    /// Smallest median triangulation angle of the initial pair, degrees.
    pub min_initial_angle_deg: f64,
    /// Fewest inliers of the initial pair.
    pub min_initial_inliers: usize,
    /// Largest share of the initial pair's inliers a homography may explain.
    pub max_homography_ratio: f64,
    /// How many later keyframes are tried as the second view of the initial pair.
    pub initial_search: usize,
    /// Fewest P3P inliers to register a keyframe.
    pub min_registration_inliers: usize,
    /// Keyframes adjusted by each local bundle adjustment (the newest ones).
    pub local_window: usize,
    /// A global bundle adjustment runs after this many registrations.
    pub global_every: usize,
    /// Iteration cap of each bundle adjustment.
    pub ba_max_iterations: usize,
    /// Solver threads (0: all cores).
    pub threads: usize,
    /// Largest final reprojection RMSE accepted as a sane model, pixels.
    pub max_rmse_px: f64,
    /// Loop closure (used when keyframe images are given).
    pub loops: LoopOptions,
    /// After mapping, also register every other frame by P3P against the model (its poses are
    /// not adjusted and do not move the keyframes).
    pub register_non_keyframes: bool,
}

impl Default for MapperOptions {
    fn default() -> Self {
        Self {
            seed: 0,
            max_error_px: 2.0,
            huber_px: 1.0,
            min_triangulation_angle_deg: 1.0,
            min_initial_angle_deg: 2.0,
            min_initial_inliers: 60,
            max_homography_ratio: 0.9,
            initial_search: 8,
            min_registration_inliers: 20,
            local_window: 6,
            global_every: 10,
            ba_max_iterations: 20,
            threads: 0,
            max_rmse_px: 1.5,
            loops: LoopOptions::default(),
            register_non_keyframes: false,
        }
    }
}

/// A keyframe that could not be registered and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RegistrationFailure {
    /// Frame index in the video.
    pub frame: u32,
    /// What failed.
    pub reason: String,
}

/// What the mapper did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MapReport {
    /// Keyframes in the input.
    pub keyframes: usize,
    /// Keyframes registered.
    pub registered: usize,
    /// Other frames registered (with [`MapperOptions::register_non_keyframes`]).
    pub non_keyframes_registered: usize,
    /// Frame indices of the initial pair.
    pub initial_pair: [u32; 2],
    /// Median triangulation angle of the initial pair, degrees.
    pub initial_angle_deg: f64,
    /// Keyframes that failed, in video order.
    pub failures: Vec<RegistrationFailure>,
    /// Points in the model.
    pub points: usize,
    /// Mean observations per point.
    pub mean_track_length: f64,
    /// Final reprojection RMSE, pixels.
    pub reprojection_rmse_px: f64,
    /// Bundle adjustments run (local and global).
    pub bundle_adjustments: usize,
    /// Loops closed.
    pub loop_closure: LoopReport,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// Why no model could be built.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    /// The tracks are unusable.
    #[error("tracks: {0}")]
    InvalidTracks(String),
    /// Fewer than two keyframes.
    #[error(
        "{0} keyframes: need at least two keyframes with camera motion between them (film a longer walk)"
    )]
    TooFewKeyframes(usize),
    /// No pair of keyframes gave a usable relative pose.
    #[error("no initial pair of keyframes: {}", summarize(.0))]
    NoInitialPair(Vec<String>),
    /// The bundle adjuster failed.
    #[error("bundle adjustment: {0}")]
    Bundle(#[from] markerless_optim::OptimError),
    /// The keyframe images cannot serve loop closure.
    #[error("loop closure: {0}")]
    LoopImages(String),
    /// The final model failed a sanity check.
    #[error("the reconstruction failed its sanity check: {0}")]
    Insane(String),
}

fn summarize(reasons: &[String]) -> String {
    let head: Vec<&str> = reasons.iter().take(4).map(String::as_str).collect();
    let more = reasons.len().saturating_sub(head.len());
    let tail = if more > 0 { format!("; and {more} more pairs") } else { String::new() };
    format!("{}{tail}", head.join("; "))
}

/// Registers view `v` against the landmarks by P3P + RANSAC (with LM refit of the inliers).
fn register(map: &mut Map, v: usize, opts: &MapperOptions, units: ImageUnits) -> Result<(), String> {
    let (mut bearings, mut points) = (Vec::new(), Vec::new());
    for o in &map.views[v].obs {
        if let Some(l) = map.track_landmark[o.track as usize] {
            let lm = &map.landmarks[l as usize];
            if lm.alive {
                bearings.push(o.bearing);
                points.push(lm.xyz);
            }
        }
    }
    if points.len() < opts.min_registration_inliers {
        return Err(format!(
            "only {} of its tracks have 3D points (need {}): the tracks broke (fast motion, blur, textureless view or a cut)",
            points.len(),
            opts.min_registration_inliers
        ));
    }
    let est = AbsolutePoseEstimator::new(&bearings, &points, units).map_err(|e| e.to_string())?;
    let options = RansacOptions {
        threshold: opts.max_error_px,
        seed: opts.seed ^ v as u64,
        ..RansacOptions::default()
    };
    let result = ransac(&est, &options).map_err(|e| format!("P3P RANSAC: {e}"))?;
    if result.inliers.len() < opts.min_registration_inliers {
        return Err(format!(
            "{} P3P inliers of {} (need {})",
            result.inliers.len(),
            points.len(),
            opts.min_registration_inliers
        ));
    }
    map.views[v].pose = Some(result.model);
    Ok(())
}

/// Triangulates every track seen in view `v` that has no landmark yet.
fn triangulate_view(map: &mut Map, v: usize, opts: &MapperOptions) -> usize {
    let tracks: Vec<u32> = map.views[v]
        .obs
        .iter()
        .filter(|o| map.track_landmark[o.track as usize].is_none())
        .map(|o| o.track)
        .collect();
    tracks.into_iter().filter(|&t| map.triangulate_track(t, opts)).count()
}

/// Builds a model from the keyframes of `tracks` seen by `camera`, registered in video order;
/// with `keyframe_images` (the grey image of each of `tracks.keyframes`, in order) it also
/// closes loops.
pub fn map_tracks(
    tracks: &Tracks,
    camera: &Camera,
    keyframe_images: Option<&[GrayImage]>,
    opts: &MapperOptions,
) -> Result<(Scene, MapReport), MapError> {
    let start = Instant::now();
    let map = Map::new(tracks, camera)?;
    let video = Video { tracks, keyframe_images };
    map_views(map, RegistrationOrder::Sequential, Some(video), opts, start)
}

/// What only a video gives the mapper: its tracks over every frame (for registering the
/// non-keyframes) and, optionally, the keyframe images (for closing loops).
struct Video<'a> {
    tracks: &'a Tracks,
    keyframe_images: Option<&'a [GrayImage]>,
}

/// Builds a model from the views of `map`, registered in `order`; `start` is when the caller
/// began (the report's wall time counts from it).
fn map_views(
    mut map: Map,
    order: RegistrationOrder,
    video: Option<Video<'_>>,
    opts: &MapperOptions,
    start: Instant,
) -> Result<(Scene, MapReport), MapError> {
    if map.views.len() < 2 {
        return Err(MapError::TooFewKeyframes(map.views.len()));
    }
    let pair = init::find_initial_pair(&map, order, opts).map_err(MapError::NoInitialPair)?;
    let (first, second) = (pair.first, pair.second);
    map.views[first].pose = Some(markerless_geom::Se3::identity());
    map.views[second].pose = Some(pair.relative);
    triangulate_view(&mut map, second, opts);
    let gauge = (first, second);
    let mut bundles = 0;
    let min_angle = opts.min_triangulation_angle_deg.to_radians();
    bundle::adjust(&mut map, &[first, second], gauge, opts)?;
    bundles += 1;
    map.filter_outliers(opts.max_error_px, min_angle);

    let (fx, fy) = map.camera.focal();
    let units = ImageUnits {
        focal_px: 0.5 * (fx + fy),
        width_px: map.camera.width() as f64,
        height_px: map.camera.height() as f64,
    };
    let mut scheduler = order::Scheduler::new(order, &map, first, second);
    let mut recent: Vec<usize> = vec![first, second];
    let mut step = 0;
    while let Some(v) = scheduler.next(&map, opts) {
        step += 1;
        if let Err(reason) = register(&mut map, v, opts, units) {
            scheduler.failed(&map, v, reason);
            continue;
        }
        scheduler.registered(v);
        map.extend_landmarks(v as u32, opts.max_error_px);
        triangulate_view(&mut map, v, opts);
        recent.push(v);
        let window = order::local_window(order, &map, &recent, v, opts);
        bundle::adjust(&mut map, &window, gauge, opts)?;
        bundles += 1;
        map.filter_outliers(opts.max_error_px, min_angle);
        if step % opts.global_every == 0 {
            let all: Vec<usize> = map.registered().collect();
            bundle::adjust(&mut map, &all, gauge, opts)?;
            bundles += 1;
            map.filter_outliers(opts.max_error_px, min_angle);
        }
    }
    let mut loop_closure = LoopReport::default();
    if let Some(images) = video.as_ref().and_then(|v| v.keyframe_images) {
        loop_closure = loops::close_loops(&mut map, images, &opts.loops, opts.max_error_px, opts.seed)
            .map_err(MapError::LoopImages)?;
        if !loop_closure.pairs.is_empty() {
            // The loop observations disagree with the drifted model by pixels: let the
            // adjustment converge before any filtering.
            let all: Vec<usize> = map.registered().collect();
            let long = MapperOptions { ba_max_iterations: 3 * opts.ba_max_iterations, ..opts.clone() };
            bundle::adjust(&mut map, &all, gauge, &long)?;
            bundles += 1;
        }
    }
    // Final polish: global adjustment, re-triangulation of tracks broken by filtering, again.
    for _ in 0..2 {
        let all: Vec<usize> = map.registered().collect();
        bundle::adjust(&mut map, &all, gauge, opts)?;
        bundles += 1;
        map.filter_outliers(opts.max_error_px, min_angle);
        for v in map.registered().collect::<Vec<_>>() {
            map.extend_landmarks(v as u32, opts.max_error_px);
            triangulate_view(&mut map, v, opts);
        }
    }
    let all: Vec<usize> = map.registered().collect();
    bundle::adjust(&mut map, &all, gauge, opts)?;
    bundles += 1;
    map.filter_outliers(opts.max_error_px, min_angle);

    let failures = scheduler.into_failures(&map, opts);
    let keyframes = map.views.len();
    let registered = map.registered().count();
    let non_keyframes_registered = match &video {
        Some(video) if opts.register_non_keyframes => {
            register_non_keyframes(&mut map, video.tracks, opts, units)
        }
        _ => 0,
    };

    let scene = map.to_scene();
    scene.validate().map_err(|e| MapError::Insane(e.0))?;
    let stats = scene.reprojection_stats();
    let report = MapReport {
        keyframes,
        registered,
        non_keyframes_registered,
        initial_pair: [map.views[first].frame, map.views[second].frame],
        initial_angle_deg: pair.median_angle.to_degrees(),
        failures,
        points: scene.points.len(),
        mean_track_length: scene.mean_track_length(),
        reprojection_rmse_px: stats.rmse_px,
        bundle_adjustments: bundles,
        loop_closure,
        seconds: start.elapsed().as_secs_f64(),
    };
    sanity_check(&scene, &report, opts)?;
    Ok((scene, report))
}

/// Registers every frame of `tracks` that is not a keyframe by P3P + RANSAC against the
/// landmarks and links its inlier observations; returns how many were registered.
fn register_non_keyframes(map: &mut Map, tracks: &Tracks, opts: &MapperOptions, units: ImageUnits) -> usize {
    let keyframe: std::collections::HashSet<u32> = map.views.iter().map(|v| v.frame).collect();
    let mut registered = 0;
    for frame in (0..tracks.timestamps.len() as u32).filter(|f| !keyframe.contains(f)) {
        let v = map.add_frame_view(tracks, frame);
        if register(map, v, opts, units).is_ok() {
            map.extend_landmarks(v as u32, opts.max_error_px);
            registered += 1;
        }
    }
    registered
}

/// Refuses a model whose errors or tracks are not plausible.
fn sanity_check(scene: &Scene, report: &MapReport, opts: &MapperOptions) -> Result<(), MapError> {
    let stats = scene.reprojection_stats();
    let insane = |s: String| Err(MapError::Insane(s));
    if !(stats.rmse_px.is_finite() && stats.rmse_px <= opts.max_rmse_px) {
        return insane(format!(
            "reprojection RMSE {:.3} px exceeds {:.3} px",
            stats.rmse_px, opts.max_rmse_px
        ));
    }
    if stats.unprojectable > 0 {
        return insane(format!("{} observations do not project", stats.unprojectable));
    }
    if scene.points.len() < opts.min_registration_inliers {
        return insane(format!("only {} points", scene.points.len()));
    }
    if report.mean_track_length < 2.0 {
        return insane(format!("mean track length {:.2} below 2", report.mean_track_length));
    }
    let centres: Vec<Vector3<f64>> =
        scene.frames.iter().filter(|f| f.registered).map(|f| f.cam_from_world.centre()).collect();
    if centres.iter().any(|c| !c.iter().all(|v| v.is_finite())) {
        return insane("a camera centre is not finite".into());
    }
    Ok(())
}

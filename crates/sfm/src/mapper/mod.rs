//! Incremental mapper for video tracks and photo sets: initial pair, registration of views by
//! P3P + RANSAC with refinement (or on landmarks and rays of registered views together) in a
//! sequential or next-best-view order, triangulation of new
//! tracks with angle/reprojection/depth checks, local bundle adjustment around each new view,
//! periodic and final global adjustment, loop closure when keyframe images are given
//! (`loops`), outlier filtering and re-triangulation, then sanity checks of the result.

mod bundle;
mod init;
mod loops;
mod model;
mod order;
mod photos;
mod register;
mod state;

use std::time::Instant;

use markerless_geom::robust::ImageUnits;
use markerless_geom::{Camera, CameraModel};
use markerless_image::GrayImage;
use markerless_track::Tracks;
use nalgebra::Vector3;
use serde::Serialize;

use crate::scene::Scene;
pub use loops::{LoopImagesError, LoopOptions, LoopPair, LoopReport};
use model::{triangulate_view, Model};
pub use order::RegistrationOrder;
pub use photos::{map_photos, PhotoTracks, PhotoTracksError};
use register::register;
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
    /// A keyframe that P3P cannot register is registered on its landmarks and the rays of its
    /// other tracks in registered views together when at least this many landmarks, and
    /// `min_registration_inliers` landmarks and rays in all, agree (0: never).
    pub min_points_with_rays: usize,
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
    /// Intrinsics the global adjustments refine (pinhole cameras; none by default).
    pub refine_intrinsics: RefineIntrinsics,
}

/// Which intrinsics of a pinhole camera the global bundle adjustments refine, shared by every
/// view (local adjustments hold them).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RefineIntrinsics {
    /// `fx` and `fy` by one scale (their ratio, the pixel aspect, stays as given).
    pub focal: bool,
    /// `cx`, `cy`.
    pub principal_point: bool,
    /// `k1, k2, p1, p2, k3`.
    pub distortion: bool,
}

impl RefineIntrinsics {
    /// Whether anything is refined.
    pub fn any(&self) -> bool {
        self.focal || self.principal_point || self.distortion
    }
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
            min_points_with_rays: 0,
            local_window: 6,
            global_every: 10,
            ba_max_iterations: 20,
            threads: 0,
            max_rmse_px: 1.5,
            loops: LoopOptions::default(),
            register_non_keyframes: false,
            refine_intrinsics: RefineIntrinsics::default(),
        }
    }
}

impl MapperOptions {
    /// Fewest landmarks a view must see to be worth an attempt at registering it.
    fn min_visible(&self) -> usize {
        match self.min_points_with_rays {
            0 => self.min_registration_inliers,
            n => self.min_registration_inliers.min(n.max(3)),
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
    /// The camera's intrinsics `[fx, fy, cx, cy, distortion…]` (pixels) after mapping: as
    /// given, or refined with [`MapperOptions::refine_intrinsics`].
    pub intrinsics: Vec<f64>,
    /// Further models grown from the views the first could not register and merged into it
    /// (photo sets whose views fall apart into groups joined by few tracks).
    pub merged_models: usize,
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
        "{0} keyframes: a model needs two keyframes with camera motion between them, and the camera does not move enough for a second one; film while walking around the subject"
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
    LoopImages(#[from] LoopImagesError),
    /// The final model failed a sanity check.
    #[error("the reconstruction failed its sanity check: {0}")]
    Insane(String),
    /// The options do not fit the input.
    #[error("options: {0}")]
    Options(String),
}

fn summarize(reasons: &[String]) -> String {
    let head: Vec<&str> = reasons.iter().take(4).map(String::as_str).collect();
    let more = reasons.len().saturating_sub(head.len());
    let tail = if more > 0 { format!("; and {more} more pairs") } else { String::new() };
    format!("{}{tail}", head.join("; "))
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
    map: Map,
    order: RegistrationOrder,
    video: Option<Video<'_>>,
    opts: &MapperOptions,
    start: Instant,
) -> Result<(Scene, MapReport), MapError> {
    if map.views.len() < 2 {
        return Err(MapError::TooFewKeyframes(map.views.len()));
    }
    if opts.refine_intrinsics.any() && !matches!(map.camera.model(), CameraModel::Pinhole { .. }) {
        return Err(MapError::Options(format!(
            "refining intrinsics needs a pinhole camera, this one is {}: calibrate it with `markerless calibrate` and keep its intrinsics fixed",
            map.camera.model().name()
        )));
    }
    let units = ImageUnits::of(&map.camera);
    // Unordered photos may fall apart into groups linked only by weak views: another model is
    // grown from the views left and merged in when it shares a registered view.
    let blank = (order == RegistrationOrder::NextBestView).then(|| map.clone());
    let mut model = Model::start(map, order, opts, &[])?;
    let pair = &model.pair;
    let views = |v: usize| model.map.views[v].frame;
    tracing::info!(
        first = views(pair.first),
        second = views(pair.second),
        angle_deg = pair.median_angle.to_degrees(),
        "initial pair"
    );
    let mut scheduler = model.grow(order, opts, units)?;
    let mut merged_models = 0;
    // Views a further model registered but could not bring into this one.
    let mut apart: Vec<usize> = Vec::new();
    if let Some(blank) = blank {
        loop {
            let taken: Vec<bool> = model.map.views.iter().map(|v| v.pose.is_some()).collect();
            if taken.iter().filter(|&&t| !t).count() < 2 {
                break;
            }
            let Ok(mut other) = Model::start(blank.clone(), order, opts, &taken) else { break };
            other.grow(order, opts, units)?;
            if !model.merge(&other, opts)? {
                apart = other.map.registered().filter(|&v| !taken[v]).collect();
                break;
            }
            merged_models += 1;
            tracing::info!(views = other.map.registered().count(), "merged a further model");
            scheduler = model.grow(order, opts, units)?;
        }
    }
    let mut loop_closure = LoopReport::default();
    if let Some(images) = video.as_ref().and_then(|v| v.keyframe_images) {
        loop_closure = loops::close_loops(&mut model.map, images, &opts.loops, opts.max_error_px, opts.seed)
            .map_err(MapError::LoopImages)?;
        if !loop_closure.pairs.is_empty() {
            // The loop observations disagree with the drifted model by pixels: let the
            // adjustment converge before any filtering.
            let all: Vec<usize> = model.map.registered().collect();
            let long = MapperOptions { ba_max_iterations: 3 * opts.ba_max_iterations, ..opts.clone() };
            let gauge = model.gauge();
            bundle::adjust(&mut model.map, &all, gauge, &long, true)?;
            model.bundles += 1;
        }
        tracing::info!(
            pairs = loop_closure.pairs.len(),
            linked = loop_closure.linked,
            merged = loop_closure.merged,
            "loop closure"
        );
    }
    // Final polish: global adjustment, re-triangulation of tracks broken by filtering, again.
    for _ in 0..2 {
        model.adjust_all(opts)?;
        for v in model.map.registered().collect::<Vec<_>>() {
            model.map.extend_landmarks(v as u32, opts.max_error_px);
            triangulate_view(&mut model.map, v, opts);
        }
    }
    model.adjust_all(opts)?;
    let Model { mut map, pair, bundles } = model;

    let mut failures = scheduler.into_failures(&map, opts);
    for f in &failures {
        tracing::info!(frame = f.frame, "not registered: {}", f.reason);
    }
    if !apart.is_empty() {
        let group = format!(
            "it belongs to a second group of {} photos that shares no registered photo and too few points with this model (reconstruct that group on its own, or add photos between the two)",
            apart.len()
        );
        for f in failures.iter_mut().filter(|f| apart.iter().any(|&v| map.views[v].frame == f.frame)) {
            f.reason = format!("{group}; {}", f.reason);
        }
    }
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
        initial_pair: [map.views[pair.first].frame, map.views[pair.second].frame],
        initial_angle_deg: pair.median_angle.to_degrees(),
        failures,
        points: scene.points.len(),
        mean_track_length: scene.mean_track_length(),
        reprojection_rmse_px: stats.rmse_px,
        bundle_adjustments: bundles,
        intrinsics: map.camera.params(),
        merged_models,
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

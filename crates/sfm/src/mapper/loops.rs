//! Loop closure for walks that come back to where they started (a circle around a pile).
//!
//! KLT tracks break long before the walk returns, so the last keyframes never share a track with
//! the first ones and the model drifts along the loop (scale and orientation). After sequential
//! mapping, pairs of keyframes far apart in the video that see the same landmarks from nearly the
//! same direction and distance are found from the poses. Each landmark of the earlier view is
//! tracked into the later one by pyramidal Lucas–Kanade, seeded at its predicted projection and
//! checked forward–backward; a P3P RANSAC of the later view against those landmarks keeps the
//! consistent ones. The strongest pair's pose correction is spread along the walk first (drift
//! grows with the keyframe index), which brings the other pairs' predictions close. Each kept
//! observation is linked to the earlier landmark, merging the later view's own landmark of the
//! same point when it has one, so that the next global bundle adjustment closes the loop.

use markerless_geom::robust::{ransac, AbsolutePoseEstimator, ImageUnits, RansacOptions};
use markerless_geom::{rotation_distance, Se3};
use markerless_image::{GrayImage, Pyramid, PyramidError};
use markerless_track::{track_points_fb, LkParams};
use nalgebra::{Vector2, Vector3};
use serde::Serialize;

use super::state::Map;

/// Loop-closure settings (keyframes, degrees, pixels).
#[derive(Clone, Debug, PartialEq)]
pub struct LoopOptions {
    /// Fewest keyframes between the two views of a loop pair.
    pub min_gap: usize,
    /// Largest angle between the two views' rays to a shared landmark, degrees.
    pub max_ray_angle_deg: f64,
    /// Largest ratio of the two views' distances to a shared landmark (the scale change
    /// translation-only Lucas–Kanade tolerates).
    pub max_depth_ratio: f64,
    /// Fewest predicted shared landmarks for a pair to be tried.
    pub min_predicted: usize,
    /// Fewest P3P inliers for a pair to be accepted.
    pub min_inliers: usize,
    /// Largest forward–backward tracking error, pixels.
    pub max_fb_error_px: f32,
    /// A tracked landmark merges with the later view's own landmark observed within this
    /// distance, pixels.
    pub merge_px: f64,
    /// Largest disagreement between the later view's mapped pose and its pose from the loop
    /// landmarks (rotation, degrees); more means a false loop, or drift too large to adjust.
    pub max_correction_deg: f64,
    /// Lucas–Kanade settings of the guided tracking.
    pub lk: LkParams,
}

impl Default for LoopOptions {
    fn default() -> Self {
        Self {
            min_gap: 30,
            max_ray_angle_deg: 20.0,
            max_depth_ratio: 1.3,
            min_predicted: 60,
            min_inliers: 40,
            max_fb_error_px: 1.0,
            merge_px: 1.5,
            max_correction_deg: 15.0,
            lk: LkParams::default(),
        }
    }
}

/// One closed loop: a later keyframe linked to the landmarks of an earlier one.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LoopPair {
    /// Frame index of the earlier keyframe.
    pub earlier: u32,
    /// Frame index of the later keyframe.
    pub later: u32,
    /// Landmarks predicted in both.
    pub predicted: usize,
    /// Tracked into the later keyframe (forward–backward checked).
    pub tracked: usize,
    /// Consistent with one pose of the later keyframe (P3P RANSAC inliers).
    pub inliers: usize,
    /// Rotation between the later keyframe's mapped pose and its pose from the earlier
    /// landmarks, degrees: the drift the loop corrects.
    pub correction_deg: f64,
}

/// What loop closure did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LoopReport {
    /// Accepted pairs.
    pub pairs: Vec<LoopPair>,
    /// New observations of earlier landmarks in later keyframes.
    pub linked: usize,
    /// Later landmarks merged into the earlier ones they duplicate.
    pub merged: usize,
}

/// A landmark of the earlier view predicted in the later one.
struct Candidate {
    landmark: u32,
    /// Observed pixel in the earlier view.
    from: [f32; 2],
    /// Predicted pixel in the later view.
    to: [f32; 2],
}

/// Landmarks observed in view `a` but not in `b` that `b` should see at a similar angle and
/// distance, with their predicted pixels in `b`.
fn predict(map: &Map, a: usize, b: usize, opts: &LoopOptions) -> Vec<Candidate> {
    let (Some(pa), Some(pb)) = (map.views[a].pose, map.views[b].pose) else { return Vec::new() };
    let (ca, cb) = (pa.centre(), pb.centre());
    let margin = (opts.lk.window / 2 + 2) as f64;
    let (w, h) = (map.camera.width() as f64, map.camera.height() as f64);
    let max_cos = opts.max_ray_angle_deg.to_radians().cos();
    let mut out = Vec::new();
    for o in &map.views[a].obs {
        let Some(l) = o.landmark else { continue };
        let lm = &map.landmarks[l as usize];
        if !lm.alive || lm.obs.iter().any(|&(v, _)| v as usize == b) {
            continue;
        }
        let (ra, rb) = (lm.xyz - ca, lm.xyz - cb);
        let (da, db) = (ra.norm(), rb.norm());
        if ra.dot(&rb) < max_cos * da * db || da.max(db) > opts.max_depth_ratio * da.min(db) {
            continue;
        }
        let Some(p) = map.camera.project(&pb.act(&lm.xyz)) else { continue };
        if p.x < margin || p.y < margin || p.x > w - 1.0 - margin || p.y > h - 1.0 - margin {
            continue;
        }
        out.push(Candidate {
            landmark: l,
            from: [o.px.x as f32, o.px.y as f32],
            to: [p.x as f32, p.y as f32],
        });
    }
    out
}

/// Loop pairs to try: for each registered view, the earlier view at least `min_gap` keyframes
/// before it with the most predicted landmarks (when there are enough).
fn find_pairs(map: &Map, opts: &LoopOptions) -> Vec<(usize, usize, Vec<Candidate>)> {
    let registered: Vec<usize> = map.registered().collect();
    let axis = |v: usize| map.views[v].pose.map(|p| p.rotation.inverse() * Vector3::z());
    // Views whose optical axes differ by more than this cannot share rays within the limit.
    let max_axis_cos = (opts.max_ray_angle_deg + 60.0).min(180.0).to_radians().cos();
    let mut pairs = Vec::new();
    for &b in &registered {
        let zb = axis(b).expect("registered");
        let best = registered
            .iter()
            .take_while(|&&a| a + opts.min_gap <= b)
            .filter(|&&a| axis(a).expect("registered").dot(&zb) >= max_axis_cos)
            .map(|&a| (a, predict(map, a, b, opts)))
            .max_by_key(|(a, c)| (c.len(), std::cmp::Reverse(*a)));
        if let Some((a, candidates)) = best {
            if candidates.len() >= opts.min_predicted {
                pairs.push((a, b, candidates));
            }
        }
    }
    pairs
}

/// Tracks `candidates` from `from` into `to` seeded at their predictions, forward–backward
/// checked within `max_fb` pixels; returns `(candidate, pixel)` pairs.
fn guided_track(
    from: &Pyramid,
    to: &Pyramid,
    candidates: &[Candidate],
    lk: &LkParams,
    max_fb: f32,
) -> Vec<(usize, [f32; 2])> {
    let starts: Vec<[f32; 2]> = candidates.iter().map(|c| c.from).collect();
    let guesses: Vec<[f32; 2]> = candidates.iter().map(|c| c.to).collect();
    track_points_fb(from, to, &starts, Some(&guesses), lk, max_fb)
        .into_iter()
        .enumerate()
        .filter_map(|(i, q)| q.map(|q| (i, q)))
        .collect()
}

/// A verified loop pair: the later view's pose from the earlier landmarks and the
/// observations `(landmark, pixel, bearing)` consistent with it.
struct Verified {
    pose: Se3,
    inliers: Vec<(u32, Vector2<f64>, Vector3<f64>)>,
    pair: LoopPair,
}

/// Everything [`verify`] needs besides the pair.
struct Context<'a> {
    images: &'a [GrayImage],
    opts: &'a LoopOptions,
    units: ImageUnits,
    threshold_px: f64,
    seed: u64,
}

/// Tracks the candidates of pair `(a, b)` and fits view `b`'s pose to them by P3P RANSAC;
/// `None` when too few agree or the pose disagrees with the mapped one by more than
/// `max_correction_deg`.
fn verify(
    map: &Map,
    ctx: &Context,
    a: usize,
    b: usize,
    candidates: &[Candidate],
) -> Result<Option<Verified>, LoopImagesError> {
    let opts = ctx.opts;
    let pyramid = |v: usize| {
        Pyramid::build(&ctx.images[v].to_f32(), opts.lk.levels)
            .map_err(|source| LoopImagesError::Pyramid { frame: map.views[v].frame, source })
    };
    let tracked = guided_track(&pyramid(a)?, &pyramid(b)?, candidates, &opts.lk, opts.max_fb_error_px);
    let mut bearings = Vec::with_capacity(tracked.len());
    let mut points = Vec::with_capacity(tracked.len());
    let mut observed = Vec::with_capacity(tracked.len());
    for &(i, q) in &tracked {
        let px = Vector2::new(q[0] as f64, q[1] as f64);
        let Some(bearing) = map.camera.unproject(&px) else { continue };
        bearings.push(bearing);
        points.push(map.landmarks[candidates[i].landmark as usize].xyz);
        observed.push((candidates[i].landmark, px, bearing));
    }
    if observed.len() < opts.min_inliers {
        return Ok(None);
    }
    let Ok(est) = AbsolutePoseEstimator::new(&bearings, &points, ctx.units) else { return Ok(None) };
    let options = RansacOptions {
        threshold: ctx.threshold_px,
        seed: ctx.seed ^ ((b as u64) << 20) ^ a as u64,
        ..RansacOptions::default()
    };
    let Ok(fit) = ransac(&est, &options) else { return Ok(None) };
    let mapped = map.views[b].pose.expect("loop views are registered");
    let correction = rotation_distance(&fit.model.rotation, &mapped.rotation).to_degrees();
    if fit.inliers.len() < opts.min_inliers || correction > opts.max_correction_deg {
        return Ok(None);
    }
    Ok(Some(Verified {
        pose: fit.model,
        inliers: fit.inliers.iter().map(|&i| observed[i]).collect(),
        pair: LoopPair {
            earlier: map.views[a].frame,
            later: map.views[b].frame,
            predicted: candidates.len(),
            tracked: tracked.len(),
            inliers: fit.inliers.len(),
            correction_deg: correction,
        },
    }))
}

/// Moves the walk after view `a` onto the loop: view `b` gets `loop_pose` exactly, views and
/// landmarks in between a share `exp(α·log D)` of the world correction `D` growing linearly
/// with the keyframe index (α = 0 at `a`, 1 at `b` and after), as drift accumulates.
fn spread_correction(map: &mut Map, a: usize, b: usize, loop_pose: &Se3) {
    let mapped = map.views[b].pose.expect("loop views are registered");
    // Drifted world → corrected world, so that `loop_pose ∘ D = mapped`.
    let xi = (loop_pose.inverse() * mapped).log();
    let share = |v: usize| Se3::exp(&(xi * ((v as f64 - a as f64) / (b - a) as f64).clamp(0.0, 1.0)));
    for v in a + 1..map.views.len() {
        if let Some(pose) = map.views[v].pose {
            map.views[v].pose = Some(pose * share(v).inverse());
        }
    }
    for lm in map.landmarks.iter_mut().filter(|l| l.alive) {
        let first = lm.obs.iter().map(|&(v, _)| v as usize).min().unwrap_or(0);
        lm.xyz = share(first).act(&lm.xyz);
    }
}

/// Keyframe images that cannot serve loop closure.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LoopImagesError {
    /// Not one image per keyframe.
    #[error("{images} keyframe images for {keyframes} keyframes")]
    Count {
        /// Images given.
        images: usize,
        /// Keyframes of the tracks.
        keyframes: usize,
    },
    /// An image of another size than the camera's.
    #[error("keyframe image of frame {frame} is {}x{}, the camera {}x{}", .image.0, .image.1, .camera.0, .camera.1)]
    Size {
        /// Video frame of the keyframe.
        frame: u32,
        /// Image size, pixels.
        image: (usize, usize),
        /// Camera size, pixels.
        camera: (u32, u32),
    },
    /// No image pyramid could be built from a keyframe image.
    #[error("keyframe image of frame {frame}: {source}")]
    Pyramid {
        /// Video frame of the keyframe.
        frame: u32,
        /// Why.
        source: PyramidError,
    },
}

/// Finds loop pairs in the registered views of `map` and links the later views to the earlier
/// landmarks. `images[v]` is the grey image of view `v` (keyframe order). The pair with the
/// most predicted landmarks goes first and its correction is spread along the walk, so that
/// the other pairs' predictions start close.
pub(super) fn close_loops(
    map: &mut Map,
    images: &[GrayImage],
    opts: &LoopOptions,
    threshold_px: f64,
    seed: u64,
) -> Result<LoopReport, LoopImagesError> {
    if images.len() != map.views.len() {
        return Err(LoopImagesError::Count { images: images.len(), keyframes: map.views.len() });
    }
    if let Some((v, img)) = images.iter().enumerate().find(|(_, img)| {
        (img.width() as u32, img.height() as u32) != (map.camera.width(), map.camera.height())
    }) {
        return Err(LoopImagesError::Size {
            frame: map.views[v].frame,
            image: (img.width(), img.height()),
            camera: (map.camera.width(), map.camera.height()),
        });
    }
    let units = ImageUnits::of(&map.camera);
    let ctx = Context { images, opts, units, threshold_px, seed };
    let mut report = LoopReport::default();
    let mut pairs = find_pairs(map, opts);
    pairs.sort_by_key(|(a, b, c)| (std::cmp::Reverse(c.len()), *a, *b));
    let mut spread = false;
    let mut i = 0;
    while i < pairs.len() {
        let (a, b) = (pairs[i].0, pairs[i].1);
        let Some(found) = verify(map, &ctx, a, b, &pairs[i].2)? else {
            i += 1;
            continue;
        };
        for &(landmark, px, bearing) in &found.inliers {
            match link(map, b, landmark, px, bearing, opts.merge_px) {
                Link::Merged => report.merged += 1,
                Link::Added => report.linked += 1,
                Link::Conflict => {}
            }
        }
        report.pairs.push(found.pair);
        if !spread {
            spread_correction(map, a, b, &found.pose);
            spread = true;
            // Predict the remaining pairs again with the corrected poses.
            pairs = find_pairs(map, opts).into_iter().filter(|p| (p.0, p.1) != (a, b)).collect();
            pairs.sort_by_key(|(a, b, c)| (std::cmp::Reverse(c.len()), *a, *b));
            i = 0;
            continue;
        }
        i += 1;
    }
    report.pairs.sort_by_key(|p| (p.later, p.earlier));
    Ok(report)
}

/// How one loop observation was recorded.
enum Link {
    /// The later view's own landmark there was merged into the earlier one.
    Merged,
    /// A new observation of the earlier landmark.
    Added,
    /// Nothing: the two landmarks share a view, or the earlier one is already seen in `b`.
    Conflict,
}

/// Records that view `b` sees `landmark` at `px`: merges the landmark of the view's nearest
/// observation within `merge_px` into it, or links that observation when it has no landmark,
/// or adds a new observation.
fn link(
    map: &mut Map,
    b: usize,
    landmark: u32,
    px: Vector2<f64>,
    bearing: Vector3<f64>,
    merge_px: f64,
) -> Link {
    if map.landmarks[landmark as usize].obs.iter().any(|&(v, _)| v as usize == b) {
        return Link::Conflict;
    }
    let nearest = map.views[b]
        .obs
        .iter()
        .enumerate()
        .map(|(o, ob)| (o, (ob.px - px).norm()))
        .filter(|&(_, d)| d <= merge_px)
        .min_by(|x, y| x.1.total_cmp(&y.1))
        .map(|(o, _)| o as u32);
    match nearest {
        Some(o) => match map.views[b].obs[o as usize].landmark {
            Some(other) => {
                if map.merge_landmarks(landmark, other) {
                    Link::Merged
                } else {
                    Link::Conflict
                }
            }
            None => {
                map.link_observation(landmark, b as u32, o);
                Link::Added
            }
        },
        None => {
            map.add_observation(landmark, b as u32, px, bearing);
            Link::Added
        }
    }
}

//! `augment`, frame by frame: the TV camera localised against the map once (and again whenever
//! tracking fails), then tracked — the map points the last pose sees are followed by
//! forward–backward KLT from the last frame into the new one, and the pose is found again from
//! them by P3P LO-RANSAC, so points on people walking through are rejected and the pose stays in
//! the map frame — and every frame composited with the object and its shadows.

use std::time::Instant;

use markerless_geom::robust::{ransac, AbsolutePoseEstimator, ImageUnits, RansacOptions};
use markerless_geom::{Camera, Se3};
use markerless_image::{Pyramid, RgbImage};
use markerless_render::Object;
use markerless_track::{track_points_fb_predicted, LkParams};
use markerless_video::Frame;
use nalgebra::{Vector2, Vector3};
use serde::Serialize;

use crate::composite::{Composite, CompositeOptions, Compositor};
use crate::error::StudioError;
use crate::localize::{LandmarkIndex, LocalizeOptions};
use crate::map::StudioMap;

/// Settings of the tracking.
#[derive(Clone, Debug, PartialEq)]
pub struct AugmentOptions {
    /// Relocalisation.
    pub localize: LocalizeOptions,
    /// KLT of the map points from frame to frame.
    pub lk: LkParams,
    /// Largest forward–backward disagreement of a tracked point, pixels.
    pub fb_error_px: f32,
    /// Inlier threshold of the tracked pose, pixels.
    pub threshold_px: f64,
    /// Fewest inlier points of a tracked pose; fewer and the frame is relocalised.
    pub min_tracked: usize,
    /// Map points kept this far from the picture's border, pixels.
    pub margin_px: f64,
    /// Most map points followed per frame, spread over a 16 × 9 grid of the picture (those
    /// measured in the last frame first).
    pub max_points: usize,
    /// The compositing.
    pub composite: CompositeOptions,
}

impl Default for AugmentOptions {
    fn default() -> Self {
        Self {
            localize: LocalizeOptions::default(),
            lk: LkParams { window: 15, levels: 4, ..LkParams::default() },
            fb_error_px: 1.0,
            threshold_px: 2.0,
            min_tracked: 40,
            margin_px: 12.0,
            max_points: 1500,
            composite: CompositeOptions::default(),
        }
    }
}

/// One frame done.
pub struct AugmentedFrame {
    /// Index of the frame in the video.
    pub index: usize,
    /// Its time, seconds.
    pub t: f64,
    /// `cam_from_world` in the map frame; `None` for a lost frame (passed through unchanged).
    pub cam_from_world: Option<Se3>,
    /// How the pose was found.
    pub how: PoseSource,
    /// Map points the pose explains.
    pub inliers: usize,
    /// The frame with the object and its shadows, and the mask.
    pub composite: Composite,
    /// Milliseconds spent tracking (or relocalising) this frame.
    pub track_ms: f64,
}

/// Where a frame's pose came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseSource {
    /// Followed from the last frame.
    Tracked,
    /// Found against the landmarks' descriptors.
    Relocalised,
    /// Not found.
    Lost,
}

/// Map points measured in a frame: index into the TV model's points and pixel.
type Measured = Vec<(usize, [f32; 2])>;

/// The TV camera followed through a show: relocalised against the landmarks, then tracked.
pub struct Tracker {
    camera: Camera,
    index: LandmarkIndex,
    points: Vec<Vector3<f64>>,
    options: AugmentOptions,
    /// The last posed frame: its pyramid, pose and the map points measured in it (index,
    /// pixel) — followed from where they were seen, not from where the pose projects them, so
    /// that a pose error does not carry over.
    last: Option<(Pyramid, Se3, Measured)>,
    /// The pyramid of the frame before the last, whose buffers the next frame reuses.
    spare: Option<Pyramid>,
    /// The camera's motion from the frame before the last to the last (`cam_from_cam`;
    /// identity after a relocalisation), predicting the next.
    motion: Se3,
}

/// A frame's pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackedPose {
    /// `cam_from_world` in the map frame; `None` for a lost frame.
    pub cam_from_world: Option<Se3>,
    /// How it was found.
    pub how: PoseSource,
    /// Map points it explains.
    pub inliers: usize,
    /// Milliseconds spent tracking (or relocalising) the frame.
    pub ms: f64,
}

impl Tracker {
    /// Follows frames of the map's TV `camera`.
    pub fn new(map: &StudioMap, camera: Camera, options: AugmentOptions) -> Result<Self, StudioError> {
        options.lk.validate().map_err(|e| StudioError::Options(e.to_string()))?;
        Ok(Self {
            index: LandmarkIndex::new(&map.landmarks),
            points: map.tv.points.iter().map(|p| p.xyz).collect(),
            camera,
            options,
            last: None,
            spare: None,
            motion: Se3::identity(),
        })
    }

    /// The pose of the next frame of the show (frames in order), `index` naming it in errors.
    pub fn push(&mut self, image: &RgbImage, index: usize) -> Result<TrackedPose, StudioError> {
        let (w, h) = image.size();
        if (w, h) != (self.camera.width() as usize, self.camera.height() as usize) {
            return Err(StudioError::Options(format!(
                "frame {index} is {w}x{h} but the map's TV camera is {}x{}; pass the show of the camera that learned this map",
                self.camera.width(),
                self.camera.height()
            )));
        }
        let clock = Instant::now();
        let pyramid = match self.spare.take() {
            Some(mut p) => {
                p.rebuild(|base| image.gray_f32_into(base));
                p
            }
            None => Pyramid::from_base(image.to_gray_f32(), self.options.lk.levels)
                .map_err(|e| StudioError::Options(e.to_string()))?,
        };
        let tracked =
            self.last.as_ref().and_then(|(last, pose, seen)| self.track(last, pose, seen, &pyramid));
        let (pose, how, measured) = match tracked {
            Some((pose, measured)) => (Some(pose), PoseSource::Tracked, measured),
            None => match self.index.localize(&image.to_gray(), &self.camera, &self.options.localize) {
                Ok(found) => (Some(found.cam_from_world), PoseSource::Relocalised, Vec::new()),
                Err(_) => (None, PoseSource::Lost, Vec::new()),
            },
        };
        let inliers = measured.len();
        self.motion = match (how, &self.last, pose) {
            (PoseSource::Tracked, Some((_, before, _)), Some(now)) => now * before.inverse(),
            _ => Se3::identity(),
        };
        let before = std::mem::replace(&mut self.last, pose.map(|p| (pyramid, p, measured)));
        self.spare = before.map(|(p, _, _)| p);
        Ok(TrackedPose { cam_from_world: pose, how, inliers, ms: clock.elapsed().as_secs_f64() * 1e3 })
    }

    /// The pose of the new frame from the map points of the last one, followed by KLT — those
    /// measured there from where they were, the others `pose` sees from their projection, each
    /// searched first where the last motion repeated would move it — and the inliers' pixels in
    /// the new frame; `None` when too few survive.
    fn track(
        &self,
        last: &Pyramid,
        pose: &Se3,
        measured: &[(usize, [f32; 2])],
        next: &Pyramid,
    ) -> Option<(Se3, Measured)> {
        let (w, h) = (self.camera.width() as f64, self.camera.height() as f64);
        let m = self.options.margin_px;
        let inside = |x: f64, y: f64| x >= m && y >= m && x < w - m && y < h - m;
        let mut known = vec![false; self.points.len()];
        let (mut seen, mut at): (Vec<usize>, Vec<[f32; 2]>) = measured.iter().copied().unzip();
        for &i in &seen {
            known[i] = true;
        }
        for (i, p) in self.points.iter().enumerate().filter(|(i, _)| !known[*i]) {
            let Some(px) = self.camera.project(&pose.act(p)) else { continue };
            if inside(px.x, px.y) {
                seen.push(i);
                at.push([px.x as f32, px.y as f32]);
            }
        }
        let (seen, at) = spread(&seen, &at, (w, h), self.options.max_points);
        let predicted = self.motion * *pose;
        let guesses: Vec<[f32; 2]> = seen
            .iter()
            .zip(&at)
            .map(|(&i, a)| {
                let p = &self.points[i];
                match (self.camera.project(&pose.act(p)), self.camera.project(&predicted.act(p))) {
                    (Some(from), Some(to)) => [a[0] + (to.x - from.x) as f32, a[1] + (to.y - from.y) as f32],
                    _ => *a,
                }
            })
            .collect();
        let moved =
            track_points_fb_predicted(last, next, &at, &guesses, &self.options.lk, self.options.fb_error_px);
        let (mut bearings, mut points, mut followed) = (Vec::new(), Vec::new(), Vec::new());
        for (&i, q) in seen.iter().zip(&moved) {
            let Some(q) = q.filter(|q| inside(q[0] as f64, q[1] as f64)) else { continue };
            if let Some(b) = self.camera.unproject(&Vector2::new(q[0] as f64, q[1] as f64)) {
                bearings.push(b);
                points.push(self.points[i]);
                followed.push((i, q));
            }
        }
        if points.len() < self.options.min_tracked {
            return None;
        }
        let estimator = AbsolutePoseEstimator::new(&bearings, &points, ImageUnits::of(&self.camera)).ok()?;
        let options = RansacOptions {
            threshold: self.options.threshold_px,
            min_inliers: self.options.min_tracked,
            min_iterations: 3,
            ..RansacOptions::default()
        };
        let found = ransac(&estimator, &options).ok()?;
        let kept: Measured = found.inliers.iter().map(|&k| followed[k]).collect();
        (kept.len() >= self.options.min_tracked).then_some((found.model, kept))
    }
}

/// The tracker and compositor of one show.
pub struct Augmenter {
    tracker: Tracker,
    compositor: Compositor,
}

impl Augmenter {
    /// Tracks frames of the map's TV `camera` and composites the placed object (`parts`, from
    /// [`crate::composite::load_object`]).
    pub fn new(
        map: &StudioMap,
        camera: Camera,
        parts: &[Object],
        options: AugmentOptions,
    ) -> Result<Self, StudioError> {
        let compositor = Compositor::new(map, parts, &options.composite)?;
        Ok(Self { tracker: Tracker::new(map, camera, options)?, compositor })
    }

    /// Poses and composites the next frame of the show (frames in order).
    pub fn push(&mut self, frame: Frame) -> Result<AugmentedFrame, StudioError> {
        let pose = self.tracker.push(&frame.image, frame.index)?;
        let (w, h) = frame.image.size();
        let composite = match &pose.cam_from_world {
            Some(p) => self.compositor.composite(frame.image, &self.tracker.camera, p),
            None => Composite { image: frame.image, mask: vec![0; w * h], ms: [0.0; 2] },
        };
        Ok(AugmentedFrame {
            index: frame.index,
            t: frame.t,
            cam_from_world: pose.cam_from_world,
            how: pose.how,
            inliers: pose.inliers,
            composite,
            track_ms: pose.ms,
        })
    }
}

/// At most `max` of the points (`ids`, pixels `at` in a `w` × `h` picture), in their order,
/// no more than an equal share in each cell of a 16 × 9 grid.
fn spread(ids: &[usize], at: &[[f32; 2]], (w, h): (f64, f64), max: usize) -> (Vec<usize>, Vec<[f32; 2]>) {
    const CELLS: (usize, usize) = (16, 9);
    if ids.len() <= max {
        return (ids.to_vec(), at.to_vec());
    }
    let share = max.div_ceil(CELLS.0 * CELLS.1);
    let mut count = vec![0usize; CELLS.0 * CELLS.1];
    ids.iter()
        .zip(at)
        .filter(|(_, p)| {
            let cx = ((f64::from(p[0]) / w * CELLS.0 as f64) as usize).min(CELLS.0 - 1);
            let cy = ((f64::from(p[1]) / h * CELLS.1 as f64) as usize).min(CELLS.1 - 1);
            let c = &mut count[cy * CELLS.0 + cx];
            *c += 1;
            *c <= share
        })
        .take(max)
        .map(|(&i, &p)| (i, p))
        .unzip()
}

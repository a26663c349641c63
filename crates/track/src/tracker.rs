//! The KLT front end: frames in one at a time, tracks and keyframes out.
//!
//! Each pushed frame gets one image pyramid, reused as the target of the forward pass from the
//! previous frame and as the template of the next pair. Live tracks are followed with
//! forward–backward pyramidal Lucas–Kanade; on each keyframe every track is then re-aligned by
//! an affine warp of the window it had when it started (see `anchor`), which keeps it on its
//! first point instead of drifting where the image deforms (between keyframes it drifts only
//! over a few frames, and the mapper reads keyframes only). A frame becomes a keyframe when the median
//! displacement of the tracks alive since the last keyframe reaches `min_median_displacement`
//! pixels, or when fewer than `keyframe_survival` of the last keyframe's tracks survive; at each
//! keyframe new Shi–Tomasi corners are detected, limited per grid cell so that cells that lost
//! their tracks are refilled first and coverage stays even. Before that, tracks whose motion
//! since the previous keyframe disagrees with the fundamental matrix of the majority (RANSAC,
//! Sampson distance above `epipolar_threshold`) are ended.

use markerless_image::{
    shi_tomasi_candidates, Corner, GoodFeaturesParams, GrayF32Image, Pyramid, SpacingGrid,
};

use rayon::prelude::*;

use crate::anchor::{Anchor, RefineLimits};
use crate::epipolar::epipolar_inliers;
use crate::keyframe::{KeyframePolicy, KeyframePolicyError};
use crate::lk::{track_points_fb, LkParams, LkParamsError};
use crate::tracks::{Observation, Track, Tracks};

/// Tracker settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerConfig {
    /// Lucas–Kanade window, levels and convergence.
    pub lk: LkParams,
    /// Corner detector; `max_corners` is the total number of live tracks aimed for (1100).
    pub detector: GoodFeaturesParams,
    /// Largest forward–backward round-trip error kept, pixels; default 1.
    pub fb_threshold: f32,
    /// When to start a new keyframe.
    pub keyframes: KeyframePolicy,
    /// Replenishment grid, cells across and down; default 8 × 6.
    pub grid: (usize, usize),
    /// At each keyframe, tracks whose motion since the previous keyframe is farther than this
    /// from one fundamental matrix (Sampson distance, pixels) are ended; `None` keeps all.
    /// Default 1 px.
    pub epipolar_threshold: Option<f32>,
    /// Seed of the fundamental-matrix RANSAC (combined with the frame index).
    pub seed: u64,
    /// On each keyframe, re-align every track's first-frame window to the frame with an affine
    /// warp, gain and bias, and move the track to the aligned centre (tracks whose alignment
    /// fails end). Without it tracks drift by up to pixels where the
    /// image of the surface deforms. Default on.
    pub anchor_refinement: bool,
    /// The image circle of a fisheye lens (pixels): corners start only where their tracking
    /// window lies inside it, and a track that leaves it ends. `None`: the whole frame.
    pub image_circle: Option<ImageCircle>,
}

/// The part of a fisheye frame that holds the picture: a disc, pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageCircle {
    /// Centre column, pixels.
    pub cx: f32,
    /// Centre row, pixels.
    pub cy: f32,
    /// Radius, pixels.
    pub radius: f32,
}

impl ImageCircle {
    /// Whether a square window of half-size `margin` pixels around `p` lies inside the circle.
    pub fn holds(&self, p: [f32; 2], margin: f32) -> bool {
        let reach = self.radius - margin * std::f32::consts::SQRT_2;
        (p[0] - self.cx).hypot(p[1] - self.cy) <= reach
    }
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            lk: LkParams::default(),
            detector: GoodFeaturesParams::default(),
            fb_threshold: 1.0,
            keyframes: KeyframePolicy::default(),
            grid: (8, 6),
            epipolar_threshold: Some(1.0),
            seed: 0,
            anchor_refinement: true,
            image_circle: None,
        }
    }
}

/// Why a frame or configuration was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackError {
    /// The Lucas–Kanade settings are unusable.
    #[error("tracker configuration: {0}")]
    Lk(#[from] LkParamsError),
    /// The keyframe thresholds are unusable.
    #[error("tracker configuration: {0}")]
    Keyframes(#[from] KeyframePolicyError),
    /// Some other setting is unusable.
    #[error("tracker configuration: {0}")]
    Config(String),
    /// The frame has no pixels.
    #[error("frame {frame}: empty image ({width}x{height}); skip the frame or fix the decoder")]
    EmptyFrame {
        /// Frame index.
        frame: usize,
        /// Width given.
        width: usize,
        /// Height given.
        height: usize,
    },
    /// The frame size differs from the first frame's.
    #[error(
        "frame {frame}: size {got:?} differs from the stream's {expected:?}; start a new tracker for a new resolution"
    )]
    SizeChanged {
        /// Frame index.
        frame: usize,
        /// Size of the first frame.
        expected: (usize, usize),
        /// Size of this frame.
        got: (usize, usize),
    },
    /// The frame holds NaN or infinite intensities.
    #[error("frame {frame}: pixel ({x}, {y}) is not a finite intensity")]
    NonFinitePixel {
        /// Frame index.
        frame: usize,
        /// Column of the first bad pixel.
        x: usize,
        /// Row of the first bad pixel.
        y: usize,
    },
    /// The timestamp is not finite or goes backwards.
    #[error("frame {frame}: timestamp {t} s is not finite or is before the previous frame's {previous} s")]
    BadTimestamp {
        /// Frame index.
        frame: usize,
        /// Timestamp given, seconds.
        t: f64,
        /// Previous frame's timestamp, seconds.
        previous: f64,
    },
}

/// What happened on one pushed frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameStats {
    /// Frame index.
    pub frame: usize,
    /// Tracks followed from the previous frame into this one.
    pub tracked: usize,
    /// Tracks lost on this frame.
    pub lost: usize,
    /// Tracks started on this frame.
    pub started: usize,
    /// Tracks ended on this keyframe by the fundamental-matrix check (their observations since
    /// the previous keyframe are removed).
    pub rejected: usize,
    /// Whether this frame is a keyframe.
    pub keyframe: bool,
}

/// A live track: where it is, where it was at the last keyframe, and its first-frame window.
#[derive(Clone, Debug)]
struct Live {
    track: usize,
    pos: [f32; 2],
    at_keyframe: Option<[f32; 2]>,
    anchor: Option<Anchor>,
}

/// Consumes frames one at a time and accumulates [`Tracks`].
pub struct Tracker {
    config: TrackerConfig,
    size: Option<(usize, usize)>,
    previous: Option<Pyramid>,
    live: Vec<Live>,
    at_last_keyframe: usize,
    out: Tracks,
}

impl Tracker {
    /// A tracker with `config`, checked for usable values.
    pub fn new(config: TrackerConfig) -> Result<Self, TrackError> {
        config.lk.validate()?;
        config.detector.validate().map_err(|e| TrackError::Config(e.to_string()))?;
        if config.fb_threshold.is_nan() || config.fb_threshold < 0.0 {
            return Err(TrackError::Config(format!(
                "fb_threshold must be >= 0 pixels, got {}",
                config.fb_threshold
            )));
        }
        config.keyframes.validate()?;
        if let Some(t) = config.epipolar_threshold {
            if !(t.is_finite() && t > 0.0) {
                return Err(TrackError::Config(format!(
                    "epipolar_threshold must be finite and > 0 pixels, got {t}"
                )));
            }
        }
        if let Some(c) = config.image_circle {
            if !(c.cx.is_finite() && c.cy.is_finite() && c.radius.is_finite() && c.radius > 0.0) {
                return Err(TrackError::Config(format!(
                    "image_circle must have a finite centre and a radius > 0 pixels, got {c:?}"
                )));
            }
        }
        if config.grid.0 == 0 || config.grid.1 == 0 {
            return Err(TrackError::Config(format!(
                "grid must have at least 1x1 cells, got {:?}",
                config.grid
            )));
        }
        Ok(Self {
            config,
            size: None,
            previous: None,
            live: Vec::new(),
            at_last_keyframe: 0,
            out: Tracks::default(),
        })
    }

    /// Number of frames pushed so far.
    pub fn frames(&self) -> usize {
        self.out.timestamps.len()
    }

    /// Number of tracks alive after the last pushed frame.
    pub fn alive(&self) -> usize {
        self.live.len()
    }

    /// The live tracks after the last pushed frame: `(id, [x, y] pixels)`.
    pub fn live_points(&self) -> impl Iterator<Item = (u64, [f32; 2])> + '_ {
        self.live.iter().map(|l| (self.out.tracks[l.track].id, l.pos))
    }

    /// Tracks and keyframes so far.
    pub fn tracks(&self) -> &Tracks {
        &self.out
    }

    /// Finishes and returns every track and keyframe.
    pub fn into_tracks(self) -> Tracks {
        self.out
    }

    /// Adds frame `img` (grey intensities, any fixed range) taken at `t` seconds.
    ///
    /// A rejected frame leaves the tracker unchanged, so the caller may skip it and go on.
    pub fn push(&mut self, img: &GrayF32Image, t: f64) -> Result<FrameStats, TrackError> {
        let frame = self.frames();
        self.check_frame(img, t, frame)?;
        let pyramid = Pyramid::build(img, self.config.lk.levels).map_err(|_| TrackError::EmptyFrame {
            frame,
            width: img.width(),
            height: img.height(),
        })?;
        self.size = Some(img.size());
        self.out.width = img.width() as u32;
        self.out.height = img.height() as u32;
        self.out.timestamps.push(t);

        let previous = self.previous.take();
        let (mut tracked, mut lost) = match &previous {
            Some(prev) => self.follow(prev, &pyramid, frame),
            None => (0, 0),
        };
        let displacements: Vec<f32> = self
            .live
            .iter()
            .filter_map(|l| l.at_keyframe.map(|k| (l.pos[0] - k[0]).hypot(l.pos[1] - k[1])))
            .collect();
        let keyframe = previous.is_none()
            || self.config.keyframes.is_keyframe(&displacements, self.at_last_keyframe, img.width());
        let (mut started, mut rejected) = (0, 0);
        if keyframe {
            if self.config.anchor_refinement {
                let ended = self.refine_to_anchors(img);
                (tracked, lost) = (tracked - ended, lost + ended);
            }
            rejected = self.reject_epipolar_outliers(img.size(), frame);
            self.out.keyframes.push(frame as u32);
            started = self.replenish(img, frame);
            for l in &mut self.live {
                l.at_keyframe = Some(l.pos);
            }
            self.at_last_keyframe = self.live.len();
            tracing::debug!(frame, tracked, rejected, started, "keyframe");
        }
        self.previous = Some(pyramid);
        Ok(FrameStats { frame, tracked, lost, started, rejected, keyframe })
    }

    fn check_frame(&self, img: &GrayF32Image, t: f64, frame: usize) -> Result<(), TrackError> {
        let (w, h) = img.size();
        if w == 0 || h == 0 {
            return Err(TrackError::EmptyFrame { frame, width: w, height: h });
        }
        if let Some(expected) = self.size {
            if expected != (w, h) {
                return Err(TrackError::SizeChanged { frame, expected, got: (w, h) });
            }
        }
        if let Some(i) = img.as_slice().iter().position(|v| !v.is_finite()) {
            return Err(TrackError::NonFinitePixel { frame, x: i % w, y: i / w });
        }
        let previous = self.out.timestamps.last().copied().unwrap_or(f64::NEG_INFINITY);
        if !t.is_finite() || t < previous {
            return Err(TrackError::BadTimestamp { frame, t, previous });
        }
        Ok(())
    }

    /// Tracks the live points into `next`; returns (followed, lost).
    fn follow(&mut self, prev: &Pyramid, next: &Pyramid, frame: usize) -> (usize, usize) {
        let points: Vec<[f32; 2]> = self.live.iter().map(|l| l.pos).collect();
        let mut moved = track_points_fb(prev, next, &points, None, &self.config.lk, self.config.fb_threshold);
        if let Some(circle) = self.config.image_circle {
            let margin = (self.config.lk.window / 2) as f32;
            moved.iter_mut().filter(|q| q.is_some_and(|q| !circle.holds(q, margin))).for_each(|q| *q = None);
        }
        let before = self.live.len();
        let mut kept = Vec::with_capacity(before);
        for (l, q) in std::mem::take(&mut self.live).into_iter().zip(moved) {
            if let Some(q) = q {
                self.out.tracks[l.track].observations.push(Observation {
                    frame: frame as u32,
                    x: q[0],
                    y: q[1],
                });
                kept.push(Live { pos: q, ..l });
            }
        }
        self.live = kept;
        (self.live.len(), before - self.live.len())
    }

    /// Re-aligns every live track's first window to `img` (a keyframe) and moves the track and
    /// its observation on this frame to the aligned centre; tracks whose alignment fails end,
    /// without their observations since the previous keyframe. Returns how many ended.
    fn refine_to_anchors(&mut self, img: &GrayF32Image) -> usize {
        // The refinement may move a point as far as the forward–backward check tolerates.
        let limits = RefineLimits {
            max_iterations: self.config.lk.max_iterations,
            epsilon: self.config.lk.epsilon,
            max_shift: self.config.fb_threshold,
            max_residual: self.config.lk.max_residual,
        };
        let refined: Vec<Option<[f32; 2]>> = self
            .live
            .par_iter_mut()
            .map_init(Vec::new, |cur, l| match l.anchor.as_mut() {
                Some(anchor) => anchor.refine(img, l.pos, &limits, cur),
                None => Some(l.pos),
            })
            .collect();
        let before = self.live.len();
        let mut kept = Vec::with_capacity(before);
        for (l, q) in std::mem::take(&mut self.live).into_iter().zip(refined) {
            let observations = &mut self.out.tracks[l.track].observations;
            match q {
                Some(q) => {
                    let last = observations.last_mut().expect("followed into this frame");
                    (last.x, last.y) = (q[0], q[1]);
                    kept.push(Live { pos: q, ..l });
                }
                None => {
                    let since = self.out.keyframes.last().copied().unwrap_or(0);
                    observations.retain(|o| o.frame <= since);
                }
            }
        }
        self.live = kept;
        before - self.live.len()
    }

    /// Ends the live tracks whose motion since the last keyframe disagrees with the fundamental
    /// matrix of the majority, dropping their observations after that keyframe; returns how many.
    fn reject_epipolar_outliers(&mut self, size: (usize, usize), frame: usize) -> usize {
        let (Some(threshold), Some(&last_kf)) = (self.config.epipolar_threshold, self.out.keyframes.last())
        else {
            return 0;
        };
        let idx: Vec<usize> = (0..self.live.len()).filter(|&i| self.live[i].at_keyframe.is_some()).collect();
        let x1: Vec<[f32; 2]> = idx.iter().filter_map(|&i| self.live[i].at_keyframe).collect();
        let x2: Vec<[f32; 2]> = idx.iter().map(|&i| self.live[i].pos).collect();
        let seed = self.config.seed ^ (frame as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        let Some(keep) = epipolar_inliers(&x1, &x2, size, threshold, seed) else {
            return 0;
        };
        let mut drop = vec![false; self.live.len()];
        for (&i, &k) in idx.iter().zip(&keep) {
            drop[i] = !k;
        }
        for (l, &d) in self.live.iter().zip(&drop) {
            if d {
                self.out.tracks[l.track].observations.retain(|o| o.frame <= last_kf);
            }
        }
        let before = self.live.len();
        let mut flags = drop.iter();
        self.live.retain(|_| !flags.next().copied().unwrap_or(false));
        before - self.live.len()
    }

    /// Starts new tracks at Shi–Tomasi corners, never within `min_distance` of another track:
    /// first at most `max_corners / cells` per grid cell counting the live tracks already there
    /// (so cells that lost tracks are refilled first), then, while below `max_corners`, anywhere.
    fn replenish(&mut self, img: &GrayF32Image, frame: usize) -> usize {
        let d = self.config.detector;
        if self.live.len() >= d.max_corners {
            return 0;
        }
        let candidates = shi_tomasi_candidates(img, d.quality_level, d.block_size, None)
            .expect("detector parameters validated in Tracker::new");
        let (w, h) = img.size();
        // Corners whose tracking window would touch the border are lost at once: skip them.
        let margin = (self.config.lk.window / 2 + 2) as f32;
        let circle = self.config.image_circle;
        let trackable = |c: &&Corner| {
            c.x >= margin
                && c.y >= margin
                && c.x <= w as f32 - 1.0 - margin
                && c.y <= h as f32 - 1.0 - margin
                && circle.is_none_or(|circle| circle.holds([c.x, c.y], margin))
        };
        let (cols, rows) = self.config.grid;
        let cell_of = |p: [f32; 2]| {
            let cx = ((p[0] / w as f32 * cols as f32) as usize).min(cols - 1);
            let cy = ((p[1] / h as f32 * rows as f32) as usize).min(rows - 1);
            cy * cols + cx
        };
        let mut per_cell = vec![0usize; cols * rows];
        let mut spacing = SpacingGrid::new(w, h, d.min_distance);
        for l in &self.live {
            per_cell[cell_of(l.pos)] += 1;
            spacing.insert(l.pos);
        }
        let before = self.live.len();
        for quota in [d.max_corners.div_ceil(cols * rows), usize::MAX] {
            for c in candidates.iter().filter(trackable) {
                if self.live.len() >= d.max_corners {
                    break;
                }
                let p = [c.x, c.y];
                let cell = cell_of(p);
                if per_cell[cell] >= quota || !spacing.is_free(p) {
                    continue;
                }
                let anchor = if self.config.anchor_refinement {
                    match Anchor::new(img, p, self.config.lk.window) {
                        Some(a) => Some(a),
                        None => continue,
                    }
                } else {
                    None
                };
                per_cell[cell] += 1;
                spacing.insert(p);
                let id = self.out.tracks.len() as u64;
                let first = Observation { frame: frame as u32, x: p[0], y: p[1] };
                self.out.tracks.push(Track { id, observations: vec![first] });
                self.live.push(Live { track: self.out.tracks.len() - 1, pos: p, at_keyframe: None, anchor });
            }
        }
        self.live.len() - before
    }
}

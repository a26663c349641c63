//! Relocalisation of a TV frame against the map.
//!
//! ORB features of the frame are matched to the landmarks' descriptors (the landmark of the
//! nearest descriptor, Lowe's ratio against the next landmark's), and P3P LO-RANSAC turns those
//! matches into pose hypotheses under several seeds. Periodic texture (a checked cloth, floor
//! tiles) fails the ratio test, so the few distinctive matches left may agree with a whole valley
//! of poses; each hypothesis is therefore judged by how many landmarks it projects onto a
//! feature of a like descriptor (within a few pixels, no ratio test: the position tells the
//! look-alikes apart), and the best one is refitted on those projection matches.

use markerless_features::{hamming, orb, BinaryDescriptor, OrbFeatures, OrbParams};
use markerless_geom::robust::{ransac, AbsolutePoseEstimator, ImageUnits, RansacOptions};
use markerless_geom::{Camera, Se3};
use markerless_image::GrayImage;
use nalgebra::{Vector2, Vector3};
use rayon::prelude::*;
use serde::Serialize;

use crate::error::StudioError;
use crate::map::Landmark;

/// Settings of [`LandmarkIndex::localize`].
#[derive(Clone, Debug, PartialEq)]
pub struct LocalizeOptions {
    /// ORB features of the frame.
    pub orb: OrbParams,
    /// A descriptor match must be below this share of the next landmark's distance.
    pub ratio: f32,
    /// Largest Hamming distance of a match, bits of 256.
    pub max_distance: u32,
    /// Inlier threshold of the pose, pixels.
    pub threshold_px: f64,
    /// Pose hypotheses (RANSAC runs with seeds `seed..seed + hypotheses`).
    pub hypotheses: u64,
    /// A landmark counts for a hypothesis when it projects this close to a like feature, pixels.
    pub projection_radius_px: f64,
    /// Fewest inliers of a pose hypothesis.
    pub min_inliers: usize,
    /// Fewest landmarks the final pose must explain: fewer leave it ill-determined (the map
    /// holds too little of what the frame sees), and the frame is reported lost.
    pub min_support: usize,
    /// First seed of the RANSAC runs.
    pub seed: u64,
}

impl Default for LocalizeOptions {
    fn default() -> Self {
        Self {
            orb: OrbParams { max_features: 2000, ..OrbParams::default() },
            ratio: 0.8,
            max_distance: 64,
            threshold_px: 3.0,
            hypotheses: 8,
            projection_radius_px: 4.0,
            min_inliers: 30,
            min_support: 100,
            seed: 0,
        }
    }
}

/// A frame's pose found against the map.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Localized {
    /// `cam_from_world`, map frame.
    #[serde(skip)]
    pub cam_from_world: Se3,
    /// ORB features of the frame.
    pub features: usize,
    /// Landmarks matched by projection from the chosen hypothesis.
    pub matches: usize,
    /// Of those, the ones the final pose explains within the threshold.
    pub inliers: usize,
}

/// The map's landmark descriptors in one flat list, for matching frames against.
pub struct LandmarkIndex {
    descriptors: Vec<BinaryDescriptor>,
    /// Landmark of each descriptor.
    owner: Vec<u32>,
    /// Descriptors of landmark `l`: `descriptors[start[l]..start[l + 1]]`.
    start: Vec<usize>,
    points: Vec<Vector3<f64>>,
}

impl LandmarkIndex {
    /// Indexes `landmarks` (map frame).
    pub fn new(landmarks: &[Landmark]) -> Self {
        let (mut descriptors, mut owner, mut start) = (Vec::new(), Vec::new(), vec![0]);
        for (i, l) in landmarks.iter().enumerate() {
            descriptors.extend_from_slice(&l.descriptors);
            owner.extend(std::iter::repeat_n(i as u32, l.descriptors.len()));
            start.push(descriptors.len());
        }
        Self { descriptors, owner, start, points: landmarks.iter().map(|l| Vector3::from(l.xyz)).collect() }
    }

    /// The pose of `frame` (taken by `camera`, the TV camera of the map) against the landmarks;
    /// an error says what was missing.
    pub fn localize(
        &self,
        frame: &GrayImage,
        camera: &Camera,
        options: &LocalizeOptions,
    ) -> Result<Localized, StudioError> {
        let lost = |reason: String| StudioError::Lost(reason);
        let features = orb(&frame.to_f32(), &options.orb).map_err(|e| lost(format!("ORB features: {e}")))?;
        let distinctive: Vec<(usize, u32)> = features
            .descriptors
            .par_iter()
            .enumerate()
            .filter_map(|(q, d)| self.nearest_landmark(d, options).map(|l| (q, l)))
            .collect();
        if distinctive.len() < options.min_inliers {
            return Err(lost(format!(
                "{} of {} ORB features match a map landmark clearly, {} needed",
                distinctive.len(),
                features.descriptors.len(),
                options.min_inliers
            )));
        }
        let grid = FeatureGrid::new(&features, camera, options.projection_radius_px);
        let best = (options.seed..options.seed + options.hypotheses.max(1))
            .into_par_iter()
            .filter_map(|seed| self.pose(&features, &distinctive, camera, options, seed).ok())
            .map(|(pose, _)| {
                let by_projection = self.by_projection(&features, &grid, &pose, camera, options);
                (by_projection.len(), pose, by_projection)
            })
            .max_by_key(|(count, _, _)| *count);
        let Some((_, _, by_projection)) = best else {
            return Err(lost(format!(
                "no pose explains {} of the {} clear matches",
                options.min_inliers,
                distinctive.len()
            )));
        };
        let (pose, inliers) = self.pose(&features, &by_projection, camera, options, options.seed)?;
        if inliers < options.min_support {
            return Err(lost(format!(
                "the best pose explains {inliers} landmarks, {} needed: the map holds too little of this view",
                options.min_support
            )));
        }
        Ok(Localized {
            cam_from_world: pose,
            features: features.descriptors.len(),
            matches: by_projection.len(),
            inliers,
        })
    }

    /// P3P LO-RANSAC on `(feature, landmark)` matches: the pose and its inlier count.
    fn pose(
        &self,
        features: &OrbFeatures,
        matched: &[(usize, u32)],
        camera: &Camera,
        options: &LocalizeOptions,
        seed: u64,
    ) -> Result<(Se3, usize), StudioError> {
        let lost = |reason: String| StudioError::Lost(reason);
        let (mut bearings, mut points) = (Vec::new(), Vec::new());
        for &(q, l) in matched {
            let k = &features.keypoints[q];
            if let Some(b) = camera.unproject(&Vector2::new(k.x as f64, k.y as f64)) {
                bearings.push(b);
                points.push(self.points[l as usize]);
            }
        }
        if points.len() < options.min_inliers {
            return Err(lost(format!("{} matches, {} needed", points.len(), options.min_inliers)));
        }
        let estimator = AbsolutePoseEstimator::new(&bearings, &points, ImageUnits::of(camera))
            .map_err(|e| lost(e.to_string()))?;
        let ransac_options = RansacOptions {
            threshold: options.threshold_px,
            min_inliers: options.min_inliers,
            seed,
            ..RansacOptions::default()
        };
        let found = ransac(&estimator, &ransac_options).map_err(|e| lost(format!("no pose: {e}")))?;
        if found.inliers.len() < options.min_inliers {
            return Err(lost(format!(
                "the best pose explains {} of {} matches, {} needed",
                found.inliers.len(),
                points.len(),
                options.min_inliers
            )));
        }
        Ok((found.model, found.inliers.len()))
    }

    /// The landmark whose closest descriptor is nearest to `d`, when it passes the ratio test
    /// against the next landmark and the distance limit.
    fn nearest_landmark(&self, d: &BinaryDescriptor, options: &LocalizeOptions) -> Option<u32> {
        let (mut best, mut second, mut owner) = (u32::MAX, u32::MAX, u32::MAX);
        for (t, &o) in self.descriptors.iter().zip(&self.owner) {
            let h = hamming(d, t);
            if h < best {
                if o != owner {
                    second = best;
                }
                (best, owner) = (h, o);
            } else if h < second && o != owner {
                second = h;
            }
        }
        (best <= options.max_distance && (best as f32) < options.ratio * second as f32).then_some(owner)
    }

    /// Every landmark `cam_from_world` sees inside the picture matched to the feature within
    /// the projection radius whose descriptor is nearest to one of the landmark's (within the
    /// distance limit); each feature keeps its nearest landmark.
    fn by_projection(
        &self,
        features: &OrbFeatures,
        grid: &FeatureGrid,
        cam_from_world: &Se3,
        camera: &Camera,
        options: &LocalizeOptions,
    ) -> Vec<(usize, u32)> {
        let mut nearest: Vec<Option<(u32, u32)>> = vec![None; features.keypoints.len()];
        for (l, p) in self.points.iter().enumerate() {
            let Some(px) = camera.project(&cam_from_world.act(p)).filter(|px| camera.contains(px)) else {
                continue;
            };
            let own = &self.descriptors[self.start[l]..self.start[l + 1]];
            let found = grid
                .near(&px, options.projection_radius_px)
                .map(|f| {
                    (own.iter().map(|t| hamming(&features.descriptors[f], t)).min().unwrap_or(u32::MAX), f)
                })
                .min();
            if let Some((d, f)) = found.filter(|(d, _)| *d <= options.max_distance) {
                if nearest[f].is_none_or(|(_, best)| d < best) {
                    nearest[f] = Some((l as u32, d));
                }
            }
        }
        nearest.iter().enumerate().filter_map(|(f, m)| m.map(|(l, _)| (f, l))).collect()
    }
}

/// The features bucketed by position, for finding those near a pixel.
struct FeatureGrid<'a> {
    features: &'a OrbFeatures,
    cell: f64,
    columns: usize,
    rows: usize,
    cells: Vec<Vec<usize>>,
}

impl<'a> FeatureGrid<'a> {
    fn new(features: &'a OrbFeatures, camera: &Camera, cell: f64) -> Self {
        let cell = cell.max(1.0);
        let columns = (camera.width() as f64 / cell).ceil() as usize + 1;
        let rows = (camera.height() as f64 / cell).ceil() as usize + 1;
        let mut cells = vec![Vec::new(); columns * rows];
        for (i, k) in features.keypoints.iter().enumerate() {
            let (c, r) = ((k.x.max(0.0) as f64 / cell) as usize, (k.y.max(0.0) as f64 / cell) as usize);
            if c < columns && r < rows {
                cells[r * columns + c].push(i);
            }
        }
        Self { features, cell, columns, rows, cells }
    }

    /// Features within `radius` (at most the cell size) of `px`.
    fn near<'b>(&'b self, px: &'b Vector2<f64>, radius: f64) -> impl Iterator<Item = usize> + 'b {
        let (c0, r0) = ((px.x.max(0.0) / self.cell) as usize, (px.y.max(0.0) / self.cell) as usize);
        let rows = r0.saturating_sub(1)..=(r0 + 1).min(self.rows - 1);
        rows.flat_map(move |r| {
            (c0.saturating_sub(1)..=(c0 + 1).min(self.columns - 1))
                .flat_map(move |c| self.cells[r * self.columns + c].iter().copied())
        })
        .filter(move |&f| {
            let k = &self.features.keypoints[f];
            (k.x as f64 - px.x).hypot(k.y as f64 - px.y) <= radius
        })
    }
}

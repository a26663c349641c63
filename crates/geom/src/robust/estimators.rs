//! [`Estimator`] implementations for the solvers of this crate.

use super::{Background, Estimator};
use crate::absolute_pose::{p3p, ray_residual, refine_pose, refine_pose_with_rays, Ray};
use crate::bearing::{tangent_basis, tangent_residual};
use crate::camera::Camera;
use crate::error::{check_finite, check_pairs};
use crate::lie::{hat, Se3};
use crate::plane::Plane;
use crate::triangulate::{triangulate_midpoint, triangulate_multiview, triangulation_angle};
use crate::two_view::{
    for_each_pose_5point, fundamental_7point, fundamental_8point, homography_dlt, homography_transfer_error,
    refine_relative_pose, refine_relative_pose_truncated, sampson_error,
};
use crate::GeomError;
use nalgebra::{Matrix3, Point3, Vector2, Vector3};

/// Image geometry that converts residuals to pixels and sizes the a contrario background.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageUnits {
    /// Focal length in pixels: bearing residuals (radians on the tangent plane) are multiplied by
    /// it, so thresholds are in pixels. Use 1 for radians.
    pub focal_px: f64,
    /// Image width in pixels (for AC-RANSAC).
    pub width_px: f64,
    /// Image height in pixels (for AC-RANSAC).
    pub height_px: f64,
}

impl ImageUnits {
    /// The units of `camera`'s pictures: its mean focal length and its size.
    pub fn of(camera: &Camera) -> Self {
        let (fx, fy) = camera.focal();
        Self { focal_px: 0.5 * (fx + fy), width_px: camera.width() as f64, height_px: camera.height() as f64 }
    }

    fn area(&self) -> f64 {
        self.width_px * self.height_px
    }

    /// Background for point-to-point residuals: `P(e) = π e² / area`.
    fn point_background(&self, models_per_sample: usize) -> Background {
        Background {
            log10_alpha0: (std::f64::consts::PI / self.area()).log10(),
            exponent: 1.0,
            models_per_sample,
        }
    }

    /// Background for point-to-line residuals: `P(e) = 2 e · diagonal / area`.
    fn line_background(&self, models_per_sample: usize) -> Background {
        let diagonal = self.width_px.hypot(self.height_px);
        Background { log10_alpha0: (2.0 * diagonal / self.area()).log10(), exponent: 0.5, models_per_sample }
    }

    fn check(&self, method: &'static str) -> Result<(), GeomError> {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if ok(self.focal_px) && ok(self.width_px) && ok(self.height_px) {
            Ok(())
        } else {
            Err(GeomError::InvalidParameter {
                method,
                name: "units",
                requirement: "focal, width and height positive",
            })
        }
    }
}

fn subset<T: Copy>(data: &[T], idx: &[usize]) -> Vec<T> {
    idx.iter().map(|&i| data[i]).collect()
}

/// Absolute pose (`cam_from_world`) from bearings and world points: P3P samples, tangent-plane
/// residuals in pixels, LM refit; optionally also held by rays of other posed cameras.
pub struct AbsolutePoseEstimator<'a> {
    points: &'a [Vector3<f64>],
    bearings: Vec<Vector3<f64>>,
    frames: Vec<(Vector3<f64>, Vector3<f64>)>,
    ray_bearings: Vec<Vector3<f64>>,
    rays: &'a [Ray],
    units: ImageUnits,
}

impl<'a> AbsolutePoseEstimator<'a> {
    /// Wraps paired `bearings` (camera frame) and world `points`.
    pub fn new(
        bearings: &[Vector3<f64>],
        points: &'a [Vector3<f64>],
        units: ImageUnits,
    ) -> Result<Self, GeomError> {
        const METHOD: &str = "AbsolutePoseEstimator";
        check_pairs(METHOD, bearings.len(), points.len(), 3)?;
        check_finite(METHOD, bearings.iter().chain(points))?;
        units.check(METHOD)?;
        let bearings: Vec<_> = bearings.iter().map(|b| b.normalize()).collect();
        let frames = bearings.iter().map(tangent_basis).collect();
        Ok(Self { points, bearings, frames, ray_bearings: Vec::new(), rays: &[], units })
    }

    /// Adds `rays` of other posed cameras (world frame) that this view's `ray_bearings` should
    /// meet (a track's observations in registered views, judged by [`ray_residual`] in pixels):
    /// they score and refit poses, while samples stay on the points. The data are the points,
    /// then the rays.
    pub fn with_rays(self, ray_bearings: &[Vector3<f64>], rays: &'a [Ray]) -> Result<Self, GeomError> {
        const METHOD: &str = "AbsolutePoseEstimator::with_rays";
        check_pairs(METHOD, ray_bearings.len(), rays.len(), 0)?;
        let ends = rays.iter().flat_map(|r| [&r.origin, &r.direction]);
        check_finite(METHOD, ray_bearings.iter().chain(ends))?;
        let ray_bearings = ray_bearings.iter().map(|b| b.normalize()).collect();
        Ok(Self { ray_bearings, rays, ..self })
    }

    /// LM refit on the `inliers` minimizing `Σ min(r², τ²)` (`tau`: radians) when there are rays.
    fn refit(&self, model: &Se3, inliers: &[usize], tau: f64) -> Option<Se3> {
        let n = self.points.len();
        let (on_points, on_rays): (Vec<usize>, Vec<usize>) = inliers.iter().partition(|&&i| i < n);
        if self.rays.is_empty() {
            return refine_pose(
                model,
                &subset(&self.bearings, &on_points),
                &subset(self.points, &on_points),
                10,
            )
            .ok();
        }
        let rays: Vec<usize> = on_rays.iter().map(|i| i - n).collect();
        refine_pose_with_rays(
            model,
            &subset(&self.bearings, &on_points),
            &subset(self.points, &on_points),
            &subset(&self.ray_bearings, &rays),
            &subset(self.rays, &rays),
            tau,
            20,
        )
        .ok()
    }
}

impl Estimator for AbsolutePoseEstimator<'_> {
    type Model = Se3;

    fn sample_size(&self) -> usize {
        3
    }

    fn num_data(&self) -> usize {
        self.points.len() + self.rays.len()
    }

    fn sample_pool(&self) -> usize {
        self.points.len()
    }

    fn solve_minimal(&self, sample: &[usize], models: &mut Vec<Se3>) {
        let b = [self.bearings[sample[0]], self.bearings[sample[1]], self.bearings[sample[2]]];
        let x = [self.points[sample[0]], self.points[sample[1]], self.points[sample[2]]];
        if let Ok(poses) = p3p(&b, &x) {
            models.extend(poses);
        }
    }

    fn residual(&self, model: &Se3, i: usize) -> f64 {
        let f2 = self.units.focal_px * self.units.focal_px;
        let Some(j) = i.checked_sub(self.points.len()) else {
            let (e1, e2) = &self.frames[i];
            return tangent_residual(&model.act(&self.points[i]), &self.bearings[i], e1, e2)
                .map_or(f64::INFINITY, |(r, _)| r.norm_squared() * f2);
        };
        ray_residual(model, &self.ray_bearings[j], &self.rays[j]).map_or(f64::INFINITY, |r| r * r * f2)
    }

    fn refine(&self, model: &Se3, inliers: &[usize]) -> Option<Se3> {
        self.refit(model, inliers, f64::INFINITY)
    }

    fn refine_truncated(&self, model: &Se3, candidates: &[usize], th2: f64) -> Option<Se3> {
        if self.rays.is_empty() {
            let inliers: Vec<usize> = candidates
                .iter()
                .copied()
                .filter(|&i| self.residual_within(model, i, th2).is_some())
                .collect();
            return self.refine(model, &inliers);
        }
        self.refit(model, candidates, th2.sqrt() / self.units.focal_px)
    }

    fn background(&self) -> Option<Background> {
        Some(self.units.point_background(4))
    }
}

/// A world point from its bearings in posed views (`cam_from_world`): two-view midpoint samples
/// whose rays meet at least `min_angle_rad` apart, tangent-plane residuals in pixels (infinite
/// behind a view), multi-view refit. Several bearings may come from one view.
pub struct TriangulationEstimator<'a> {
    poses: &'a [Se3],
    bearings: Vec<Vector3<f64>>,
    frames: Vec<(Vector3<f64>, Vector3<f64>)>,
    units: ImageUnits,
    min_angle_rad: f64,
}

impl<'a> TriangulationEstimator<'a> {
    /// Wraps paired `poses` and `bearings` (camera frame, non-zero); samples whose rays meet at
    /// less than `min_angle_rad` (≥ 0) give no point.
    pub fn new(
        poses: &'a [Se3],
        bearings: &[Vector3<f64>],
        units: ImageUnits,
        min_angle_rad: f64,
    ) -> Result<Self, GeomError> {
        const METHOD: &str = "TriangulationEstimator";
        check_pairs(METHOD, poses.len(), bearings.len(), 2)?;
        check_finite(METHOD, bearings.iter().chain(poses.iter().map(|p| &p.translation)))?;
        units.check(METHOD)?;
        if bearings.iter().any(|b| b.norm() == 0.0) {
            return Err(GeomError::Degenerate { method: METHOD, reason: "zero-length bearing" });
        }
        if !(min_angle_rad >= 0.0 && min_angle_rad.is_finite()) {
            return Err(GeomError::InvalidParameter {
                method: METHOD,
                name: "min_angle_rad",
                requirement: "finite and >= 0",
            });
        }
        let bearings: Vec<_> = bearings.iter().map(|b| b.normalize()).collect();
        let frames = bearings.iter().map(tangent_basis).collect();
        Ok(Self { poses, bearings, frames, units, min_angle_rad })
    }
}

impl Estimator for TriangulationEstimator<'_> {
    type Model = Vector3<f64>;

    fn sample_size(&self) -> usize {
        2
    }

    fn num_data(&self) -> usize {
        self.poses.len()
    }

    fn solve_minimal(&self, sample: &[usize], models: &mut Vec<Vector3<f64>>) {
        let [(p1, b1), (p2, b2)] = [sample[0], sample[1]].map(|i| (&self.poses[i], &self.bearings[i]));
        if let Ok(x) = triangulate_midpoint(p1, b1, p2, b2) {
            if triangulation_angle(p1, p2, &x) >= self.min_angle_rad {
                models.push(x);
            }
        }
    }

    fn residual(&self, model: &Vector3<f64>, i: usize) -> f64 {
        let (e1, e2) = &self.frames[i];
        tangent_residual(&self.poses[i].act(model), &self.bearings[i], e1, e2)
            .map_or(f64::INFINITY, |(r, _)| r.norm_squared() * self.units.focal_px * self.units.focal_px)
    }

    fn refine(&self, _model: &Vector3<f64>, inliers: &[usize]) -> Option<Vector3<f64>> {
        triangulate_multiview(&subset(self.poses, inliers), &subset(&self.bearings, inliers)).ok()
    }

    fn background(&self) -> Option<Background> {
        Some(self.units.point_background(1))
    }
}

/// A relative pose `cam2_from_cam1` (unit translation) with its essential matrix `[t]× R`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EssentialPose {
    /// Relative pose.
    pub pose: Se3,
    /// `R` of the pose as a matrix.
    pub rotation: Matrix3<f64>,
    /// `E = [t]× R`.
    pub essential: Matrix3<f64>,
}

impl From<Se3> for EssentialPose {
    fn from(pose: Se3) -> Self {
        let rotation = pose.rotation.to_rotation_matrix().into_inner();
        Self { pose, rotation, essential: hat(&pose.translation) * rotation }
    }
}

/// Whether the unit bearing pair triangulates in front of both cameras of `model`: the
/// least-squares depths of `d1 u + t = d2 b2` (`u = R b1`) share the positive denominator
/// `1 − (u·b2)²`, so their numerators decide; parallel rays are not in front.
fn in_front(model: &EssentialPose, b1: &Vector3<f64>, b2: &Vector3<f64>) -> bool {
    let (u, t) = (model.rotation * b1, &model.pose.translation);
    let (ub, ut, bt) = (u.dot(b2), u.dot(t), b2.dot(t));
    1.0 - ub * ub > 1e-14 && ub * bt - ut > 0.0 && bt - ub * ut > 0.0
}

/// Relative pose from bearing pairs: 5-point samples, spherical Sampson residuals in pixels
/// (optionally infinite behind either camera), LM refit.
pub struct RelativePoseEstimator {
    b1: Vec<Vector3<f64>>,
    b2: Vec<Vector3<f64>>,
    units: ImageUnits,
    cheirality: bool,
}

impl RelativePoseEstimator {
    /// Wraps paired bearings of camera 1 and camera 2.
    pub fn new(b1: &[Vector3<f64>], b2: &[Vector3<f64>], units: ImageUnits) -> Result<Self, GeomError> {
        const METHOD: &str = "RelativePoseEstimator";
        check_pairs(METHOD, b1.len(), b2.len(), 5)?;
        check_finite(METHOD, b1.iter().chain(b2))?;
        units.check(METHOD)?;
        let unit = |v: &[Vector3<f64>]| v.iter().map(|b| b.normalize()).collect();
        Ok(Self { b1: unit(b1), b2: unit(b2), units, cheirality: false })
    }

    /// Squared spherical Sampson error ([`crate::two_view::spherical_sampson`]) of pair `i`, in
    /// pixels².
    fn sampson_px2(&self, model: &EssentialPose, i: usize) -> f64 {
        let (b1, b2) = (&self.b1[i], &self.b2[i]);
        let (n2, n1) = (model.essential * b1, model.essential.tr_mul(b2));
        let c = b2.dot(&n2);
        // Unit bearings: b1·n1 = b2·n2 = c, so the tangent-plane parts have |nᵢ|² − c².
        let d2 = n1.norm_squared() + n2.norm_squared() - 2.0 * c * c;
        if d2 <= 0.0 {
            return if c == 0.0 { 0.0 } else { f64::INFINITY };
        }
        c * c / d2 * (self.units.focal_px * self.units.focal_px)
    }

    /// Makes the residual of a pair that triangulates behind either camera infinite, so such
    /// a pair is never an inlier of a pose (an essential matrix alone, as in two-view
    /// verification, does not fix that side).
    pub fn with_cheirality(mut self) -> Self {
        self.cheirality = true;
        self
    }
}

impl Estimator for RelativePoseEstimator {
    type Model = EssentialPose;

    fn sample_size(&self) -> usize {
        5
    }

    fn num_data(&self) -> usize {
        self.b1.len()
    }

    fn solve_minimal(&self, sample: &[usize], models: &mut Vec<EssentialPose>) {
        let b1 = std::array::from_fn(|k| self.b1[sample[k]]);
        let b2 = std::array::from_fn(|k| self.b2[sample[k]]);
        // Degenerate samples give no models.
        let _ = for_each_pose_5point(&b1, &b2, |pose| models.push(EssentialPose::from(pose)));
    }

    fn residual(&self, model: &EssentialPose, i: usize) -> f64 {
        if self.cheirality && !in_front(model, &self.b1[i], &self.b2[i]) {
            return f64::INFINITY;
        }
        self.sampson_px2(model, i)
    }

    fn residual_within(&self, model: &EssentialPose, i: usize, th2: f64) -> Option<f64> {
        let r = self.sampson_px2(model, i);
        (r <= th2 && (!self.cheirality || in_front(model, &self.b1[i], &self.b2[i]))).then_some(r)
    }

    fn refine(&self, model: &EssentialPose, inliers: &[usize]) -> Option<EssentialPose> {
        refine_relative_pose(&model.pose, &subset(&self.b1, inliers), &subset(&self.b2, inliers), 10)
            .ok()
            .map(EssentialPose::from)
    }

    fn refine_truncated(
        &self,
        model: &EssentialPose,
        candidates: &[usize],
        th2: f64,
    ) -> Option<EssentialPose> {
        let threshold = th2.sqrt() / self.units.focal_px;
        let (b1, b2) = (subset(&self.b1, candidates), subset(&self.b2, candidates));
        refine_relative_pose_truncated(&model.pose, &b1, &b2, threshold, 25).ok().map(EssentialPose::from)
    }

    fn background(&self) -> Option<Background> {
        Some(self.units.line_background(10))
    }
}

/// Fundamental matrix from pixel pairs: 7-point samples, Sampson residuals (px²), 8-point refit.
pub struct FundamentalEstimator<'a> {
    x1: &'a [Vector2<f64>],
    x2: &'a [Vector2<f64>],
    units: ImageUnits,
}

impl<'a> FundamentalEstimator<'a> {
    /// Wraps paired pixels of image 1 and image 2 (`units.focal_px` is unused).
    pub fn new(x1: &'a [Vector2<f64>], x2: &'a [Vector2<f64>], units: ImageUnits) -> Result<Self, GeomError> {
        const METHOD: &str = "FundamentalEstimator";
        check_pairs(METHOD, x1.len(), x2.len(), 7)?;
        check_finite(METHOD, x1.iter().chain(x2))?;
        units.check(METHOD)?;
        Ok(Self { x1, x2, units })
    }
}

impl Estimator for FundamentalEstimator<'_> {
    type Model = Matrix3<f64>;

    fn sample_size(&self) -> usize {
        7
    }

    fn num_data(&self) -> usize {
        self.x1.len()
    }

    fn solve_minimal(&self, sample: &[usize], models: &mut Vec<Matrix3<f64>>) {
        if let Ok(fs) = fundamental_7point(&subset(self.x1, sample), &subset(self.x2, sample)) {
            models.extend(fs);
        }
    }

    fn residual(&self, model: &Matrix3<f64>, i: usize) -> f64 {
        sampson_error(model, &self.x1[i], &self.x2[i])
    }

    fn refine(&self, _model: &Matrix3<f64>, inliers: &[usize]) -> Option<Matrix3<f64>> {
        fundamental_8point(&subset(self.x1, inliers), &subset(self.x2, inliers)).ok()
    }

    fn background(&self) -> Option<Background> {
        Some(self.units.line_background(3))
    }
}

/// Homography from pixel pairs: 4-point DLT samples, transfer residuals (px²), DLT refit.
pub struct HomographyEstimator<'a> {
    x1: &'a [Vector2<f64>],
    x2: &'a [Vector2<f64>],
    units: ImageUnits,
}

impl<'a> HomographyEstimator<'a> {
    /// Wraps paired pixels of image 1 and image 2 (`units.focal_px` is unused).
    pub fn new(x1: &'a [Vector2<f64>], x2: &'a [Vector2<f64>], units: ImageUnits) -> Result<Self, GeomError> {
        const METHOD: &str = "HomographyEstimator";
        check_pairs(METHOD, x1.len(), x2.len(), 4)?;
        check_finite(METHOD, x1.iter().chain(x2))?;
        units.check(METHOD)?;
        Ok(Self { x1, x2, units })
    }
}

impl Estimator for HomographyEstimator<'_> {
    type Model = Matrix3<f64>;

    fn sample_size(&self) -> usize {
        4
    }

    fn num_data(&self) -> usize {
        self.x1.len()
    }

    fn solve_minimal(&self, sample: &[usize], models: &mut Vec<Matrix3<f64>>) {
        if let Ok(h) = homography_dlt(&subset(self.x1, sample), &subset(self.x2, sample)) {
            models.push(h);
        }
    }

    fn residual(&self, model: &Matrix3<f64>, i: usize) -> f64 {
        homography_transfer_error(model, &self.x1[i], &self.x2[i])
    }

    fn refine(&self, _model: &Matrix3<f64>, inliers: &[usize]) -> Option<Matrix3<f64>> {
        homography_dlt(&subset(self.x1, inliers), &subset(self.x2, inliers)).ok()
    }

    fn background(&self) -> Option<Background> {
        Some(self.units.point_background(1))
    }
}

/// Plane from 3D points: three-point samples, squared point-to-plane distances, total least
/// squares refit; optionally only planes whose normal lies within a cone around an axis (a
/// ground plane near level, say).
pub struct PlaneEstimator<'a> {
    points: &'a [Point3<f64>],
    /// Unit axis and the cosine of the cone's half-angle.
    normal_cone: Option<(Vector3<f64>, f64)>,
}

impl<'a> PlaneEstimator<'a> {
    /// Wraps the points (at least three, finite).
    pub fn new(points: &'a [Point3<f64>]) -> Result<Self, GeomError> {
        const METHOD: &str = "PlaneEstimator";
        check_pairs(METHOD, points.len(), points.len(), 3)?;
        check_finite(METHOD, points.iter().map(|p| &p.coords))?;
        Ok(Self { points, normal_cone: None })
    }

    /// Keeps only planes whose normal is within `max_angle_rad` of `axis` or of `−axis`, in
    /// minimal samples and refits alike.
    pub fn with_normal_within(self, axis: &Vector3<f64>, max_angle_rad: f64) -> Result<Self, GeomError> {
        const METHOD: &str = "PlaneEstimator::with_normal_within";
        let axis = axis.try_normalize(1e-300).filter(|a| a.iter().all(|v| v.is_finite()));
        let (Some(axis), true) = (axis, (0.0..=std::f64::consts::FRAC_PI_2).contains(&max_angle_rad)) else {
            return Err(GeomError::InvalidParameter {
                method: METHOD,
                name: "axis, max_angle_rad",
                requirement: "a finite non-zero axis and an angle in [0, π/2]",
            });
        };
        Ok(Self { normal_cone: Some((axis, max_angle_rad.cos())), ..self })
    }

    fn admits(&self, plane: &Plane) -> bool {
        self.normal_cone.is_none_or(|(axis, cos)| plane.normal.dot(&axis).abs() >= cos)
    }
}

impl Estimator for PlaneEstimator<'_> {
    type Model = Plane;

    fn sample_size(&self) -> usize {
        3
    }

    fn num_data(&self) -> usize {
        self.points.len()
    }

    fn solve_minimal(&self, sample: &[usize], models: &mut Vec<Plane>) {
        let [a, b, c] = [0, 1, 2].map(|k| &self.points[sample[k]]);
        models.extend(Plane::through(a, b, c).filter(|p| self.admits(p)));
    }

    fn residual(&self, model: &Plane, i: usize) -> f64 {
        model.signed_distance(&self.points[i]).powi(2)
    }

    fn refine(&self, _model: &Plane, inliers: &[usize]) -> Option<Plane> {
        Plane::fit(inliers.iter().map(|&i| &self.points[i])).filter(|p| self.admits(p))
    }
}

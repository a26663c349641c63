//! Two-view geometric verification of putative matches, after COLMAP's `TwoViewGeometry`:
//! robust F, E (with known cameras) and H, then a classification by their inlier counts into
//! general, planar and pure-rotation geometry, returning the inliers of the winning model
//! (unlike COLMAP, always H's inliers when H dominates: F and E are then ill-conditioned).

use crate::error::check_param;
use crate::FeatureError;
use markerless_geom::robust::{
    ransac, EssentialPose, Estimator, FundamentalEstimator, HomographyEstimator, ImageUnits, RansacOptions,
    RelativePoseEstimator, RobustResult,
};
use markerless_geom::two_view::{refine_relative_pose, relative_pose_from_essential, spherical_sampson};
use markerless_geom::{kabsch, Camera, GeomError, Se3};
use nalgebra::{Matrix3, UnitQuaternion, Vector2, Vector3};

/// What the matches of two views say about their geometry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TwoViewConfig {
    /// Too few inliers for any model.
    Degenerate,
    /// Known cameras, general scene with baseline: E explains the matches.
    Calibrated,
    /// Unknown cameras, general scene: F explains the matches, H does not.
    Uncalibrated,
    /// A homography explains nearly all matches and the views have a baseline: a planar scene.
    Planar,
    /// A homography explains nearly all matches and a rotation alone does: no baseline.
    PureRotation,
    /// Unknown cameras and H explains nearly all matches: planar scene or pure rotation.
    PlanarOrPureRotation,
}

/// Thresholds of the verification (defaults are COLMAP's `TwoViewGeometryOptions`).
#[derive(Clone, Debug, PartialEq)]
pub struct VerifyParams {
    /// RANSAC inlier threshold, pixels (Sampson for F, spherical Sampson × focal for E, transfer
    /// error for H).
    pub max_error_px: f64,
    /// RANSAC confidence, in (0, 1).
    pub confidence: f64,
    /// RANSAC iteration cap per model.
    pub max_iterations: usize,
    /// Fewest inliers for a model to count, at least 1.
    pub min_inliers: usize,
    /// E is preferred over F when it keeps more than this fraction of F's inliers.
    pub min_e_f_inlier_ratio: f64,
    /// Planar / pure rotation when H keeps more than this fraction of E's (or F's) inliers.
    pub max_h_inlier_ratio: f64,
    /// The relative pose is polished on the inliers within this tighter error, pixels: the
    /// verification threshold admits matches a few pixels off that bias the pose.
    pub pose_error_px: f64,
    /// Polish the relative pose of general calibrated geometry (and report its triangulation
    /// angle); callers that need only the classification and the inliers turn it off.
    pub refine_pose: bool,
    /// Seed of the RANSAC samplers.
    pub seed: u64,
}

impl Default for VerifyParams {
    fn default() -> Self {
        Self {
            max_error_px: 4.0,
            confidence: 0.999,
            max_iterations: 10_000,
            min_inliers: 15,
            min_e_f_inlier_ratio: 0.95,
            max_h_inlier_ratio: 0.8,
            pose_error_px: 1.0,
            refine_pose: true,
            seed: 0,
        }
    }
}

/// The verified geometry of an image pair.
#[derive(Clone, Debug, PartialEq)]
pub struct TwoViewGeometry {
    /// Classification.
    pub config: TwoViewConfig,
    /// Indices (ascending) of the correspondences consistent with the winning model.
    pub inliers: Vec<usize>,
    /// Fundamental matrix on pixels, `x2ᵀ F x1 = 0`, when one was found.
    pub fundamental: Option<Matrix3<f64>>,
    /// Essential matrix on bearings, `b2ᵀ E b1 = 0` (calibrated only).
    pub essential: Option<Matrix3<f64>>,
    /// Homography on pixels, `x2 ~ H x1`, when one was found.
    pub homography: Option<Matrix3<f64>>,
    /// `cam2_from_cam1` (unit translation; zero for pure rotation), calibrated only; for general
    /// and planar geometry only with [`VerifyParams::refine_pose`].
    pub cam2_from_cam1: Option<Se3>,
    /// Median angle between the two viewing rays of the inliers, radians (calibrated only).
    pub median_triangulation_angle: Option<f64>,
}

impl TwoViewGeometry {
    fn degenerate() -> Self {
        Self {
            config: TwoViewConfig::Degenerate,
            inliers: Vec::new(),
            fundamental: None,
            essential: None,
            homography: None,
            cam2_from_cam1: None,
            median_triangulation_angle: None,
        }
    }
}

fn check(params: &VerifyParams) -> Result<(), FeatureError> {
    let p = params;
    check_param("max_error_px", p.max_error_px, p.max_error_px > 0.0, "a positive number of pixels")?;
    check_param("confidence", p.confidence, p.confidence > 0.0 && p.confidence < 1.0, "in (0, 1)")?;
    check_param("max_iterations", p.max_iterations as f64, p.max_iterations > 0, "> 0")?;
    check_param("min_inliers", p.min_inliers as f64, p.min_inliers > 0, "> 0 (a model needs inliers)")?;
    check_param("min_e_f_inlier_ratio", p.min_e_f_inlier_ratio, p.min_e_f_inlier_ratio >= 0.0, ">= 0")?;
    check_param("max_h_inlier_ratio", p.max_h_inlier_ratio, p.max_h_inlier_ratio >= 0.0, ">= 0")?;
    check_param("pose_error_px", p.pose_error_px, p.pose_error_px > 0.0, "a positive number of pixels")
}

/// RANSAC options of one model; `min_inliers` sizes the iteration budget (a model with fewer
/// inliers would not change the classification).
fn options(params: &VerifyParams, salt: u64, min_inliers: usize) -> RansacOptions {
    RansacOptions {
        threshold: params.max_error_px,
        confidence: params.confidence,
        max_iterations: params.max_iterations,
        min_inliers,
        seed: params.seed.wrapping_add(salt),
        ..RansacOptions::default()
    }
}

/// Runs RANSAC; a sample-level failure (too few points, no consistent hypothesis) is "no model",
/// anything else is an error.
fn robust<M>(run: Result<RobustResult<M>, GeomError>) -> Result<Option<RobustResult<M>>, FeatureError> {
    match run {
        Ok(r) => Ok(Some(r)),
        Err(GeomError::TooFewPoints { .. } | GeomError::Degenerate { .. } | GeomError::NoSolution { .. }) => {
            Ok(None)
        }
        Err(e) => Err(e.into()),
    }
}

fn count<M>(r: &Option<RobustResult<M>>) -> usize {
    r.as_ref().map_or(0, |r| r.inliers.len())
}

/// RANSAC on the `estimator` of `pairs` correspondences (F or H on pixels, RANSAC seed salt
/// `salt`), searched for a model of at least `min_inliers` inliers; no model with fewer than
/// `min_pairs` pairs.
fn pixel_model<E: Estimator>(
    pairs: usize,
    min_pairs: usize,
    estimator: impl FnOnce() -> Result<E, GeomError>,
    params: &VerifyParams,
    salt: u64,
    min_inliers: usize,
) -> Result<Option<RobustResult<E::Model>>, FeatureError> {
    if pairs < min_pairs {
        return Ok(None);
    }
    robust(ransac(&estimator()?, &options(params, salt, min_inliers)))
}

/// Robust F on pixel pairs (8 or more), searched for a model of at least `min_inliers` inliers.
fn fundamental(
    x1: &[Vector2<f64>],
    x2: &[Vector2<f64>],
    units: ImageUnits,
    params: &VerifyParams,
    min_inliers: usize,
) -> Result<Option<RobustResult<Matrix3<f64>>>, FeatureError> {
    pixel_model(x1.len(), 8, || FundamentalEstimator::new(x1, x2, units), params, 1, min_inliers)
}

/// Robust H on pixel pairs (4 or more), searched for a model of at least `min_inliers` inliers.
fn homography(
    x1: &[Vector2<f64>],
    x2: &[Vector2<f64>],
    units: ImageUnits,
    params: &VerifyParams,
    min_inliers: usize,
) -> Result<Option<RobustResult<Matrix3<f64>>>, FeatureError> {
    pixel_model(x1.len(), 4, || HomographyEstimator::new(x1, x2, units), params, 2, min_inliers)
}

/// The H budget after the reference model (E's or F's) kept `reference` inliers: H matters
/// when it beats `max_h_inlier_ratio × reference`, or alone with `min_inliers`.
fn h_budget(params: &VerifyParams, reference: usize) -> usize {
    if reference >= params.min_inliers {
        (params.max_h_inlier_ratio * reference as f64).floor() as usize + 1
    } else {
        params.min_inliers
    }
}

fn check_pairs(x1: &[Vector2<f64>], x2: &[Vector2<f64>]) -> Result<(), FeatureError> {
    if x1.len() != x2.len() {
        return Err(FeatureError::LengthMismatch { left: x1.len(), right: x2.len() });
    }
    Ok(())
}

/// Verifies correspondences `x1[i] ↔ x2[i]` (pixels) of two images of unknown cameras,
/// `width × height` pixels (of image 1; used to size the residual statistics).
pub fn verify_uncalibrated(
    x1: &[Vector2<f64>],
    x2: &[Vector2<f64>],
    width: u32,
    height: u32,
    params: &VerifyParams,
) -> Result<TwoViewGeometry, FeatureError> {
    check(params)?;
    check_pairs(x1, x2)?;
    let units = ImageUnits { focal_px: 1.0, width_px: width.max(1) as f64, height_px: height.max(1) as f64 };
    let f = fundamental(x1, x2, units, params, params.min_inliers)?;
    let h = homography(x1, x2, units, params, h_budget(params, count(&f)))?;
    let (nf, nh) = (count(&f), count(&h));
    let mut out = TwoViewGeometry::degenerate();
    out.fundamental = f.as_ref().map(|r| r.model);
    out.homography = h.as_ref().map(|r| r.model);
    if nf >= params.min_inliers && nf > 0 {
        let f = f.expect("has inliers");
        if nh as f64 / nf as f64 > params.max_h_inlier_ratio {
            out.config = TwoViewConfig::PlanarOrPureRotation;
            out.inliers = h.expect("has inliers").inliers;
        } else {
            out.config = TwoViewConfig::Uncalibrated;
            out.inliers = f.inliers;
        }
    } else if nh >= params.min_inliers && nh > 0 {
        out.config = TwoViewConfig::PlanarOrPureRotation;
        out.inliers = h.expect("has inliers").inliers;
    }
    Ok(out)
}

/// Unit bearings of `pixels` through `camera`, naming the first pixel it cannot unproject.
fn bearings(camera: &Camera, pixels: &[Vector2<f64>], image: u8) -> Result<Vec<Vector3<f64>>, FeatureError> {
    pixels
        .iter()
        .enumerate()
        .map(|(index, p)| {
            camera.unproject(p).ok_or(FeatureError::Unprojectable { image, index, x: p.x, y: p.y })
        })
        .collect()
}

/// Median of `values` (which it reorders); `None` when empty.
fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*m)
}

/// Angle between each inlier's two viewing rays after undoing `rotation` (`cam2_from_cam1`).
fn ray_angles(
    rotation: &UnitQuaternion<f64>,
    b1: &[Vector3<f64>],
    b2: &[Vector3<f64>],
    idx: &[usize],
) -> Vec<f64> {
    idx.iter().map(|&i| (rotation * b1[i]).angle(&b2[i])).collect()
}

/// The decomposition of `pose`'s essential matrix that puts the most inliers in front of both
/// cameras: the Sampson error cannot tell `t` from `−t`, so a refit may converge to either.
fn in_front(pose: Se3, b1: &[Vector3<f64>], b2: &[Vector3<f64>], inliers: &[usize]) -> Se3 {
    let e = markerless_geom::lie::hat(&pose.translation) * pose.rotation.to_rotation_matrix().into_inner();
    let (c1, c2): (Vec<_>, Vec<_>) = inliers.iter().map(|&i| (b1[i], b2[i])).unzip();
    relative_pose_from_essential(&e, &c1, &c2).unwrap_or(pose)
}

/// Refits `pose` (`cam2_from_cam1`) by Levenberg–Marquardt on the inliers whose spherical
/// Sampson error is below `threshold` (radians), re-selecting them for a few rounds; keeps
/// `pose` when fewer than 5 qualify or a refit fails.
fn polish_pose(
    pose: Se3,
    b1: &[Vector3<f64>],
    b2: &[Vector3<f64>],
    inliers: &[usize],
    threshold: f64,
) -> Se3 {
    const ROUNDS: usize = 3;
    let mut pose = pose;
    for _ in 0..ROUNDS {
        let e =
            markerless_geom::lie::hat(&pose.translation) * pose.rotation.to_rotation_matrix().into_inner();
        let close: Vec<usize> = inliers
            .iter()
            .copied()
            .filter(|&i| spherical_sampson(&e, &b1[i], &b2[i]).abs() < threshold)
            .collect();
        if close.len() < 5 {
            break;
        }
        let (c1, c2): (Vec<_>, Vec<_>) = close.iter().map(|&i| (b1[i], b2[i])).unzip();
        match refine_relative_pose(&pose, &c1, &c2, 20) {
            Ok(p) => pose = p,
            Err(_) => break,
        }
    }
    pose
}

/// Verifies correspondences `x1[i] ↔ x2[i]` (pixels) of two images of known cameras: adds the
/// essential matrix, the relative pose, and the planar / pure-rotation distinction.
pub fn verify_calibrated(
    camera1: &Camera,
    camera2: &Camera,
    x1: &[Vector2<f64>],
    x2: &[Vector2<f64>],
    params: &VerifyParams,
) -> Result<TwoViewGeometry, FeatureError> {
    check(params)?;
    check_pairs(x1, x2)?;
    let (b1, b2) = (bearings(camera1, x1, 1)?, bearings(camera2, x2, 2)?);
    let focal = |c: &Camera| 0.5 * (c.focal().0 + c.focal().1);
    let units = ImageUnits {
        focal_px: 0.5 * (focal(camera1) + focal(camera2)),
        width_px: camera1.width() as f64,
        height_px: camera1.height() as f64,
    };
    // E first: F then only needs searching for a model that would beat it, and H for one that
    // would dominate the winner.
    let e = essential(&b1, &b2, units, params)?;
    let ne = count(&e);
    let f_needed = if ne >= params.min_inliers {
        // E wins unless F keeps at least ne / min_e_f_inlier_ratio.
        let ratio = params.min_e_f_inlier_ratio;
        if ratio > 0.0 {
            ((ne as f64 / ratio).ceil() as usize).max(params.min_inliers)
        } else {
            x1.len() + 1
        }
    } else {
        params.min_inliers
    };
    let f = fundamental(x1, x2, units, params, f_needed)?;
    let h = homography(x1, x2, units, params, h_budget(params, winner(params, ne, count(&f)).1))?;
    classify(&b1, &b2, units, params, e, f, h)
}

/// Verifies pairs of unit bearings `b1[i] ↔ b2[i]` (camera frames) of two calibrated views of
/// any lens: [`verify_calibrated`] without F (there are no pixels), H on the virtual pinhole
/// pixels (focal `units.focal_px`) of the pairs well in front of both views.
pub fn verify_bearings(
    b1: &[Vector3<f64>],
    b2: &[Vector3<f64>],
    units: ImageUnits,
    params: &VerifyParams,
) -> Result<TwoViewGeometry, FeatureError> {
    check(params)?;
    if b1.len() != b2.len() {
        return Err(FeatureError::LengthMismatch { left: b1.len(), right: b2.len() });
    }
    let e = essential(b1, b2, units, params)?;
    // Pairs within about 84° of both optical axes, on the plane z = 1 scaled to pixels.
    let ahead: Vec<usize> = (0..b1.len()).filter(|&i| b1[i].z > 0.1 && b2[i].z > 0.1).collect();
    let to_px = |v: &Vector3<f64>| Vector2::new(v.x / v.z, v.y / v.z) * units.focal_px;
    let (h1, h2): (Vec<_>, Vec<_>) = ahead.iter().map(|&i| (to_px(&b1[i]), to_px(&b2[i]))).unzip();
    let budget = h_budget(params, winner(params, count(&e), 0).1);
    let h = homography(&h1, &h2, units, params, budget)?.map(|mut h| {
        h.inliers.iter_mut().for_each(|i| *i = ahead[*i]);
        h
    });
    classify(b1, b2, units, params, e, None, h)
}

/// Robust E on bearing pairs (6 or more).
fn essential(
    b1: &[Vector3<f64>],
    b2: &[Vector3<f64>],
    units: ImageUnits,
    params: &VerifyParams,
) -> Result<Option<RobustResult<EssentialPose>>, FeatureError> {
    if b1.len() < 6 {
        return Ok(None);
    }
    let estimator = RelativePoseEstimator::new(b1, b2, units)?;
    robust(ransac(&estimator, &options(params, 3, params.min_inliers)))
}

/// Whether E wins over F for `ne` and `nf` inliers, and the winner's inlier count (0 when
/// neither has `min_inliers`).
fn winner(params: &VerifyParams, ne: usize, nf: usize) -> (bool, usize) {
    let e_wins = ne >= params.min_inliers && ne as f64 > params.min_e_f_inlier_ratio * nf as f64;
    let reference = if e_wins {
        ne
    } else if nf >= params.min_inliers {
        nf
    } else {
        0
    };
    (e_wins, reference)
}

/// The geometry the robust E, F and H of bearing pairs `b1 ↔ b2` make together.
fn classify(
    b1: &[Vector3<f64>],
    b2: &[Vector3<f64>],
    units: ImageUnits,
    params: &VerifyParams,
    e: Option<RobustResult<EssentialPose>>,
    f: Option<RobustResult<Matrix3<f64>>>,
    h: Option<RobustResult<Matrix3<f64>>>,
) -> Result<TwoViewGeometry, FeatureError> {
    let (ne, nf, nh) = (count(&e), count(&f), count(&h));
    let (e_wins, reference) = winner(params, ne, nf);
    let mut out = TwoViewGeometry::degenerate();
    out.fundamental = f.as_ref().map(|r| r.model);
    out.homography = h.as_ref().map(|r| r.model);
    out.essential = e.as_ref().map(|r| r.model.essential);
    let mut inliers = match (&e, &f) {
        (Some(e), _) if e_wins => e.inliers.clone(),
        (_, Some(f)) if nf >= params.min_inliers => f.inliers.clone(),
        _ if nh >= params.min_inliers => Vec::new(),
        _ => return Ok(out),
    };
    // When H explains nearly everything, F and E are ill-conditioned (a plane, or no baseline)
    // and accept off-plane outliers: H's inliers are the trustworthy set.
    let h_dominates = nh as f64 > params.max_h_inlier_ratio * reference as f64;
    if let (Some(h), true) = (&h, h_dominates) {
        inliers = h.inliers.clone();
    }
    out.config = if h_dominates {
        // Pure rotation when one rotation maps the rays onto each other within the threshold.
        let a: Vec<_> = inliers.iter().map(|&i| b1[i]).collect();
        let b: Vec<_> = inliers.iter().map(|&i| b2[i]).collect();
        let rotation = kabsch(&a, &b, &[])?;
        let residual_px =
            median(&mut ray_angles(&rotation, b1, b2, &inliers)).unwrap_or(0.0) * units.focal_px;
        if residual_px <= params.max_error_px {
            out.cam2_from_cam1 = Some(Se3::new(rotation, Vector3::zeros()));
            TwoViewConfig::PureRotation
        } else {
            TwoViewConfig::Planar
        }
    } else if e_wins {
        TwoViewConfig::Calibrated
    } else {
        TwoViewConfig::Uncalibrated
    };
    if let (Some(e), true, None) = (&e, params.refine_pose && e_wins, &out.cam2_from_cam1) {
        if out.config != TwoViewConfig::Uncalibrated {
            let threshold = params.pose_error_px / units.focal_px;
            let polished = polish_pose(e.model.pose, b1, b2, &inliers, threshold);
            out.cam2_from_cam1 = Some(in_front(polished, b1, b2, &inliers));
        }
    }
    if let Some(pose) = &out.cam2_from_cam1 {
        out.median_triangulation_angle = median(&mut ray_angles(&pose.rotation, b1, b2, &inliers));
    }
    out.inliers = inliers;
    Ok(out)
}

//! Choice of the initial keyframe pair: two-view verification of their bearings finds general
//! calibrated geometry (not a plane or a pure rotation, which a homography explains) with
//! enough inliers, and the inliers' median triangulation angle is above the minimum.

use markerless_features::{verify_bearings, FeatureError, TwoViewConfig, VerifyParams};
use markerless_geom::robust::ImageUnits;
use markerless_geom::triangulate::{triangulate_optimal, triangulation_angle};
use markerless_geom::Se3;

use super::order::RegistrationOrder;
use super::state::Map;
use super::MapperOptions;

/// An accepted initial pair.
#[derive(Clone, Debug)]
pub(super) struct InitialPair {
    /// First view (pose identity).
    pub first: usize,
    /// Second view.
    pub second: usize,
    /// `cam2_from_cam1`, unit baseline.
    pub relative: Se3,
    /// Median triangulation angle of the inliers, radians.
    pub median_angle: f64,
}

/// Why a pair of views cannot start a model (reported per pair, so worded for the user).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub(super) enum PairRejection {
    /// Too few tracks seen in both views.
    #[error("{common} common tracks (need {need})")]
    FewCommon { common: usize, need: usize },
    /// The verification failed.
    #[error("{0}")]
    Verification(FeatureError),
    /// No model has enough inliers.
    #[error("fewer than {need} matches fit one two-view geometry")]
    FewInliers { need: usize },
    /// Too few inliers triangulate.
    #[error("only {0} inliers triangulate in front of both views")]
    FewInFront(usize),
    /// The views are too close together.
    #[error("median triangulation angle {median_deg:.2}° below {min_deg:.2}° (too little camera motion)")]
    SmallAngle { median_deg: f64, min_deg: f64 },
    /// A homography explains the matches.
    #[error("a homography explains the matches: {0}")]
    Homography(&'static str),
}

/// Evaluates views `a`, `b`: the pair and its score, or why it was rejected.
fn evaluate(
    map: &Map,
    a: usize,
    b: usize,
    opts: &MapperOptions,
    units: ImageUnits,
) -> Result<(InitialPair, f64), PairRejection> {
    let (mut b1, mut b2) = (Vec::new(), Vec::new());
    for o in &map.views[a].obs {
        if let Some(ob) = map.obs_in(o.track, b as u32) {
            b1.push(o.bearing);
            b2.push(map.views[b].obs[ob as usize].bearing);
        }
    }
    if b1.len() < opts.min_initial_inliers {
        return Err(PairRejection::FewCommon { common: b1.len(), need: opts.min_initial_inliers });
    }
    let params = VerifyParams {
        max_error_px: opts.max_error_px,
        confidence: 0.9999,
        min_inliers: opts.min_initial_inliers,
        max_h_inlier_ratio: opts.max_homography_ratio,
        seed: opts.seed,
        ..VerifyParams::default()
    };
    let geometry = verify_bearings(&b1, &b2, units, &params).map_err(PairRejection::Verification)?;
    let relative = match (geometry.config, geometry.cam2_from_cam1) {
        (TwoViewConfig::Calibrated, Some(pose)) => pose,
        (TwoViewConfig::Planar, _) => return Err(PairRejection::Homography("the scene is a plane")),
        (TwoViewConfig::PureRotation, _) => {
            return Err(PairRejection::Homography("the camera turned without moving"))
        }
        _ => return Err(PairRejection::FewInliers { need: opts.min_initial_inliers }),
    };
    let mut angles: Vec<f64> = geometry
        .inliers
        .iter()
        .filter_map(|&i| triangulate_optimal(&Se3::identity(), &b1[i], &relative, &b2[i]).ok())
        .map(|x| triangulation_angle(&Se3::identity(), &relative, &x))
        .collect();
    if angles.len() < opts.min_initial_inliers {
        return Err(PairRejection::FewInFront(angles.len()));
    }
    angles.sort_by(f64::total_cmp);
    let median_angle = angles[angles.len() / 2];
    let min_angle = opts.min_initial_angle_deg.to_radians();
    if median_angle < min_angle {
        return Err(PairRejection::SmallAngle {
            median_deg: median_angle.to_degrees(),
            min_deg: opts.min_initial_angle_deg,
        });
    }
    let score = angles.len() as f64 * median_angle.min(2.0 * min_angle);
    Ok((InitialPair { first: a, second: b, relative, median_angle }, score))
}

/// The initial pair for `order`: [`sequential_pair`] or [`best_connected_pair`], of views not
/// `taken` (an empty slice: none is).
pub(super) fn find_initial_pair(
    map: &Map,
    order: RegistrationOrder,
    opts: &MapperOptions,
    taken: &[bool],
) -> Result<InitialPair, Vec<String>> {
    let free = |v: usize| !taken.get(v).copied().unwrap_or(false);
    match order {
        RegistrationOrder::Sequential => sequential_pair(map, opts, free),
        RegistrationOrder::NextBestView => best_connected_pair(map, opts, free),
    }
}

/// Pairs of views tried by [`best_connected_pair`] before giving up.
const MAX_UNORDERED_TRIALS: usize = 50;

/// For unordered photos: view pairs by decreasing number of shared tracks (ties to the lower
/// indices); the first that passes every check wins. On failure, the reasons per tried pair.
fn best_connected_pair(
    map: &Map,
    opts: &MapperOptions,
    free: impl Fn(usize) -> bool,
) -> Result<InitialPair, Vec<String>> {
    let mut shared = std::collections::HashMap::<(u32, u32), usize>::new();
    for obs in &map.track_obs {
        for (i, &(a, _)) in obs.iter().enumerate().filter(|(_, &(a, _))| free(a as usize)) {
            for &(b, _) in obs[i + 1..].iter().filter(|&&(b, _)| free(b as usize)) {
                *shared.entry((a, b)).or_default() += 1;
            }
        }
    }
    let mut pairs: Vec<((u32, u32), usize)> = shared.into_iter().collect();
    pairs.sort_by(|x, y| y.1.cmp(&x.1).then(x.0.cmp(&y.0)));
    let units = ImageUnits::of(&map.camera);
    let mut reasons = Vec::new();
    for &((a, b), _) in pairs.iter().take(MAX_UNORDERED_TRIALS) {
        match evaluate(map, a as usize, b as usize, opts, units) {
            Ok((pair, _)) => return Ok(pair),
            Err(reason) => reasons
                .push(format!("{}-{}: {reason}", map.views[a as usize].name, map.views[b as usize].name)),
        }
    }
    if pairs.is_empty() {
        reasons.push("no two views share a track".into());
    }
    Err(reasons)
}

/// For video: for each first view in video order, the next `initial_search` views are tried
/// and the best-scoring pair is kept; the earliest first view with a valid pair wins. On
/// failure, the reasons per tried pair.
fn sequential_pair(
    map: &Map,
    opts: &MapperOptions,
    free: impl Fn(usize) -> bool,
) -> Result<InitialPair, Vec<String>> {
    let units = ImageUnits::of(&map.camera);
    let n = map.views.len();
    let mut reasons = Vec::new();
    for a in (0..n.saturating_sub(1)).filter(|&a| free(a)) {
        let mut best: Option<(InitialPair, f64)> = None;
        for b in (a + 1..n.min(a + 1 + opts.initial_search)).filter(|&b| free(b)) {
            match evaluate(map, a, b, opts, units) {
                Ok((pair, score)) if best.as_ref().is_none_or(|(_, s)| score > *s) => {
                    best = Some((pair, score))
                }
                Ok(_) => {}
                Err(reason) => {
                    reasons.push(format!("frames {}-{}: {reason}", map.views[a].frame, map.views[b].frame))
                }
            }
        }
        if let Some((pair, _)) = best {
            return Ok(pair);
        }
    }
    Err(reasons)
}

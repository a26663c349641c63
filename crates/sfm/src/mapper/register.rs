//! Registration of one view: P3P + RANSAC on the landmarks it sees (LM refit of the inliers),
//! or, when too few of them agree for that, on those landmarks and the rays of its other tracks
//! in registered views together (a weakly textured ring's photo shares mostly two-view tracks
//! with its neighbours: they fix its rotation and baseline direction, the few landmarks its
//! position).

use markerless_geom::absolute_pose::Ray;
use markerless_geom::robust::{ransac, AbsolutePoseEstimator, ImageUnits, RansacOptions, Scoring};
use markerless_geom::{GeomError, Se3};
use nalgebra::Vector3;

use super::state::Map;
use super::MapperOptions;

/// Why a view could not be registered (reported per frame, so worded for the user).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub(super) enum RegisterFailure {
    /// Too few of the view's tracks have landmarks.
    #[error("only {points} of its tracks have 3D points (need {need}): the tracks broke (fast motion, blur, textureless view or a cut)")]
    FewLandmarks { points: usize, need: usize },
    /// The P3P estimator rejected the input.
    #[error("{0}")]
    Estimator(GeomError),
    /// P3P RANSAC found no pose.
    #[error("P3P RANSAC: {0}")]
    Ransac(GeomError),
    /// P3P RANSAC's pose has too few inliers.
    #[error("{inliers} P3P inliers of {points} (need {need})")]
    FewInliers { inliers: usize, points: usize, need: usize },
    /// P3P failed and so did landmarks with rays.
    #[error("{p3p}; with the rays of registered photos: {rays}")]
    WithRays { p3p: Box<RegisterFailure>, rays: RaysFailure },
}

/// Why landmarks and rays together gave no pose.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub(super) enum RaysFailure {
    /// Too few landmarks for a P3P sample.
    #[error("it sees {points} 3D points (need {need})")]
    FewPoints { points: usize, need: usize },
    /// Too few landmarks and rays in all.
    #[error("{points} 3D points and {rays} rays of its tracks in registered photos (need {need} in all)")]
    FewConstraints { points: usize, rays: usize, need: usize },
    /// The estimator rejected the input.
    #[error("{0}")]
    Estimator(GeomError),
    /// No triplet gave a P3P pose.
    #[error("no P3P pose from its 3D points")]
    NoPose,
    /// The refined pose does not agree with enough landmarks and rays.
    #[error("the best pose agrees with {on_points} of {points} 3D points (need {need_points}) and {on_rays} of {rays} rays ({need_all} in all)")]
    FewAgree {
        on_points: usize,
        points: usize,
        need_points: usize,
        on_rays: usize,
        rays: usize,
        need_all: usize,
    },
}

/// Registers view `v`; on failure, why.
pub(super) fn register(
    map: &mut Map,
    v: usize,
    opts: &MapperOptions,
    units: ImageUnits,
) -> Result<(), RegisterFailure> {
    let (bearings, points) = seen_landmarks(map, v);
    let pose = match absolute(&bearings, &points, v, opts, units) {
        Ok(pose) => pose,
        Err(p3p) if opts.min_points_with_rays == 0 => return Err(p3p),
        Err(p3p) => with_rays(map, v, &bearings, &points, opts, units)
            .map_err(|rays| RegisterFailure::WithRays { p3p: Box::new(p3p), rays })?,
    };
    map.views[v].pose = Some(pose);
    Ok(())
}

/// Bearings in view `v` and world positions of the live landmarks it sees.
fn seen_landmarks(map: &Map, v: usize) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let live =
        |o: &super::state::Obs| Some((o.bearing, map.landmarks[map.live_landmark(o.track)? as usize].xyz));
    map.views[v].obs.iter().filter_map(live).unzip()
}

/// `cam_from_world` by P3P + RANSAC from paired bearings and world points.
fn absolute(
    bearings: &[Vector3<f64>],
    points: &[Vector3<f64>],
    v: usize,
    opts: &MapperOptions,
    units: ImageUnits,
) -> Result<Se3, RegisterFailure> {
    let need = opts.min_registration_inliers;
    if points.len() < need {
        return Err(RegisterFailure::FewLandmarks { points: points.len(), need });
    }
    let est = AbsolutePoseEstimator::new(bearings, points, units).map_err(RegisterFailure::Estimator)?;
    let options = RansacOptions {
        threshold: opts.max_error_px,
        seed: opts.seed ^ v as u64,
        ..RansacOptions::default()
    };
    let result = ransac(&est, &options).map_err(RegisterFailure::Ransac)?;
    if result.inliers.len() < need {
        return Err(RegisterFailure::FewInliers {
            inliers: result.inliers.len(),
            points: points.len(),
            need,
        });
    }
    Ok(result.model)
}

/// `cam_from_world` of view `v` from the landmarks it sees (`bearings`, `points`) and the rays
/// of its landmark-less tracks in registered views: P3P samples of the landmarks in a RANSAC
/// that counts the landmarks and rays agreeing, refitted on both.
fn with_rays(
    map: &Map,
    v: usize,
    bearings: &[Vector3<f64>],
    points: &[Vector3<f64>],
    opts: &MapperOptions,
    units: ImageUnits,
) -> Result<Se3, RaysFailure> {
    let (need_points, need_all) = (opts.min_points_with_rays.max(3), opts.min_registration_inliers);
    if points.len() < need_points {
        return Err(RaysFailure::FewPoints { points: points.len(), need: need_points });
    }
    let (ray_bearings, rays) = rays_of(map, v);
    if points.len() + rays.len() < need_all {
        return Err(RaysFailure::FewConstraints { points: points.len(), rays: rays.len(), need: need_all });
    }
    let estimator = AbsolutePoseEstimator::new(bearings, points, units)
        .and_then(|e| e.with_rays(&ray_bearings, &rays))
        .map_err(RaysFailure::Estimator)?;
    let options = RansacOptions {
        threshold: opts.max_error_px,
        scoring: Scoring::InlierCount,
        seed: opts.seed ^ v as u64,
        ..RansacOptions::default()
    };
    let found = ransac(&estimator, &options).map_err(|_| RaysFailure::NoPose)?;
    let on_points = found.inliers.iter().filter(|&&i| i < points.len()).count();
    let on_rays = found.inliers.len() - on_points;
    if on_points < need_points || on_points + on_rays < need_all {
        return Err(RaysFailure::FewAgree {
            on_points,
            points: points.len(),
            need_points,
            on_rays,
            rays: rays.len(),
            need_all,
        });
    }
    Ok(found.model)
}

/// Bearings in view `v` of its tracks without a live landmark, each paired with the ray of
/// every registered view that sees the track.
fn rays_of(map: &Map, v: usize) -> (Vec<Vector3<f64>>, Vec<Ray>) {
    let mut out = (Vec::new(), Vec::new());
    for o in map.views[v].obs.iter().filter(|o| map.live_landmark(o.track).is_none()) {
        for &(u, ou) in &map.track_obs[o.track as usize] {
            let Some(pose) = map.views[u as usize].pose else { continue };
            out.0.push(o.bearing);
            out.1.push(Ray::of_bearing(&pose, &map.views[u as usize].obs[ou as usize].bearing));
        }
    }
    out
}

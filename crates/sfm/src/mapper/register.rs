//! Registration of one view: P3P + RANSAC on the landmarks it sees (LM refit of the inliers),
//! or, when too few of them agree for that, on those landmarks and the rays of its other tracks
//! in registered views together (a weakly textured ring's photo shares mostly two-view tracks
//! with its neighbours: they fix its rotation and baseline direction, the few landmarks its
//! position).

use markerless_geom::absolute_pose::{p3p, ray_residual, refine_pose_with_rays, Ray};
use markerless_geom::bearing::{tangent_frame, tangent_residual};
use markerless_geom::robust::{ransac, AbsolutePoseEstimator, ImageUnits, RansacOptions};
use markerless_geom::Se3;
use nalgebra::Vector3;
use rand::seq::index::sample;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::state::Map;
use super::MapperOptions;

/// Registers view `v`; on failure, why.
pub(super) fn register(
    map: &mut Map,
    v: usize,
    opts: &MapperOptions,
    units: ImageUnits,
) -> Result<(), String> {
    let (bearings, points) = seen_landmarks(map, v);
    let pose = match absolute(&bearings, &points, v, opts, units) {
        Ok(pose) => pose,
        Err(p3p) if opts.min_points_with_rays == 0 => return Err(p3p),
        Err(p3p) => with_rays(map, v, &bearings, &points, opts, units)
            .map_err(|rays| format!("{p3p}; with the rays of registered photos: {rays}"))?,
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
) -> Result<Se3, String> {
    if points.len() < opts.min_registration_inliers {
        return Err(format!(
            "only {} of its tracks have 3D points (need {}): the tracks broke (fast motion, blur, textureless view or a cut)",
            points.len(),
            opts.min_registration_inliers
        ));
    }
    let est = AbsolutePoseEstimator::new(bearings, points, units).map_err(|e| e.to_string())?;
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
    Ok(result.model)
}

/// Landmark triplets tried as P3P samples by [`with_rays`] at most (all of them when fewer).
const MAX_SAMPLES: usize = 2000;

/// `cam_from_world` of view `v` from the landmarks it sees (`bearings`, `points`) and the rays
/// of its landmark-less tracks in registered views: the P3P pose of a landmark triplet that
/// the most landmarks and rays agree with, refined on both.
fn with_rays(
    map: &Map,
    v: usize,
    bearings: &[Vector3<f64>],
    points: &[Vector3<f64>],
    opts: &MapperOptions,
    units: ImageUnits,
) -> Result<Se3, String> {
    let (need_points, need_all) = (opts.min_points_with_rays.max(3), opts.min_registration_inliers);
    if points.len() < need_points {
        return Err(format!("it sees {} 3D points (need {need_points})", points.len()));
    }
    let (ray_bearings, rays) = rays_of(map, v);
    if points.len() + rays.len() < need_all {
        return Err(format!(
            "{} 3D points and {} rays of its tracks in registered photos (need {need_all} in all)",
            points.len(),
            rays.len()
        ));
    }
    let threshold = opts.max_error_px / units.focal_px;
    let frames: Vec<[Vector3<f64>; 3]> = bearings.iter().map(tangent_frame).collect();
    let agree = |pose: &Se3| {
        let on_point = |([b, e1, e2], x): (&[Vector3<f64>; 3], &Vector3<f64>)| {
            tangent_residual(&pose.act(x), b, e1, e2).is_some_and(|(r, _)| r.norm() <= threshold)
        };
        let on_ray = |(b, ray): (&Vector3<f64>, &Ray)| {
            ray_residual(pose, b, ray).is_some_and(|r| r.abs() <= threshold)
        };
        (
            frames.iter().zip(points).filter(|&c| on_point(c)).count(),
            ray_bearings.iter().zip(&rays).filter(|&c| on_ray(c)).count(),
        )
    };
    // Poses that meet both needs first, then by agreements.
    let score = |(p, r): (usize, usize)| (p >= need_points && p + r >= need_all, p + r);
    let mut best: Option<(Se3, (bool, usize))> = None;
    for [i, j, k] in triplets(points.len(), opts.seed ^ v as u64) {
        let Ok(poses) = p3p(&[bearings[i], bearings[j], bearings[k]], &[points[i], points[j], points[k]])
        else {
            continue;
        };
        for pose in poses {
            let s = score(agree(&pose));
            if best.as_ref().is_none_or(|&(_, b)| s > b) {
                best = Some((pose, s));
            }
        }
    }
    let (seed, _) = best.ok_or("no P3P pose from its 3D points")?;
    let pose = refine_pose_with_rays(&seed, bearings, points, &ray_bearings, &rays, threshold, 20)
        .map_err(|e| e.to_string())?;
    let (on_points, on_rays) = agree(&pose);
    if on_points < need_points || on_points + on_rays < need_all {
        return Err(format!(
            "the best pose agrees with {on_points} of {} 3D points (need {need_points}) and {on_rays} of {} rays ({need_all} in all)",
            points.len(),
            rays.len()
        ));
    }
    Ok(pose)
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

/// Index triplets of `n` items: all of them when at most [`MAX_SAMPLES`], else that many
/// drawn with `seed`.
fn triplets(n: usize, seed: u64) -> Vec<[usize; 3]> {
    let all = n * n.saturating_sub(1) * n.saturating_sub(2) / 6;
    if all <= MAX_SAMPLES {
        let mut out = Vec::with_capacity(all);
        for i in 0..n {
            for j in i + 1..n {
                out.extend((j + 1..n).map(|k| [i, j, k]));
            }
        }
        return out;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..MAX_SAMPLES)
        .map(|_| {
            let s = sample(&mut rng, n, 3);
            [s.index(0), s.index(1), s.index(2)]
        })
        .collect()
}

//! Levenberg–Marquardt refinement of a `cam_from_world` pose on world points and on the viewing
//! rays of other, posed cameras: a camera that sees too few triangulated points for P3P alone
//! is still held by its matches to registered cameras, each of which puts the bearing on the
//! image of a ray (its epipolar line).

use crate::bearing::{tangent_frame, tangent_residual};
use crate::error::{check_finite, check_pairs};
use crate::lie::Se3;
use crate::linalg::Damping;
use crate::GeomError;
use nalgebra::{Matrix6, Vector3, Vector6};

/// A viewing ray of a posed camera, world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// The camera centre.
    pub origin: Vector3<f64>,
    /// Unit direction.
    pub direction: Vector3<f64>,
}

impl Ray {
    /// The ray of bearing `b` (camera frame) of a camera at `cam_from_world`.
    pub fn of_bearing(cam_from_world: &Se3, b: &Vector3<f64>) -> Ray {
        Ray { origin: cam_from_world.centre(), direction: cam_from_world.rotation.inverse() * b.normalize() }
    }
}

/// Epipolar residual of unit bearing `b` of a camera at `pose` against `ray`: the sine of the
/// angle between `b` and the plane through the camera centre and the ray (≈ radians), or
/// `None` when the plane is undefined (the ray passes through the centre) or the ray meets the
/// bearing only behind one of the two cameras.
pub fn ray_residual(pose: &Se3, b: &Vector3<f64>, ray: &Ray) -> Option<f64> {
    // The ray in the camera frame: origin o, direction q.
    let o = pose.act(&ray.origin);
    let q = pose.rotation * ray.direction;
    let n = q.cross(&o);
    let norm = n.norm();
    if norm <= 1e-12 * o.norm() {
        return None;
    }
    // Closest approach of the lines s·b and o + u·q: both parameters must be positive.
    let (bq, bo, qo) = (b.dot(&q), b.dot(&o), q.dot(&o));
    let den = 1.0 - bq * bq;
    if den <= 1e-12 {
        return None;
    }
    let (s, u) = ((bo - bq * qo) / den, (bq * bo - qo) / den);
    (s > 0.0 && u > 0.0).then(|| b.dot(&n) / norm)
}

/// Refines `pose` minimizing `Σ min(r², τ²)` (`τ = threshold`, radians) over the tangent-plane
/// residuals of world `points` against `point_bearings` and the [`ray_residual`]s of
/// `ray_bearings` against `rays`, by Levenberg–Marquardt with left perturbations
/// `exp([ω; v]) ∘ pose` (central-difference Jacobians); residuals beyond `τ`, or undefined,
/// do not pull. Needs ≥ 3 correspondences in all.
pub fn refine_pose_with_rays(
    pose: &Se3,
    point_bearings: &[Vector3<f64>],
    points: &[Vector3<f64>],
    ray_bearings: &[Vector3<f64>],
    rays: &[Ray],
    threshold: f64,
    max_iterations: usize,
) -> Result<Se3, GeomError> {
    const METHOD: &str = "refine_pose_with_rays";
    check_pairs(METHOD, point_bearings.len(), points.len(), 0)?;
    check_pairs(METHOD, ray_bearings.len(), rays.len(), 0)?;
    check_pairs(METHOD, point_bearings.len() + ray_bearings.len(), points.len() + rays.len(), 3)?;
    let ray_ends = rays.iter().flat_map(|r| [&r.origin, &r.direction]);
    check_finite(METHOD, point_bearings.iter().chain(points).chain(ray_bearings).chain(ray_ends))?;
    if threshold.is_nan() || threshold <= 0.0 {
        return Err(GeomError::InvalidParameter {
            method: METHOD,
            name: "threshold",
            requirement: "positive",
        });
    }
    let tau2 = threshold * threshold;
    let frames: Vec<[Vector3<f64>; 3]> = point_bearings.iter().map(tangent_frame).collect();
    let unit_rays: Vec<Vector3<f64>> = ray_bearings.iter().map(|b| b.normalize()).collect();
    // Every residual, `None` where undefined.
    let residuals = |pose: &Se3| -> Vec<Option<f64>> {
        let point_terms = frames.iter().zip(points).flat_map(|([b, e1, e2], x)| {
            let r = tangent_residual(&pose.act(x), b, e1, e2).map(|(r, _)| r);
            [r.map(|r| r.x), r.map(|r| r.y)]
        });
        let ray_terms = unit_rays.iter().zip(rays).map(|(b, ray)| ray_residual(pose, b, ray));
        point_terms.chain(ray_terms).collect()
    };
    let cost = |r: &[Option<f64>]| r.iter().map(|r| r.map_or(tau2, |r| (r * r).min(tau2))).sum::<f64>();
    let mut current = *pose;
    let mut r = residuals(&current);
    let mut current_cost = cost(&r);
    let mut damping = Damping::new();
    const H: f64 = 1e-7;
    for _ in 0..max_iterations {
        // Normal equations of the residuals inside the truncation.
        let columns: Vec<Vec<Option<f64>>> = (0..6)
            .map(|k| {
                let step = Vector6::from_fn(|i, _| if i == k { H } else { 0.0 });
                let (plus, minus) =
                    (residuals(&(Se3::exp(&step) * current)), residuals(&(Se3::exp(&-step) * current)));
                plus.iter().zip(&minus).map(|(p, m)| Some((p.as_ref()? - m.as_ref()?) / (2.0 * H))).collect()
            })
            .collect();
        let (mut h, mut g) = (Matrix6::zeros(), Vector6::zeros());
        for (i, ri) in r.iter().enumerate() {
            let Some(ri) = ri.filter(|ri| ri * ri < tau2) else { continue };
            let Some(j) = (0..6).map(|k| columns[k][i]).collect::<Option<Vec<f64>>>() else { continue };
            let j = Vector6::from_column_slice(&j);
            h += j * j.transpose();
            g += j * ri;
        }
        let Some(step) = damping.step(&h, &g) else { break };
        let candidate = Se3::exp(&step) * current;
        let rc = residuals(&candidate);
        let c = cost(&rc);
        if c < current_cost {
            let converged = (current_cost - c) <= 1e-14 * current_cost || step.norm() < 1e-12;
            (current, r, current_cost) = (candidate, rc, c);
            damping.accepted();
            if converged {
                break;
            }
        } else if !damping.rejected() {
            break;
        }
    }
    Ok(current)
}

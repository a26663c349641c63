//! Levenberg–Marquardt refinement of a relative pose on the spherical Sampson error: least
//! squares, or the truncated quadratic `Σ min(r², τ²)` that robust local optimization uses.

use crate::bearing::tangent_basis;
use crate::error::{check_finite, check_pairs};
use crate::lie::{hat, so3_exp, Se3};
use crate::linalg::Damping;
use crate::GeomError;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// First-order angular distance (radians) of a unit bearing pair to the epipolar geometry `E`:
/// `b2ᵀ E b1 / √(|P₁ Eᵀ b2|² + |P₂ E b1|²)`, with `Pᵢ` projecting onto the tangent plane of `bᵢ`;
/// valid for any bearings (fisheye included).
pub fn spherical_sampson(e: &Matrix3<f64>, b1: &Vector3<f64>, b2: &Vector3<f64>) -> f64 {
    let (n2, n1) = (e * b1, e.transpose() * b2);
    let c = b2.dot(&n2);
    let g1 = n1 - b1 * b1.dot(&n1);
    let g2 = n2 - b2 * b2.dot(&n2);
    let d = (g1.norm_squared() + g2.norm_squared()).sqrt();
    if d == 0.0 {
        return if c == 0.0 { 0.0 } else { f64::INFINITY };
    }
    c / d
}

fn essential(pose: &Se3) -> Matrix3<f64> {
    hat(&pose.translation) * pose.rotation.to_rotation_matrix().into_inner()
}

/// Refines `cam2_from_cam1` (unit translation kept) minimizing the squared spherical Sampson
/// errors of the unit bearing pairs, for at most `max_iterations` LM iterations; needs ≥ 5 pairs.
pub fn refine_relative_pose(
    pose: &Se3,
    b1: &[Vector3<f64>],
    b2: &[Vector3<f64>],
    max_iterations: usize,
) -> Result<Se3, GeomError> {
    levenberg_marquardt("refine_relative_pose", pose, b1, b2, max_iterations, f64::INFINITY)
}

/// Like [`refine_relative_pose`], but minimizes the truncated quadratic `Σ min(r², τ²)` of the
/// spherical Sampson errors `r` (radians) with `τ = threshold`: pairs farther than `τ` from
/// the current epipolar geometry do not pull on it, and pairs join or leave as it moves.
pub fn refine_relative_pose_truncated(
    pose: &Se3,
    b1: &[Vector3<f64>],
    b2: &[Vector3<f64>],
    threshold: f64,
    max_iterations: usize,
) -> Result<Se3, GeomError> {
    const METHOD: &str = "refine_relative_pose_truncated";
    if threshold.is_nan() || threshold <= 0.0 {
        return Err(GeomError::InvalidParameter {
            method: METHOD,
            name: "threshold",
            requirement: "positive",
        });
    }
    levenberg_marquardt(METHOD, pose, b1, b2, max_iterations, threshold * threshold)
}

/// LM on `Σ min(r², truncation)` (`truncation = ∞` for least squares).
fn levenberg_marquardt(
    method: &'static str,
    pose: &Se3,
    b1: &[Vector3<f64>],
    b2: &[Vector3<f64>],
    max_iterations: usize,
    truncation: f64,
) -> Result<Se3, GeomError> {
    check_pairs(method, b1.len(), b2.len(), 5)?;
    check_finite(method, b1.iter().chain(b2))?;
    if pose.translation.norm() == 0.0 {
        return Err(GeomError::ZeroBaseline { method });
    }
    let cost = |p: &Se3| -> f64 {
        let e = essential(p);
        b1.iter().zip(b2).map(|(a, b)| spherical_sampson(&e, a, b).powi(2).min(truncation)).sum()
    };
    let mut current = Se3::new(pose.rotation, pose.translation.normalize());
    let mut current_cost = cost(&current);
    let mut damping = Damping::new();
    for _ in 0..max_iterations {
        // Exact Jacobian of r = c/d w.r.t. [ω (left rotation), two tangent directions of t].
        let e = essential(&current);
        let (t1, t2) = tangent_basis(&current.translation);
        let t = current.translation;
        let r_mat = current.rotation.to_rotation_matrix().into_inner();
        let d_e: [Matrix3<f64>; 5] = [
            hat(&t) * hat(&Vector3::x()) * r_mat,
            hat(&t) * hat(&Vector3::y()) * r_mat,
            hat(&t) * hat(&Vector3::z()) * r_mat,
            hat(&t1) * r_mat,
            hat(&t2) * r_mat,
        ];
        let mut h = SMatrix::<f64, 5, 5>::zeros();
        let mut g = SVector::<f64, 5>::zeros();
        for (a, b) in b1.iter().zip(b2) {
            let (n2, n1) = (e * a, e.transpose() * b);
            let c = b.dot(&n2);
            let g1 = n1 - a * a.dot(&n1);
            let g2 = n2 - b * b.dot(&n2);
            let d = (g1.norm_squared() + g2.norm_squared()).sqrt();
            if d == 0.0 {
                continue;
            }
            let r = c / d;
            if r * r >= truncation || r.is_nan() {
                continue;
            }
            let j = SVector::<f64, 5>::from_fn(|k, _| {
                let u = d_e[k] * a;
                let v = d_e[k].transpose() * b;
                let dc = b.dot(&u);
                let dg1 = v - a * a.dot(&v);
                let dg2 = u - b * b.dot(&u);
                let dd = (g1.dot(&dg1) + g2.dot(&dg2)) / d;
                dc / d - c * dd / (d * d)
            });
            h += j * j.transpose();
            g += j * r;
        }
        let Some(step) = damping.step(&h, &g) else { break };
        let rotation = so3_exp(&Vector3::new(step[0], step[1], step[2])) * current.rotation;
        let translation = (t + t1 * step[3] + t2 * step[4]).normalize();
        let candidate = Se3::new(rotation, translation);
        let candidate_cost = cost(&candidate);
        if candidate_cost < current_cost {
            let converged = current_cost - candidate_cost <= 1e-12 * current_cost || step.norm() < 1e-12;
            (current, current_cost) = (candidate, candidate_cost);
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

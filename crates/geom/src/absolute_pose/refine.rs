//! Levenberg–Marquardt refinement of a `cam_from_world` pose on bearing residuals.

use crate::bearing::{tangent_frame, tangent_residual};
use crate::error::{check_finite, check_pairs};
use crate::lie::{hat, Se3};
use crate::linalg::Damping;
use crate::GeomError;
use nalgebra::{Matrix6, Vector3, Vector6};

/// Refines `pose` minimizing the squared tangent-plane residuals of all correspondences by
/// Levenberg–Marquardt with left perturbations `exp([ω; v]) ∘ pose`, for at most `max_iterations`
/// iterations. Needs ≥ 3 correspondences with the points in front of the start pose.
pub fn refine_pose(
    pose: &Se3,
    bearings: &[Vector3<f64>],
    points: &[Vector3<f64>],
    max_iterations: usize,
) -> Result<Se3, GeomError> {
    const METHOD: &str = "refine_pose";
    check_pairs(METHOD, bearings.len(), points.len(), 3)?;
    check_finite(METHOD, bearings.iter().chain(points))?;
    let frames: Vec<[Vector3<f64>; 3]> = bearings.iter().map(tangent_frame).collect();
    // Cost, and normal equations when requested; `None` if a point falls behind the camera.
    let evaluate = |pose: &Se3, normal: bool| -> Option<(f64, Matrix6<f64>, Vector6<f64>)> {
        let mut h = Matrix6::zeros();
        let mut g = Vector6::zeros();
        let mut cost = 0.0;
        for ([b, e1, e2], x) in frames.iter().zip(points) {
            let p = pose.act(x);
            let (r, jp) = tangent_residual(&p, b, e1, e2)?;
            cost += r.norm_squared();
            if normal {
                let mut j = nalgebra::Matrix2x6::zeros();
                j.fixed_view_mut::<2, 3>(0, 0).copy_from(&(jp * -hat(&p)));
                j.fixed_view_mut::<2, 3>(0, 3).copy_from(&jp);
                h += j.transpose() * j;
                g += j.transpose() * r;
            }
        }
        Some((cost, h, g))
    };
    let Some((mut cost, mut h, mut g)) = evaluate(pose, true) else {
        return Err(GeomError::PointAtInfinity { method: METHOD });
    };
    let mut current = *pose;
    let mut damping = Damping::new();
    for _ in 0..max_iterations {
        let Some(step) = damping.step(&h, &g) else { break };
        let candidate = Se3::exp(&step) * current;
        match evaluate(&candidate, false) {
            Some((c, _, _)) if c < cost => {
                let converged = (cost - c) <= 1e-14 * cost || step.norm() < 1e-12;
                current = candidate;
                (cost, h, g) = evaluate(&current, true).expect("just evaluated");
                damping.accepted();
                if converged {
                    break;
                }
            }
            _ if !damping.rejected() => break,
            _ => {}
        }
    }
    Ok(current)
}

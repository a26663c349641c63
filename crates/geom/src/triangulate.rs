//! Triangulation of world points from bearings (unit rays in camera frames) and
//! `cam_from_world` poses: midpoint, optimal two-view (Lindstrom, and angular for fisheye),
//! multi-view DLT with Gauss–Newton refinement, and the usual acceptance checks.

use crate::bearing::{angle_between, tangent_basis, tangent_residual};
use crate::camera::Camera;
use crate::error::{check_finite, check_pairs};
use crate::lie::{hat, Se3};
use crate::GeomError;
use nalgebra::{Matrix2, Matrix3, Matrix4, Vector2, Vector3};

fn check_two_view(
    method: &'static str,
    pose1: &Se3,
    b1: &Vector3<f64>,
    pose2: &Se3,
    b2: &Vector3<f64>,
) -> Result<(), GeomError> {
    check_finite(method, [b1, b2, &pose1.translation, &pose2.translation])?;
    if b1.norm() == 0.0 || b2.norm() == 0.0 {
        return Err(GeomError::Degenerate { method, reason: "zero-length bearing" });
    }
    if (pose1.centre() - pose2.centre()).norm() <= 1e-12 * (1.0 + pose1.centre().norm()) {
        return Err(GeomError::ZeroBaseline { method });
    }
    Ok(())
}

/// Relative pose `cam2_from_cam1`.
fn relative(pose1: &Se3, pose2: &Se3) -> Se3 {
    *pose2 * pose1.inverse()
}

/// Depths `(d1, d2)` with `d1 R r1 + t = d2 r2` for rays `r1` (camera 1) and `r2` (camera 2) of
/// the relative pose `cam2_from_cam1 = (R, t)`, by least squares (exact for coplanar rays).
pub(crate) fn ray_depths(rel: &Se3, r1: &Vector3<f64>, r2: &Vector3<f64>) -> Option<(f64, f64)> {
    let a = rel.rotation * r1;
    // Minimize |d1 a − d2 r2 + t|².
    let m = Matrix2::new(a.dot(&a), -a.dot(r2), -a.dot(r2), r2.dot(r2));
    let rhs = Vector2::new(-a.dot(&rel.translation), r2.dot(&rel.translation));
    let det = m.determinant();
    if det <= 1e-14 * m[(0, 0)] * m[(1, 1)] {
        return None;
    }
    let d = m.try_inverse()? * rhs;
    Some((d.x, d.y))
}

fn in_front(method: &'static str, depths: Option<(f64, f64)>) -> Result<(f64, f64), GeomError> {
    match depths {
        Some((d1, d2)) if d1 > 0.0 && d2 > 0.0 && d1.is_finite() && d2.is_finite() => Ok((d1, d2)),
        _ => Err(GeomError::PointAtInfinity { method }),
    }
}

/// Midpoint of the common perpendicular of the two rays (world frame). Fails on a zero
/// baseline, parallel rays or a point behind either camera.
pub fn triangulate_midpoint(
    pose1: &Se3,
    b1: &Vector3<f64>,
    pose2: &Se3,
    b2: &Vector3<f64>,
) -> Result<Vector3<f64>, GeomError> {
    const METHOD: &str = "triangulate_midpoint";
    check_two_view(METHOD, pose1, b1, pose2, b2)?;
    let rel = relative(pose1, pose2);
    let (d1, d2) = in_front(METHOD, ray_depths(&rel, b1, b2))?;
    // Midpoint in camera-2 coordinates, then to the world.
    let p2 = 0.5 * ((rel.rotation * b1) * d1 + rel.translation + b2 * d2);
    Ok(pose2.inverse().act(&p2))
}

/// Optimal two-view triangulation minimizing the squared reprojection error on the normalized
/// image planes `z = 1` (Lindstrom 2010, iterated to convergence). Both bearings need `z > 0`;
/// for wide fisheye rays use [`triangulate_angular`].
pub fn triangulate_optimal(
    pose1: &Se3,
    b1: &Vector3<f64>,
    pose2: &Se3,
    b2: &Vector3<f64>,
) -> Result<Vector3<f64>, GeomError> {
    const METHOD: &str = "triangulate_optimal";
    check_two_view(METHOD, pose1, b1, pose2, b2)?;
    if b1.z <= 1e-9 * b1.norm() || b2.z <= 1e-9 * b2.norm() {
        return Err(GeomError::Degenerate {
            method: METHOD,
            reason: "bearing not in front of the image plane",
        });
    }
    let rel = relative(pose1, pose2);
    let e = hat(&rel.translation) * rel.rotation.to_rotation_matrix().into_inner();
    let x1 = b1 / b1.z;
    let x2 = b2 / b2.z;
    // Constraint x2ᵀ E x1 = 0 with corrections δ1, δ2 in the image planes.
    let e2x2 = e.fixed_view::<2, 2>(0, 0).into_owned();
    let n1 = (e.transpose() * x2).xy();
    let n2 = (e * x1).xy();
    let c = x2.dot(&(e * x1));
    let (mut d1, mut d2) = (Vector2::zeros(), Vector2::zeros());
    for _ in 0..5 {
        let k1 = n1 - e2x2.transpose() * d2;
        let k2 = n2 - e2x2 * d1;
        // c − λ (n1·k1 + n2·k2) + λ² k2ᵀ Ẽ k1 = 0, smallest root in stable form.
        let a = k2.dot(&(e2x2 * k1));
        let b = n1.dot(&k1) + n2.dot(&k2);
        let disc = (b * b - 4.0 * a * c).max(0.0);
        let denom = b + b.signum() * disc.sqrt();
        let lambda = if denom == 0.0 { 0.0 } else { 2.0 * c / denom };
        let (new1, new2) = (k1 * lambda, k2 * lambda);
        let change = (new1 - d1).norm() + (new2 - d2).norm();
        (d1, d2) = (new1, new2);
        if change <= 1e-15 * (1.0 + x1.norm()) {
            break;
        }
    }
    let r1 = Vector3::new(x1.x - d1.x, x1.y - d1.y, 1.0);
    let r2 = Vector3::new(x2.x - d2.x, x2.y - d2.y, 1.0);
    let (depth1, _) = in_front(METHOD, ray_depths(&rel, &r1, &r2))?;
    Ok(pose1.inverse().act(&(r1 * depth1)))
}

/// Two-view triangulation minimizing the sum of squared sines of the angles between the
/// bearings and the corrected, coplanar rays (optimal in angle; valid for any bearing, so for
/// fisheye rays beyond 90°).
pub fn triangulate_angular(
    pose1: &Se3,
    b1: &Vector3<f64>,
    pose2: &Se3,
    b2: &Vector3<f64>,
) -> Result<Vector3<f64>, GeomError> {
    const METHOD: &str = "triangulate_angular";
    check_two_view(METHOD, pose1, b1, pose2, b2)?;
    let rel = relative(pose1, pose2);
    let f1 = (rel.rotation * b1).normalize();
    let f2 = b2.normalize();
    // The epipolar plane contains the baseline t; its normal n ⊥ t minimizes (n·f1)² + (n·f2)².
    let (e1, e2) = tangent_basis(&rel.translation);
    let m = f1 * f1.transpose() + f2 * f2.transpose();
    let q = Matrix2::new(e1.dot(&(m * e1)), e1.dot(&(m * e2)), e2.dot(&(m * e1)), e2.dot(&(m * e2)));
    let eig = q.symmetric_eigen();
    let k = eig.eigenvalues.imin();
    let n = (e1 * eig.eigenvectors[(0, k)] + e2 * eig.eigenvectors[(1, k)]).normalize();
    let g1 = f1 - n * n.dot(&f1);
    let g2 = f2 - n * n.dot(&f2);
    let rel_aligned = Se3::new(nalgebra::UnitQuaternion::identity(), rel.translation);
    let (depth1, _) = in_front(METHOD, ray_depths(&rel_aligned, &g1, &g2))?;
    Ok(pose2.inverse().act(&(g1 * depth1 + rel.translation)))
}

/// Multi-view triangulation: linear DLT on the bearing constraints `b × (R X + t) = 0`
/// (conditioned by the camera-centre spread), then Gauss–Newton on the tangent-plane angular
/// errors. Needs ≥ 2 views with distinct centres; fails for points at infinity or behind a view.
pub fn triangulate_multiview(poses: &[Se3], bearings: &[Vector3<f64>]) -> Result<Vector3<f64>, GeomError> {
    const METHOD: &str = "triangulate_multiview";
    check_pairs(METHOD, poses.len(), bearings.len(), 2)?;
    check_finite(METHOD, bearings.iter().chain(poses.iter().map(|p| &p.translation)))?;
    let centres: Vec<Vector3<f64>> = poses.iter().map(Se3::centre).collect();
    let mean = centres.iter().sum::<Vector3<f64>>() / centres.len() as f64;
    let spread = centres.iter().map(|c| (c - mean).norm()).sum::<f64>() / centres.len() as f64;
    if spread <= 1e-12 * (1.0 + mean.norm()) {
        return Err(GeomError::ZeroBaseline { method: METHOD });
    }
    // World X = mean + spread·Y; accumulate AᵀA of the 4-column system in Y.
    let mut ata = Matrix4::zeros();
    for (pose, b) in poses.iter().zip(bearings) {
        let r = pose.rotation.to_rotation_matrix().into_inner();
        let t = (r * mean + pose.translation) / spread;
        let skew = hat(&b.normalize());
        let mut p = nalgebra::Matrix3x4::zeros();
        p.fixed_view_mut::<3, 3>(0, 0).copy_from(&(skew * r));
        p.fixed_view_mut::<3, 1>(0, 3).copy_from(&(skew * t));
        ata += p.transpose() * p;
    }
    let eig = ata.symmetric_eigen();
    let h = eig.eigenvectors.column(eig.eigenvalues.imin()).into_owned();
    if h[3].abs() <= 1e-12 * h.norm() {
        return Err(GeomError::PointAtInfinity { method: METHOD });
    }
    let linear = mean + h.xyz() * (spread / h[3]);
    let refined = refine_point(poses, bearings, &linear)?;
    for (pose, b) in poses.iter().zip(bearings) {
        if depth_along(pose, b, &refined) <= 0.0 {
            return Err(GeomError::PointAtInfinity { method: METHOD });
        }
    }
    Ok(refined)
}

/// Gauss–Newton refinement of a world point minimizing the squared tangent-plane angular errors
/// to the bearings; returns the start when it is already optimal.
pub fn refine_point(
    poses: &[Se3],
    bearings: &[Vector3<f64>],
    start: &Vector3<f64>,
) -> Result<Vector3<f64>, GeomError> {
    const METHOD: &str = "refine_point";
    check_pairs(METHOD, poses.len(), bearings.len(), 2)?;
    check_finite(METHOD, [start])?;
    let bases: Vec<(Vector3<f64>, Vector3<f64>, Vector3<f64>)> = bearings
        .iter()
        .map(|b| {
            let (e1, e2) = tangent_basis(b);
            (b.normalize(), e1, e2)
        })
        .collect();
    let cost_and_step = |x: &Vector3<f64>| {
        let mut h = Matrix3::zeros();
        let mut g = Vector3::zeros();
        let mut cost = 0.0;
        for (pose, (b, e1, e2)) in poses.iter().zip(&bases) {
            let (res, jp) = tangent_residual(&pose.act(x), b, e1, e2)?;
            let j = jp * pose.rotation.to_rotation_matrix().into_inner();
            h += j.transpose() * j;
            g += j.transpose() * res;
            cost += res.norm_squared();
        }
        let step = h.cholesky().map(|c| c.solve(&g));
        Some((cost, step))
    };
    let mut x = *start;
    let Some((mut cost, mut step)) = cost_and_step(&x) else {
        return Err(GeomError::PointAtInfinity { method: METHOD });
    };
    for _ in 0..10 {
        let Some(dx) = step else { break };
        let candidate = x - dx;
        match cost_and_step(&candidate) {
            Some((c, s)) if c <= cost => {
                let done = dx.norm() <= 1e-12 * (1.0 + x.norm());
                (x, cost, step) = (candidate, c, s);
                if done {
                    break;
                }
            }
            _ => break,
        }
    }
    Ok(x)
}

/// Triangulation angle (radians) at world point `x` between the rays to the two camera centres.
pub fn triangulation_angle(pose1: &Se3, pose2: &Se3, x: &Vector3<f64>) -> f64 {
    angle_between(&(pose1.centre() - x), &(pose2.centre() - x))
}

/// Depth of world point `x` along a view's bearing: `(R x + t)·b̂` (positive in front).
pub fn depth_along(pose: &Se3, bearing: &Vector3<f64>, x: &Vector3<f64>) -> f64 {
    pose.act(x).dot(&bearing.normalize())
}

/// Angle (radians) between a view's bearing and the ray to world point `x`.
pub fn angular_error(pose: &Se3, bearing: &Vector3<f64>, x: &Vector3<f64>) -> f64 {
    angle_between(&pose.act(x), bearing)
}

/// Reprojection error in pixels of world point `x` against an observed pixel; `None` when the
/// point does not project (behind a pinhole camera, outside the model's range).
pub fn reprojection_error(
    camera: &Camera,
    pose: &Se3,
    x: &Vector3<f64>,
    observed: &Vector2<f64>,
) -> Option<f64> {
    camera.project(&pose.act(x)).map(|p| (p - observed).norm())
}

//! P3P by Lambda Twist (Persson & Nordberg, ECCV 2018): the depth constraints form a pencil of
//! conics whose degenerate member splits into two lines; each line gives a quadratic in the
//! depth ratio.

use crate::error::check_finite;
use crate::lie::Se3;
use crate::GeomError;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Eigenvector of the symmetric `m` for eigenvalue `sigma`: the largest cross product of two
/// rows of `m − σI`.
fn eigenvector(m: &Matrix3<f64>, sigma: f64) -> Vector3<f64> {
    let a = m - Matrix3::identity() * sigma;
    let rows = [a.row(0).transpose(), a.row(1).transpose(), a.row(2).transpose()];
    let candidates = [rows[0].cross(&rows[1]), rows[0].cross(&rows[2]), rows[1].cross(&rows[2])];
    let best = candidates.iter().max_by(|x, y| x.norm_squared().total_cmp(&y.norm_squared())).expect("three");
    best.normalize()
}

/// Newton refinement of the depths on `λi² + λj² − 2 bij λi λj = aij`.
fn refine_depths(l: &mut Vector3<f64>, a: &[f64; 3], b: &[f64; 3]) {
    // Pairs (0,1), (0,2), (1,2) with a = [a12, a13, a23], b = [b12, b13, b23].
    for _ in 0..5 {
        let f = Vector3::new(
            l[0] * l[0] + l[1] * l[1] - 2.0 * b[0] * l[0] * l[1] - a[0],
            l[0] * l[0] + l[2] * l[2] - 2.0 * b[1] * l[0] * l[2] - a[1],
            l[1] * l[1] + l[2] * l[2] - 2.0 * b[2] * l[1] * l[2] - a[2],
        );
        if f.amax() <= 1e-14 * (a[0] + a[1] + a[2]) {
            return;
        }
        let j = Matrix3::new(
            2.0 * (l[0] - b[0] * l[1]),
            2.0 * (l[1] - b[0] * l[0]),
            0.0,
            2.0 * (l[0] - b[1] * l[2]),
            0.0,
            2.0 * (l[2] - b[1] * l[0]),
            0.0,
            2.0 * (l[1] - b[2] * l[2]),
            2.0 * (l[2] - b[2] * l[1]),
        );
        match j.lu().solve(&f) {
            Some(step) if step.iter().all(|v| v.is_finite()) => *l -= step,
            _ => return,
        }
    }
}

/// All poses (up to four) with the three bearings `b` pointing at world points `x`
/// (positive depths). Fails on collinear or coincident world points and non-finite input.
pub fn p3p(b: &[Vector3<f64>; 3], x: &[Vector3<f64>; 3]) -> Result<Vec<Se3>, GeomError> {
    const METHOD: &str = "p3p";
    check_finite(METHOD, b.iter().chain(x))?;
    let y: [Vector3<f64>; 3] = [b[0].normalize(), b[1].normalize(), b[2].normalize()];
    let (d12, d13, d23) = (x[0] - x[1], x[0] - x[2], x[1] - x[2]);
    let world = Matrix3::from_columns(&[d12, d13, d12.cross(&d13)]);
    let Some(world_inv) =
        world.try_inverse().filter(|_| d12.cross(&d13).norm() > 1e-10 * d12.norm() * d13.norm())
    else {
        return Err(GeomError::Degenerate {
            method: METHOD,
            reason: "world points are collinear or coincident",
        });
    };
    let a = [d12.norm_squared(), d13.norm_squared(), d23.norm_squared()];
    let bb = [y[0].dot(&y[1]), y[0].dot(&y[2]), y[1].dot(&y[2])];
    let [a12, a13, a23] = a;
    let [b12, b13, b23] = bb;
    // Homogeneous quadratic forms Λᵀ D Λ = 0 eliminating the distances.
    let d1 = Matrix3::new(a23, -a23 * b12, 0.0, -a23 * b12, a23 - a12, a12 * b23, 0.0, a12 * b23, -a12);
    let d2 = Matrix3::new(a23, 0.0, -a23 * b13, 0.0, -a13, a13 * b23, -a23 * b13, a13 * b23, a23 - a13);
    let cofactor = |m: &Matrix3<f64>| {
        Matrix3::from_columns(&[
            m.column(1).cross(&m.column(2)),
            m.column(2).cross(&m.column(0)),
            m.column(0).cross(&m.column(1)),
        ])
    };
    let (c1m, c2m) = (cofactor(&d1), cofactor(&d2));
    // det(D1 + γ D2) = c3 γ³ + c2 γ² + c1 γ + c0.
    let c3 = d2.column(0).dot(&c2m.column(0));
    let c2 = d1.component_mul(&c2m).sum();
    let c1 = d2.component_mul(&c1m).sum();
    let c0 = d1.column(0).dot(&c1m.column(0));
    let (roots, n) = crate::poly::solve_cubic(c3, c2, c1, c0);
    if n == 0 {
        return Ok(Vec::new());
    }
    let d0 = d1 + d2 * roots[0];
    // D0 has eigenvalues σ1, σ2 (opposite signs) and 0: Λᵀ D0 Λ = σ1 (e1·Λ)² + σ2 (e2·Λ)².
    let p1 = -d0.trace();
    let p0 = d0[(0, 0)] * d0[(1, 1)] + d0[(0, 0)] * d0[(2, 2)] + d0[(1, 1)] * d0[(2, 2)]
        - d0[(0, 1)].powi(2)
        - d0[(0, 2)].powi(2)
        - d0[(1, 2)].powi(2);
    let disc = (0.25 * p1 * p1 - p0).max(0.0).sqrt();
    let (mut s1, mut s2) = (-0.5 * p1 + disc, -0.5 * p1 - disc);
    if s1.abs() < s2.abs() {
        std::mem::swap(&mut s1, &mut s2);
    }
    if s1 == 0.0 || s2 / s1 > 0.0 {
        return Ok(Vec::new());
    }
    let (e1, e2) = (eigenvector(&d0, s1), eigenvector(&d0, s2));
    let s = (-s2 / s1).sqrt();
    let mut out = Vec::with_capacity(4);
    for sign in [1.0, -1.0] {
        // The line u·Λ = 0.
        let u = e1 - e2 * (sign * s);
        let (depths, count) = depths_on_line(&u, &a, &bb);
        for &depth in &depths[..count] {
            let mut l = depth;
            refine_depths(&mut l, &a, &bb);
            if l.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
                continue;
            }
            let v1 = y[0] * l[0] - y[1] * l[1];
            let v2 = y[0] * l[0] - y[2] * l[2];
            let r = Matrix3::from_columns(&[v1, v2, v1.cross(&v2)]) * world_inv;
            let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
            let translation = y[0] * l[0] - rotation * x[0];
            out.push(Se3::new(rotation, translation));
        }
    }
    Ok(out)
}

/// Positive depth triples on the plane `u·Λ = 0` satisfying the distance constraints.
fn depths_on_line(u: &Vector3<f64>, a: &[f64; 3], b: &[f64; 3]) -> ([Vector3<f64>; 2], usize) {
    let [a12, a13, a23] = *a;
    let [b12, b13, b23] = *b;
    let mut out = [Vector3::zeros(); 2];
    let mut count = 0;
    if u[0].abs() >= u[1].abs() {
        if u[0] == 0.0 {
            return (out, 0);
        }
        // λ1 = w0 λ2 + w1 λ3, τ = λ3/λ2, from a13·E12 − a12·E13 = 0; scale from E23.
        let (w0, w1) = (-u[1] / u[0], -u[2] / u[0]);
        let qa = (a13 - a12) * w1 * w1 + 2.0 * a12 * b13 * w1 - a12;
        let qb = 2.0 * (a13 - a12) * w0 * w1 - 2.0 * a13 * b12 * w1 + 2.0 * a12 * b13 * w0;
        let qc = (a13 - a12) * w0 * w0 - 2.0 * a13 * b12 * w0 + a13;
        let (taus, n) = crate::poly::solve_quadratic(qa, qb, qc);
        for &tau in &taus[..n] {
            let denom = tau * (tau - 2.0 * b23) + 1.0;
            if tau > 0.0 && denom > 0.0 {
                let l2 = (a23 / denom).sqrt();
                let l3 = tau * l2;
                out[count] = Vector3::new(w0 * l2 + w1 * l3, l2, l3);
                count += 1;
            }
        }
    } else {
        // λ2 = w0 λ1 + w1 λ3, τ = λ3/λ1, from the same combination; scale from E13.
        let (w0, w1) = (-u[0] / u[1], -u[2] / u[1]);
        let qa = a13 * w1 * w1 - a12;
        let qb = 2.0 * a13 * (w0 * w1 - b12 * w1) + 2.0 * a12 * b13;
        let qc = a13 * (1.0 + w0 * w0 - 2.0 * b12 * w0) - a12;
        let (taus, n) = crate::poly::solve_quadratic(qa, qb, qc);
        for &tau in &taus[..n] {
            let denom = tau * (tau - 2.0 * b13) + 1.0;
            if tau > 0.0 && denom > 0.0 {
                let l1 = (a13 / denom).sqrt();
                let l3 = tau * l1;
                out[count] = Vector3::new(l1, w0 * l1 + w1 * l3, l3);
                count += 1;
            }
        }
    }
    (out, count)
}

//! EPnP (Lepetit, Moreno-Noguer & Fua, IJCV 2009) on bearings: world points are written in
//! barycentric coordinates of 4 (or, for planar scenes, 3) control points whose camera
//! coordinates span a small null space fixed by the control-point distances.

use crate::align::umeyama;
use crate::bearing::{tangent_basis, tangent_residual};
use crate::error::{check_finite, check_pairs};
use crate::lie::Se3;
use crate::GeomError;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// Pose `cam_from_world` from ≥ 4 bearing–point correspondences (planar or general scenes),
/// the best of the 1–4-dimensional null-space solutions after Gauss–Newton on the distances.
pub fn epnp(bearings: &[Vector3<f64>], points: &[Vector3<f64>]) -> Result<Se3, GeomError> {
    const METHOD: &str = "epnp";
    check_pairs(METHOD, bearings.len(), points.len(), 4)?;
    check_finite(METHOD, bearings.iter().chain(points))?;
    let n = points.len();
    let centroid = points.iter().sum::<Vector3<f64>>() / n as f64;
    let mut scatter = Matrix3::zeros();
    for p in points {
        scatter += (p - centroid) * (p - centroid).transpose();
    }
    let eig = scatter.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let top = eig.eigenvalues[order[0]];
    if top <= 0.0 || eig.eigenvalues[order[1]] <= 1e-12 * top {
        return Err(GeomError::Degenerate {
            method: METHOD,
            reason: "world points are collinear or coincident",
        });
    }
    let planar = eig.eigenvalues[order[2]] <= 1e-10 * top;
    let axes: Vec<Vector3<f64>> = order[..if planar { 2 } else { 3 }]
        .iter()
        .map(|&i| eig.eigenvectors.column(i).into_owned() * (eig.eigenvalues[i] / n as f64).sqrt())
        .collect();
    let k = axes.len() + 1;
    let mut controls = vec![centroid];
    controls.extend(axes.iter().map(|a| centroid + a));
    // Barycentric coordinates: X = c0 + Σ a_i axis_i, α = [1 − Σ a_i, a_1, ...].
    let alphas: Vec<Vec<f64>> = points
        .iter()
        .map(|p| {
            let d = p - centroid;
            let a: Vec<f64> = axes.iter().map(|axis| axis.dot(&d) / axis.norm_squared()).collect();
            std::iter::once(1.0 - a.iter().sum::<f64>()).chain(a).collect()
        })
        .collect();
    // MᵀM of the 2n × 3k system e·(Σ α_j c_j) = 0 for both tangent directions e of each bearing.
    let mut mtm = DMatrix::<f64>::zeros(3 * k, 3 * k);
    let mut row = DVector::<f64>::zeros(3 * k);
    for (b, alpha) in bearings.iter().zip(&alphas) {
        let (e1, e2) = tangent_basis(b);
        for e in [e1, e2] {
            for (j, &a) in alpha.iter().enumerate() {
                row.fixed_rows_mut::<3>(3 * j).copy_from(&(e * a));
            }
            mtm.syger(1.0, &row, &row, 1.0);
        }
    }
    let eig = mtm.symmetric_eigen();
    let mut idx: Vec<usize> = (0..3 * k).collect();
    idx.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let max_dims = if planar { 3 } else { 4 };
    let kernel: Vec<DVector<f64>> =
        idx[..max_dims].iter().map(|&i| eig.eigenvectors.column(i).into_owned()).collect();
    let pairs: Vec<(usize, usize)> = (0..k).flat_map(|a| (a + 1..k).map(move |b| (a, b))).collect();
    let rho: Vec<f64> = pairs.iter().map(|&(a, b)| (controls[a] - controls[b]).norm_squared()).collect();
    // Control-point differences of each kernel vector per pair.
    let diffs: Vec<Vec<Vector3<f64>>> = kernel
        .iter()
        .map(|v| {
            pairs
                .iter()
                .map(|&(a, b)| v.fixed_rows::<3>(3 * a).into_owned() - v.fixed_rows::<3>(3 * b).into_owned())
                .collect()
        })
        .collect();
    let frames: Vec<_> = bearings.iter().map(|b| (b.normalize(), tangent_basis(b))).collect();
    let mut best: Option<(f64, Se3)> = None;
    let mut previous_betas: Vec<f64> = Vec::new();
    for dims in 1..=max_dims {
        let mut betas = linearized_betas(&diffs[..dims], &rho).unwrap_or_else(|| {
            let mut b = previous_betas.clone();
            b.resize(dims, 0.0);
            b
        });
        gauss_newton_betas(&mut betas, &diffs[..dims], &rho);
        previous_betas = betas.clone();
        let camera_controls: Vec<Vector3<f64>> = (0..k)
            .map(|j| {
                kernel[..dims].iter().zip(&betas).map(|(v, beta)| v.fixed_rows::<3>(3 * j) * *beta).sum()
            })
            .collect();
        let mut camera_points: Vec<Vector3<f64>> = alphas
            .iter()
            .map(|alpha| alpha.iter().zip(&camera_controls).map(|(a, c)| c * *a).sum())
            .collect();
        if camera_points.iter().zip(bearings).map(|(p, b)| p.dot(b)).sum::<f64>() < 0.0 {
            camera_points.iter_mut().for_each(|p| *p = -*p);
        }
        let Ok(sim) = umeyama(points, &camera_points, false) else { continue };
        let pose = Se3::new(sim.rotation, sim.translation);
        let cost: f64 = frames
            .iter()
            .zip(points)
            .map(|((b, (e1, e2)), x)| {
                tangent_residual(&pose.act(x), b, e1, e2).map_or(1e6, |(r, _)| r.norm_squared())
            })
            .sum();
        if best.as_ref().is_none_or(|(c, _)| cost < *c) {
            best = Some((cost, pose));
        }
    }
    best.map(|(_, pose)| pose).ok_or(GeomError::NoSolution { method: METHOD })
}

/// Betas from the linearized distance equations `Σ_ab β_a β_b (dv_a·dv_b) = ρ` when the product
/// unknowns are no more than the equations; `None` otherwise.
fn linearized_betas(diffs: &[Vec<Vector3<f64>>], rho: &[f64]) -> Option<Vec<f64>> {
    let dims = diffs.len();
    let products: Vec<(usize, usize)> = (0..dims).flat_map(|a| (a..dims).map(move |b| (a, b))).collect();
    if products.len() > rho.len() {
        return None;
    }
    let l = DMatrix::from_fn(rho.len(), products.len(), |p, c| {
        let (a, b) = products[c];
        let dot = diffs[a][p].dot(&diffs[b][p]);
        if a == b {
            dot
        } else {
            2.0 * dot
        }
    });
    let sol = l.svd(true, true).solve(&DVector::from_column_slice(rho), 1e-14).ok()?;
    // β_0 from β_00, the rest from β_0a / β_0.
    let b0 = sol[0].abs().sqrt();
    if b0 == 0.0 {
        return None;
    }
    let mut betas = vec![b0];
    betas.extend((1..dims).map(|a| sol[a] / b0));
    Some(betas)
}

/// Gauss–Newton on `|Σ β_a dv_a|² − ρ = 0` over all pairs.
fn gauss_newton_betas(betas: &mut [f64], diffs: &[Vec<Vector3<f64>>], rho: &[f64]) {
    let dims = betas.len();
    for _ in 0..10 {
        let mut j = DMatrix::<f64>::zeros(rho.len(), dims);
        let mut r = DVector::<f64>::zeros(rho.len());
        for (p, &target) in rho.iter().enumerate() {
            let d: Vector3<f64> = (0..dims).map(|a| diffs[a][p] * betas[a]).sum();
            r[p] = d.norm_squared() - target;
            for a in 0..dims {
                j[(p, a)] = 2.0 * d.dot(&diffs[a][p]);
            }
        }
        let Ok(step) = j.svd(true, true).solve(&r, 1e-14) else { return };
        for (b, s) in betas.iter_mut().zip(step.iter()) {
            *b -= s;
        }
        if step.norm() <= 1e-14 * (1.0 + betas.iter().map(|b| b.abs()).sum::<f64>()) {
            return;
        }
    }
}

//! Bundle adjustment of the map with `markerless-optim`: bearing residuals scaled to pixels
//! under a Huber loss (pixel residuals of the pinhole model when its intrinsics are refined),
//! a chosen set of variable views, and the gauge held by the first view of the initial pair
//! (constant) and the largest translation component of the second (scale).

use markerless_geom::{so3_exp, so3_log, Se3};
use markerless_optim::residuals::{BearingReprojection, PinholeReprojection, Residual};
use markerless_optim::{solve, BlockId, Loss, OptimError, Problem, SolverOptions};
use nalgebra::Vector3;

use super::state::Map;
use super::MapperOptions;

/// Pixel reprojection error of a pinhole camera whose focal lengths share one scale: blocks
/// pose `[ω, t]`, intrinsics `[s, cx, cy, k1, k2, p1, p2, k3]` with `fx = s·fx₀`, `fy = s·fy₀`
/// (the pixel aspect ratio stays as calibrated: a ring of photos pins the focal length down
/// far better than two independent ones), world point. Wraps the optimiser's
/// [`PinholeReprojection`].
struct ScaledFocalReprojection {
    inner: PinholeReprojection,
    focal: [f64; 2],
}

const SCALED_SIZES: [usize; 3] = [6, 8, 3];

impl ScaledFocalReprojection {
    /// The intrinsics block of `camera` (scale 1).
    fn block(camera: &markerless_geom::Camera) -> Vec<f64> {
        let p = camera.params();
        std::iter::once(1.0).chain(p[2..].iter().copied()).collect()
    }

    /// `[fx, fy, cx, cy, k1, k2, p1, p2, k3]` of block values `q` for base focal lengths `focal`.
    fn intrinsics(q: &[f64], focal: [f64; 2]) -> [f64; 9] {
        [q[0] * focal[0], q[0] * focal[1], q[1], q[2], q[3], q[4], q[5], q[6], q[7]]
    }
}

impl Residual for ScaledFocalReprojection {
    fn dim(&self) -> usize {
        2
    }

    fn block_sizes(&self) -> &[usize] {
        &SCALED_SIZES
    }

    fn evaluate(
        &self,
        params: &[&[f64]],
        residual: &mut [f64],
        jacobians: Option<&mut [&mut [f64]]>,
    ) -> bool {
        let k = Self::intrinsics(params[1], self.focal);
        let inner = [params[0], k.as_slice(), params[2]];
        let Some(jacobians) = jacobians else { return self.inner.evaluate(&inner, residual, None) };
        let [j_pose, j_q, j_point] = jacobians else { return false };
        let mut j_k = [0.0; 18];
        if !self.inner.evaluate(&inner, residual, Some(&mut [&mut **j_pose, &mut j_k, &mut **j_point])) {
            return false;
        }
        for row in 0..2 {
            let jk = &j_k[row * 9..row * 9 + 9];
            j_q[row * 8] = jk[0] * self.focal[0] + jk[1] * self.focal[1];
            j_q[row * 8 + 1..row * 8 + 8].copy_from_slice(&jk[2..9]);
        }
        true
    }
}

fn pose_values(p: &Se3) -> [f64; 6] {
    let w = so3_log(&p.rotation);
    [w.x, w.y, w.z, p.translation.x, p.translation.y, p.translation.z]
}

fn pose_from(v: &[f64]) -> Se3 {
    Se3::new(so3_exp(&Vector3::new(v[0], v[1], v[2])), Vector3::new(v[3], v[4], v[5]))
}

/// Adjusts the views in `variable` (registered ones) and every live landmark they observe;
/// other registered views observing those landmarks are held constant. `gauge` is the
/// initial pair `(first, second)`. With `intrinsics`, the camera's intrinsics that
/// [`MapperOptions::refine_intrinsics`] names are refined too (one block shared by every view;
/// a pinhole camera) and the observations' bearings follow. Returns the solver's final cost, or
/// `None` when there was nothing to adjust.
pub(super) fn adjust(
    map: &mut Map,
    variable: &[usize],
    gauge: (usize, usize),
    opts: &MapperOptions,
    intrinsics: bool,
) -> Result<Option<f64>, OptimError> {
    let mut is_variable = vec![false; map.views.len()];
    variable.iter().filter(|&&v| map.views[v].pose.is_some()).for_each(|&v| is_variable[v] = true);
    let mut landmarks: Vec<usize> = Vec::new();
    let mut seen = vec![false; map.landmarks.len()];
    for v in (0..map.views.len()).filter(|&v| is_variable[v]) {
        for o in &map.views[v].obs {
            if let Some(l) = o.landmark {
                if map.landmarks[l as usize].alive && !seen[l as usize] {
                    seen[l as usize] = true;
                    landmarks.push(l as usize);
                }
            }
        }
    }
    if landmarks.is_empty() {
        return Ok(None);
    }
    let mut problem = Problem::new();
    let mut view_block: Vec<Option<BlockId>> = vec![None; map.views.len()];
    let focal = {
        let (fx, fy) = map.camera.focal();
        0.5 * (fx + fy)
    };
    let loss = Loss::Huber(opts.huber_px);
    let refine = opts.refine_intrinsics;
    let focal0 = [map.camera.focal().0, map.camera.focal().1];
    let intrinsics_block = if intrinsics && refine.any() {
        let b = problem.add_camera_block(&ScaledFocalReprojection::block(&map.camera))?;
        let held: Vec<usize> =
            [(0..1, refine.focal), (1..3, refine.principal_point), (3..8, refine.distortion)]
                .into_iter()
                .filter(|(_, free)| !free)
                .flat_map(|(range, _)| range)
                .collect();
        problem.set_constant_components(b, &held)?;
        Some(b)
    } else {
        None
    };
    let mut point_blocks = Vec::with_capacity(landmarks.len());
    for &l in &landmarks {
        let lm = &map.landmarks[l];
        let pb = problem.add_point_block(lm.xyz.as_slice())?;
        point_blocks.push(pb);
        for &(v, o) in &lm.obs {
            let Some(pose) = map.views[v as usize].pose else { continue };
            let vb = match view_block[v as usize] {
                Some(b) => b,
                None => {
                    let b = problem.add_camera_block(&pose_values(&pose))?;
                    let constant = !is_variable[v as usize] || v as usize == gauge.0;
                    problem.set_constant(b, constant)?;
                    if !constant && v as usize == gauge.1 {
                        let t = pose.translation.abs();
                        problem.set_constant_components(b, &[3 + t.imax()])?;
                    }
                    view_block[v as usize] = Some(b);
                    b
                }
            };
            let ob = &map.views[v as usize].obs[o as usize];
            match intrinsics_block {
                Some(kb) => {
                    let inner = PinholeReprojection::new([ob.px.x, ob.px.y])?;
                    problem.add_residual(
                        ScaledFocalReprojection { inner, focal: focal0 },
                        &[vb, kb, pb],
                        loss,
                    )?
                }
                None => {
                    let b = ob.bearing;
                    problem.add_residual(
                        BearingReprojection::new([b.x, b.y, b.z], focal)?,
                        &[vb, pb],
                        loss,
                    )?
                }
            };
        }
    }
    let options = SolverOptions {
        max_iterations: opts.ba_max_iterations,
        num_threads: opts.threads,
        check_cheirality: false,
        ..SolverOptions::default()
    };
    let summary = solve(&mut problem, &options)?;
    for (v, b) in view_block.iter().enumerate() {
        if let (Some(b), true) = (b, is_variable[v]) {
            map.views[v].pose = Some(pose_from(problem.values(*b)?));
        }
    }
    for (&l, &pb) in landmarks.iter().zip(&point_blocks) {
        let x = problem.values(pb)?;
        map.landmarks[l].xyz = Vector3::new(x[0], x[1], x[2]);
    }
    if let Some(kb) = intrinsics_block {
        // The solver keeps the focal lengths positive only by the data; refuse a camera that
        // fails its own checks and keep the previous one.
        let k = ScaledFocalReprojection::intrinsics(problem.values(kb)?, focal0);
        if let Ok(camera) = map.camera.with_params(&k) {
            map.set_camera(camera);
        }
    }
    Ok(Some(summary.final_cost))
}

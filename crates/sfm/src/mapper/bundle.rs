//! Bundle adjustment of the map with `markerless-optim`: bearing residuals scaled to pixels
//! under a Huber loss, a chosen set of variable views, and the gauge held by the first view of
//! the initial pair (constant) and the largest translation component of the second (scale).

use markerless_geom::{so3_exp, so3_log, Se3};
use markerless_optim::residuals::BearingReprojection;
use markerless_optim::{solve, BlockId, Loss, OptimError, Problem, SolverOptions};
use nalgebra::Vector3;

use super::state::Map;
use super::MapperOptions;

fn pose_values(p: &Se3) -> [f64; 6] {
    let w = so3_log(&p.rotation);
    [w.x, w.y, w.z, p.translation.x, p.translation.y, p.translation.z]
}

fn pose_from(v: &[f64]) -> Se3 {
    Se3::new(so3_exp(&Vector3::new(v[0], v[1], v[2])), Vector3::new(v[3], v[4], v[5]))
}

/// Adjusts the views in `variable` (registered ones) and every live landmark they observe;
/// other registered views observing those landmarks are held constant. `gauge` is the
/// initial pair `(first, second)`. Returns the solver's final cost, or `None` when there was
/// nothing to adjust.
pub(super) fn adjust(
    map: &mut Map,
    variable: &[usize],
    gauge: (usize, usize),
    opts: &MapperOptions,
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
            let b = map.views[v as usize].obs[o as usize].bearing;
            problem.add_residual(BearingReprojection::new([b.x, b.y, b.z], focal)?, &[vb, pb], loss)?;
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
    Ok(Some(summary.final_cost))
}

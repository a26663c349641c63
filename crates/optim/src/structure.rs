//! Index structure of a problem for the Schur complement: which blocks vary, which residuals
//! touch which camera and point, and the block pattern of the reduced camera matrix S.

use crate::problem::{BlockRole, Problem};
use crate::OptimError;

/// Residuals per parallel work item (fixed so reductions are bit-reproducible).
pub(crate) const RESIDUAL_CHUNK: usize = 512;
/// Points per parallel work item.
pub(crate) const POINT_CHUNK: usize = 128;

/// How a problem block enters the linear system.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Var {
    Constant,
    Camera(usize),
    Point(usize),
}

/// Flat index arrays (CSR style, `*_start` arrays have one extra entry).
#[derive(Debug)]
pub(crate) struct Structure {
    pub var: Vec<Var>,
    pub cam_block: Vec<usize>,
    pub cam_offset: Vec<usize>,
    pub point_block: Vec<usize>,
    pub point_offset: Vec<usize>,
    /// Offsets of the point Hessian blocks Vₚ (size²) in a flat buffer.
    pub v_offset: Vec<usize>,
    pub res_offset: Vec<usize>,
    pub jac_offset: Vec<usize>,
    /// Per residual (CSR over `slot_start`): Jacobian offset, block size and role of each slot.
    pub slot_start: Vec<usize>,
    pub slots: Vec<Slot>,
    pub point_res_start: Vec<usize>,
    pub point_res: Vec<usize>,
    /// Per camera: (residual, slot) pairs reading it.
    pub cam_res_start: Vec<usize>,
    pub cam_res: Vec<(usize, usize)>,
    /// Per point: the distinct variable cameras linked to it through residuals ("links").
    pub link_start: Vec<usize>,
    pub link_cam: Vec<usize>,
    /// Offsets of the link blocks W = Σ Fᵀ E (camera size × point size).
    pub w_offset: Vec<usize>,
    /// Per camera: (point, link) pairs.
    pub cam_link_start: Vec<usize>,
    pub cam_links: Vec<(usize, usize)>,
    /// Upper block pattern of S: per camera row, sorted column cameras ≥ row.
    pub s_row_start: Vec<usize>,
    pub s_col: Vec<usize>,
    /// Value offsets of the S blocks (row-major camera-row size × camera-col size).
    pub s_val: Vec<usize>,
    /// For each entry of `cam_links` (CSR over `pair_start`): the S block of every link of the
    /// same point whose camera is ≥ the row camera, as (link, block).
    pub pair_start: Vec<usize>,
    pub pairs: Vec<(usize, usize)>,
}

/// One parameter slot of a residual: where its Jacobian is and how it enters the system.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Slot {
    pub jac: usize,
    pub size: usize,
    pub var: Var,
}

impl Structure {
    /// Builds the structure; errors if there are no residuals or a residual reads two
    /// variable points.
    pub(crate) fn new(problem: &Problem) -> Result<Self, OptimError> {
        if problem.residuals.is_empty() {
            return Err(OptimError::NoResiduals);
        }
        let mut var = Vec::with_capacity(problem.blocks.len());
        let (mut cam_block, mut cam_offset, mut point_block, mut point_offset) =
            (vec![], vec![0], vec![], vec![0]);
        let mut v_offset = vec![0];
        for (i, b) in problem.blocks.iter().enumerate() {
            var.push(match (b.constant, b.role) {
                (true, _) => Var::Constant,
                (false, BlockRole::Camera) => {
                    cam_block.push(i);
                    cam_offset.push(cam_offset.last().copied().unwrap_or(0) + b.size);
                    Var::Camera(cam_block.len() - 1)
                }
                (false, BlockRole::Point) => {
                    point_block.push(i);
                    point_offset.push(point_offset.last().copied().unwrap_or(0) + b.size);
                    v_offset.push(v_offset.last().copied().unwrap_or(0) + b.size * b.size);
                    Var::Point(point_block.len() - 1)
                }
            });
        }
        let (nc, np) = (cam_block.len(), point_block.len());
        let mut res_offset = vec![0];
        let mut jac_offset = vec![0];
        let mut point_count = vec![0usize; np + 1];
        let (mut slot_start, mut slots) = (vec![0], Vec::new());
        let mut cam_count = vec![0usize; nc + 1];
        for (r, rb) in problem.residuals.iter().enumerate() {
            let m = rb.residual.dim();
            res_offset.push(res_offset[r] + m);
            let cols: usize = rb.blocks.iter().map(|&b| problem.blocks[b].size).sum();
            jac_offset.push(jac_offset[r] + m * cols);
            let mut point = None;
            let mut jac = jac_offset[r];
            for &b in &rb.blocks {
                let size = problem.blocks[b].size;
                slots.push(Slot { jac, size, var: var[b] });
                jac += m * size;
            }
            slot_start.push(slots.len());
            for (slot, &b) in rb.blocks.iter().enumerate() {
                match var[b] {
                    Var::Point(p) => {
                        if let Some((q, _)) = point {
                            return Err(OptimError::ResidualShape {
                                residual: r,
                                message: format!(
                                    "reads two variable point blocks ({} and {}); hold one constant",
                                    point_block[q], b
                                ),
                            });
                        }
                        point = Some((p, slot));
                        point_count[p + 1] += 1;
                    }
                    Var::Camera(c) => cam_count[c + 1] += 1,
                    Var::Constant => {}
                }
            }
        }
        let point_res_start = prefix(&point_count);
        let cam_res_start = prefix(&cam_count);
        let mut point_res = vec![0; point_res_start[np]];
        let mut cam_res = vec![(0, 0); cam_res_start[nc]];
        let (mut pf, mut cf) = (point_res_start.clone(), cam_res_start.clone());
        for (r, rb) in problem.residuals.iter().enumerate() {
            for (slot, &b) in rb.blocks.iter().enumerate() {
                match var[b] {
                    Var::Point(p) => {
                        point_res[pf[p]] = r;
                        pf[p] += 1;
                    }
                    Var::Camera(c) => {
                        cam_res[cf[c]] = (r, slot);
                        cf[c] += 1;
                    }
                    Var::Constant => {}
                }
            }
        }
        // Links: distinct cameras per point, in order of first appearance.
        let (mut link_start, mut link_cam, mut w_offset) = (vec![0], vec![], vec![0]);
        let mut rows: Vec<Vec<usize>> = (0..nc).map(|c| vec![c]).collect();
        for p in 0..np {
            let first = link_cam.len();
            for &r in &point_res[point_res_start[p]..point_res_start[p + 1]] {
                for &b in &problem.residuals[r].blocks {
                    if let Var::Camera(c) = var[b] {
                        if !link_cam[first..].contains(&c) {
                            link_cam.push(c);
                            let size =
                                problem.blocks[cam_block[c]].size * problem.blocks[point_block[p]].size;
                            w_offset.push(w_offset.last().copied().unwrap_or(0) + size);
                        }
                    }
                }
            }
            link_start.push(link_cam.len());
            let cams = &link_cam[first..];
            for &a in cams {
                for &b in cams {
                    if a < b {
                        rows[a].push(b);
                    }
                }
            }
        }
        for rb in &problem.residuals {
            for &a in &rb.blocks {
                for &b in &rb.blocks {
                    if let (Var::Camera(ca), Var::Camera(cb)) = (var[a], var[b]) {
                        if ca < cb {
                            rows[ca].push(cb);
                        }
                    }
                }
            }
        }
        let mut cam_link_count = vec![0usize; nc + 1];
        for &c in &link_cam {
            cam_link_count[c + 1] += 1;
        }
        let cam_link_start = prefix(&cam_link_count);
        let mut cam_links = vec![(0, 0); link_cam.len()];
        let mut lf = cam_link_start.clone();
        for p in 0..np {
            for l in link_start[p]..link_start[p + 1] {
                let c = link_cam[l];
                cam_links[lf[c]] = (p, l);
                lf[c] += 1;
            }
        }
        let (mut s_row_start, mut s_col, mut s_val) = (vec![0], vec![], vec![0]);
        for (c, row) in rows.iter_mut().enumerate() {
            row.sort_unstable();
            row.dedup();
            let rs = problem.blocks[cam_block[c]].size;
            for &col in row.iter() {
                s_col.push(col);
                s_val.push(s_val.last().copied().unwrap_or(0) + rs * problem.blocks[cam_block[col]].size);
            }
            s_row_start.push(s_col.len());
        }
        let find = |row: usize, col: usize| -> usize {
            let cols = &s_col[s_row_start[row]..s_row_start[row + 1]];
            s_row_start[row]
                + cols.binary_search(&col).unwrap_or_else(|_| unreachable!("S pattern covers linked cameras"))
        };
        let (mut pair_start, mut pairs) = (vec![0], Vec::new());
        for (c, &(p, _)) in (0..nc)
            .flat_map(|c| cam_links[cam_link_start[c]..cam_link_start[c + 1]].iter().map(move |e| (c, e)))
        {
            for l2 in link_start[p]..link_start[p + 1] {
                if link_cam[l2] >= c {
                    pairs.push((l2, find(c, link_cam[l2])));
                }
            }
            pair_start.push(pairs.len());
        }
        Ok(Self {
            var,
            cam_block,
            cam_offset,
            point_block,
            point_offset,
            v_offset,
            res_offset,
            jac_offset,
            slot_start,
            slots,
            point_res_start,
            point_res,
            cam_res_start,
            cam_res,
            link_start,
            link_cam,
            w_offset,
            cam_link_start,
            cam_links,
            s_row_start,
            s_col,
            s_val,
            pair_start,
            pairs,
        })
    }

    /// Number of variable cameras.
    pub(crate) fn num_cameras(&self) -> usize {
        self.cam_block.len()
    }

    /// Number of variable points.
    pub(crate) fn num_points(&self) -> usize {
        self.point_block.len()
    }

    /// Dimension of the reduced camera system.
    pub(crate) fn reduced_dim(&self) -> usize {
        *self.cam_offset.last().unwrap_or(&0)
    }

    /// Dimension of the point part of the step.
    pub(crate) fn point_dim(&self) -> usize {
        *self.point_offset.last().unwrap_or(&0)
    }

    /// Index of the S block (row, col) with row ≤ col.
    pub(crate) fn s_block(&self, row: usize, col: usize) -> usize {
        let cols = &self.s_col[self.s_row_start[row]..self.s_row_start[row + 1]];
        self.s_row_start[row]
            + cols.binary_search(&col).unwrap_or_else(|_| unreachable!("S pattern covers every camera pair"))
    }

    /// The slots of residual `r`.
    pub(crate) fn slots(&self, r: usize) -> &[Slot] {
        &self.slots[self.slot_start[r]..self.slot_start[r + 1]]
    }
}

/// Exclusive prefix sums of counts stored at index+1.
fn prefix(counts: &[usize]) -> Vec<usize> {
    let mut out = counts.to_vec();
    for i in 1..out.len() {
        out[i] += out[i - 1];
    }
    out
}

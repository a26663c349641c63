//! The least-squares problem: parameter blocks, residual blocks and what is held constant.

use crate::residuals::{Residual, MAX_BLOCKS_PER_RESIDUAL, MAX_RESIDUAL_DIM};
use crate::{Loss, OptimError};

/// Largest point block (eliminated by the Schur complement), e.g. 3 for Euclidean points.
pub const MAX_POINT_SIZE: usize = 4;

/// Handle of a parameter block in a [`Problem`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct BlockId(pub usize);

/// Role of a parameter block in the Schur complement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BlockRole {
    /// Kept in the reduced ("camera") system: poses, intrinsics, IMU states.
    Camera,
    /// Eliminated first: 3D points (each residual reads at most one variable point).
    Point,
}

#[derive(Debug, Clone)]
pub(crate) struct Block {
    pub(crate) offset: usize,
    pub(crate) size: usize,
    pub(crate) role: BlockRole,
    pub(crate) constant: bool,
    /// Components held constant inside a variable block (empty: none).
    pub(crate) fixed: Vec<bool>,
}

pub(crate) struct ResidualBlock {
    pub(crate) residual: Box<dyn Residual>,
    pub(crate) blocks: Vec<usize>,
    pub(crate) loss: Loss,
}

/// A sparse nonlinear least-squares problem min ½ Σ ρᵢ(‖rᵢ(x)‖²) over parameter blocks.
///
/// Camera-side blocks (poses, intrinsics, …) form the reduced system; point blocks are
/// eliminated by the Schur complement. Gauge: hold one pose constant and fix the scale (e.g. one
/// translation component of a second camera via [`Problem::set_constant_components`]).
#[derive(Default)]
pub struct Problem {
    pub(crate) values: Vec<f64>,
    pub(crate) blocks: Vec<Block>,
    pub(crate) residuals: Vec<ResidualBlock>,
}

impl Problem {
    /// An empty problem.
    pub fn new() -> Self {
        Self::default()
    }

    fn add_block(&mut self, values: &[f64], role: BlockRole) -> Result<BlockId, OptimError> {
        if values.is_empty() {
            return Err(OptimError::EmptyBlock);
        }
        if role == BlockRole::Point && values.len() > MAX_POINT_SIZE {
            return Err(OptimError::PointBlockTooLarge(values.len()));
        }
        let id = self.blocks.len();
        if let Some((component, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(OptimError::NonFiniteParameter { block: id, component, value });
        }
        self.blocks.push(Block {
            offset: self.values.len(),
            size: values.len(),
            role,
            constant: false,
            fixed: Vec::new(),
        });
        self.values.extend_from_slice(values);
        Ok(BlockId(id))
    }

    /// Adds a camera-side block (kept in the reduced camera system) with initial `values`.
    pub fn add_camera_block(&mut self, values: &[f64]) -> Result<BlockId, OptimError> {
        self.add_block(values, BlockRole::Camera)
    }

    /// Adds a point block (eliminated by the Schur complement; at most [`MAX_POINT_SIZE`] values).
    pub fn add_point_block(&mut self, values: &[f64]) -> Result<BlockId, OptimError> {
        self.add_block(values, BlockRole::Point)
    }

    /// Adds residual `residual` reading `blocks` (in the order of its `block_sizes`) under `loss`.
    pub fn add_residual<R: Residual + 'static>(
        &mut self,
        residual: R,
        blocks: &[BlockId],
        loss: Loss,
    ) -> Result<usize, OptimError> {
        let index = self.residuals.len();
        let shape = |message: String| OptimError::ResidualShape { residual: index, message };
        loss.validate()?;
        let sizes = residual.block_sizes();
        if residual.dim() == 0 || residual.dim() > MAX_RESIDUAL_DIM {
            return Err(shape(format!("dimension {} must be 1..={MAX_RESIDUAL_DIM}", residual.dim())));
        }
        if sizes.len() != blocks.len() || blocks.is_empty() || blocks.len() > MAX_BLOCKS_PER_RESIDUAL {
            return Err(shape(format!(
                "reads {} blocks but {} were given (1..={MAX_BLOCKS_PER_RESIDUAL})",
                sizes.len(),
                blocks.len()
            )));
        }
        for (slot, (b, &size)) in blocks.iter().zip(sizes).enumerate() {
            let block = self.blocks.get(b.0).ok_or(OptimError::UnknownBlock(b.0))?;
            if block.size != size {
                return Err(shape(format!(
                    "slot {slot} expects {size} values, block {} has {}",
                    b.0, block.size
                )));
            }
            if blocks[..slot].contains(b) {
                return Err(shape(format!("block {} is listed twice", b.0)));
            }
        }
        self.residuals.push(ResidualBlock {
            residual: Box::new(residual),
            blocks: blocks.iter().map(|b| b.0).collect(),
            loss,
        });
        Ok(index)
    }

    fn block_mut(&mut self, id: BlockId) -> Result<&mut Block, OptimError> {
        self.blocks.get_mut(id.0).ok_or(OptimError::UnknownBlock(id.0))
    }

    /// Holds block `id` constant (or variable again).
    pub fn set_constant(&mut self, id: BlockId, constant: bool) -> Result<(), OptimError> {
        self.block_mut(id)?.constant = constant;
        Ok(())
    }

    /// Holds the listed components of block `id` constant (replacing any earlier list).
    pub fn set_constant_components(&mut self, id: BlockId, components: &[usize]) -> Result<(), OptimError> {
        let block = self.block_mut(id)?;
        let mut fixed = vec![false; block.size];
        for &c in components {
            *fixed.get_mut(c).ok_or(OptimError::InvalidOption {
                name: "constant component",
                message: format!("component {c} is outside block {} of size {}", id.0, block.size),
            })? = true;
        }
        block.fixed = if components.is_empty() { Vec::new() } else { fixed };
        Ok(())
    }

    /// Current values of block `id`.
    pub fn values(&self, id: BlockId) -> Result<&[f64], OptimError> {
        let b = self.blocks.get(id.0).ok_or(OptimError::UnknownBlock(id.0))?;
        Ok(&self.values[b.offset..b.offset + b.size])
    }

    /// Overwrites the values of block `id` (same length, finite).
    pub fn set_values(&mut self, id: BlockId, values: &[f64]) -> Result<(), OptimError> {
        let b = self.blocks.get(id.0).ok_or(OptimError::UnknownBlock(id.0))?;
        if values.len() != b.size {
            return Err(OptimError::InvalidOption {
                name: "values",
                message: format!("block {} has {} values, got {}", id.0, b.size, values.len()),
            });
        }
        if let Some((component, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(OptimError::NonFiniteParameter { block: id.0, component, value });
        }
        let o = b.offset;
        self.values[o..o + values.len()].copy_from_slice(values);
        Ok(())
    }

    /// Number of parameter blocks.
    pub fn num_blocks(&self) -> usize {
        self.blocks.len()
    }

    /// Number of residual blocks.
    pub fn num_residuals(&self) -> usize {
        self.residuals.len()
    }

    /// Whether block `id` is currently held constant.
    pub fn is_constant(&self, id: BlockId) -> bool {
        self.blocks.get(id.0).is_some_and(|b| b.constant)
    }

    /// Cost ½ Σ ρ(‖r‖²) at the current values, or `None` if a residual is undefined there.
    pub fn cost(&self) -> Option<f64> {
        crate::eval::cost(self, &self.values)
    }

    /// Gathers the parameter slices of residual `r` from `values`.
    pub(crate) fn params<'a>(
        &self,
        r: usize,
        values: &'a [f64],
    ) -> ([&'a [f64]; MAX_BLOCKS_PER_RESIDUAL], usize) {
        let rb = &self.residuals[r];
        let mut out: [&[f64]; MAX_BLOCKS_PER_RESIDUAL] = [&[]; MAX_BLOCKS_PER_RESIDUAL];
        for (slot, &b) in rb.blocks.iter().enumerate() {
            let blk = &self.blocks[b];
            out[slot] = &values[blk.offset..blk.offset + blk.size];
        }
        (out, rb.blocks.len())
    }
}

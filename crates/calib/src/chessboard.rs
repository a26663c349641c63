//! Chessboard detection: the full grid of inner corners in a fixed order, refined to sub-pixel
//! accuracy, or the reason the board was not found.

use crate::grid::{grow_best_grid, Grid};
use crate::saddle::saddle_candidates;
use crate::subpix::{refine_corner, SubpixParams};
use markerless_image::GrayF32Image;
use nalgebra::Vector2;
use serde::Serialize;

/// Inner-corner count of a chessboard: `cols` corners per row, `rows` rows (OpenCV's
/// `patternSize = (cols, rows)`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct BoardSize {
    /// Inner corners per row.
    pub cols: usize,
    /// Rows of inner corners.
    pub rows: usize,
}

impl BoardSize {
    /// Number of inner corners.
    pub fn count(&self) -> usize {
        self.cols * self.rows
    }
}

/// Why a board was not found in an image.
#[derive(Clone, Debug, PartialEq, thiserror::Error, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum DetectionFailure {
    /// Not even a 3×3 patch of chessboard corners was found.
    #[error("no chessboard corners found")]
    NoCorners,
    /// A corner grid was found but its size differs from the board's.
    #[error("found a {found_cols}x{found_rows} corner grid, expected {cols}x{rows} (is the whole board visible and --board right?)")]
    WrongGrid {
        /// Columns of the largest grid found.
        found_cols: usize,
        /// Rows of the largest grid found.
        found_rows: usize,
        /// Expected inner corners per row.
        cols: usize,
        /// Expected rows.
        rows: usize,
    },
    /// Sub-pixel refinement failed at a corner (blur or a corner at the image edge).
    #[error("sub-pixel refinement failed at corner {index} (blurred or cut-off board)")]
    Refinement {
        /// Corner index in output order.
        index: usize,
    },
}

/// Upper bound on seeds tried when growing grids.
const MAX_SEEDS: usize = 60;

/// Detects the `board` in `img` (0–255 intensities).
///
/// Returns the `cols × rows` inner corners in pixels, row by row: along a row the board's x
/// axis, down the rows its y axis, oriented so that x × y points into the scene (the board seen
/// from its front) and the first row runs as far to the image right as possible (for square
/// boards the rotation with the row direction nearest to image +x). Board point (c, r) thus sits
/// at `(c·s, r·s, 0)` in board coordinates for square size s.
pub fn detect_chessboard(
    img: &GrayF32Image,
    board: BoardSize,
) -> Result<Vec<Vector2<f64>>, DetectionFailure> {
    let candidates = saddle_candidates(img);
    let points: Vec<Vector2<f64>> = candidates.iter().map(|c| c.position).collect();
    let grid = grow_best_grid(&points, MAX_SEEDS, board.count()).ok_or(DetectionFailure::NoCorners)?;
    let (found_cols, found_rows) = (grid.width(), grid.height());
    let grid = orient(&points, grid, board).ok_or(DetectionFailure::WrongGrid {
        found_cols,
        found_rows,
        cols: board.cols,
        rows: board.rows,
    })?;
    let corners: Vec<Vector2<f64>> = grid.rows.iter().flatten().map(|&i| points[i]).collect();
    let params = SubpixParams { half_window: half_window(&corners, board), ..SubpixParams::default() };
    corners
        .iter()
        .enumerate()
        .map(|(index, c)| refine_corner(img, c, &params).ok_or(DetectionFailure::Refinement { index }))
        .collect()
}

/// Half window of the sub-pixel refinement: 40 % of the shortest grid step, in 3..=11 pixels
/// (11 is OpenCV's customary `winSize`).
fn half_window(corners: &[Vector2<f64>], board: BoardSize) -> usize {
    let mut step = f64::MAX;
    for r in 0..board.rows {
        for c in 0..board.cols {
            let p = corners[r * board.cols + c];
            if c + 1 < board.cols {
                step = step.min((corners[r * board.cols + c + 1] - p).norm());
            }
            if r + 1 < board.rows {
                step = step.min((corners[(r + 1) * board.cols + c] - p).norm());
            }
        }
    }
    ((0.4 * step).floor() as usize).clamp(3, 11)
}

/// Puts `grid` in the documented order, or `None` when its size is not the board's.
fn orient(points: &[Vector2<f64>], grid: Grid, board: BoardSize) -> Option<Grid> {
    let candidates: Vec<Grid> = [grid.transposed(), grid]
        .into_iter()
        .filter(|g| g.width() == board.cols && g.height() == board.rows)
        .flat_map(|g| {
            let mirrored = Grid { rows: g.rows.iter().map(|r| r.iter().rev().copied().collect()).collect() };
            [g, mirrored]
        })
        .flat_map(|g| {
            let mut turned = g.clone();
            turned.rows.reverse();
            turned.rows.iter_mut().for_each(|r| r.reverse());
            [g, turned]
        })
        .filter(|g| front_facing(points, g))
        .collect();
    candidates.into_iter().max_by(|a, b| row_rightness(points, a).total_cmp(&row_rightness(points, b)))
}

/// Row direction (first to last corner of the first row), normalised.
fn row_direction(points: &[Vector2<f64>], g: &Grid) -> Vector2<f64> {
    let row = &g.rows[0];
    (points[row[row.len() - 1]] - points[row[0]]).normalize()
}

/// How far the first row points to image +x (its direction's x component, y as a tie-break).
fn row_rightness(points: &[Vector2<f64>], g: &Grid) -> f64 {
    let d = row_direction(points, g);
    d.x + 1e-6 * d.y
}

/// Whether the row direction × the column direction is positive in the image (x right, y
/// down), i.e. board x × y points away from the camera.
fn front_facing(points: &[Vector2<f64>], g: &Grid) -> bool {
    let x = row_direction(points, g);
    let col0: Vec<usize> = g.rows.iter().map(|r| r[0]).collect();
    let y = points[col0[col0.len() - 1]] - points[col0[0]];
    x.x * y.y - x.y * y.x > 0.0
}

//! Growing a rectangular grid of chessboard corners from scattered candidates: a 3×3 seed from
//! a candidate's nearest neighbours, then whole rows and columns added on each side while every
//! extrapolated position finds a candidate.

use nalgebra::Vector2;

/// A rectangular grid of candidate indices, `rows[r][c]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    /// Candidate index per grid node, row-major.
    pub rows: Vec<Vec<usize>>,
}

impl Grid {
    /// Number of rows.
    pub fn height(&self) -> usize {
        self.rows.len()
    }

    /// Number of columns.
    pub fn width(&self) -> usize {
        self.rows.first().map_or(0, Vec::len)
    }

    /// The grid with rows and columns swapped.
    pub fn transposed(&self) -> Grid {
        let (h, w) = (self.height(), self.width());
        Grid { rows: (0..w).map(|c| (0..h).map(|r| self.rows[r][c]).collect()).collect() }
    }
}

/// Largest distance, as a fraction of the local grid step, between a predicted node and the
/// candidate accepted for it.
const MATCH_TOLERANCE: f64 = 0.3;

/// The largest grid grown from the first `max_seeds` candidates (in the given order) as seeds;
/// stops early at a grid with `wanted` nodes. `None` when no seed yields a 3×3 start.
pub fn grow_best_grid(points: &[Vector2<f64>], max_seeds: usize, wanted: usize) -> Option<Grid> {
    let mut best: Option<Grid> = None;
    for seed in 0..points.len().min(max_seeds) {
        let Some(grid) = seed_grid(points, seed).map(|g| grow(points, g)) else { continue };
        let n = grid.width() * grid.height();
        if best.as_ref().is_none_or(|b| n > b.width() * b.height()) {
            best = Some(grid);
        }
        if n == wanted {
            break;
        }
    }
    best
}

/// Index of the unused candidate nearest to `p` within `tolerance` pixels.
fn nearest(points: &[Vector2<f64>], used: &[bool], p: &Vector2<f64>, tolerance: f64) -> Option<usize> {
    let mut best = None;
    let mut best_d = tolerance;
    for (i, q) in points.iter().enumerate() {
        let d = (q - p).norm();
        if !used[i] && d < best_d {
            best_d = d;
            best = Some(i);
        }
    }
    best
}

/// A 3×3 grid centred on `seed`: the nearest neighbour gives the first direction, the nearest
/// candidate more than 45° off it the second; all eight predicted nodes must be found.
fn seed_grid(points: &[Vector2<f64>], seed: usize) -> Option<Grid> {
    let c = points[seed];
    let mut by_distance: Vec<(f64, usize)> =
        points.iter().enumerate().filter(|&(i, _)| i != seed).map(|(i, p)| ((p - c).norm(), i)).collect();
    by_distance.sort_by(|a, b| a.0.total_cmp(&b.0));
    let &(d1, i1) = by_distance.first()?;
    let v1 = points[i1] - c;
    let &(_, i2) = by_distance.iter().skip(1).take(8).find(|(d, i)| {
        let v = points[*i] - c;
        *d < 2.0 * d1 && (v.dot(&v1) / (d * d1)).abs() < 0.7
    })?;
    let v2 = points[i2] - c;
    let tolerance = MATCH_TOLERANCE * v1.norm().min(v2.norm());
    let mut used = vec![false; points.len()];
    used[seed] = true;
    let mut rows = vec![vec![0usize; 3]; 3];
    for (r, row) in rows.iter_mut().enumerate() {
        for (col, node) in row.iter_mut().enumerate() {
            let p = c + v2 * (r as f64 - 1.0) + v1 * (col as f64 - 1.0);
            let i = if r == 1 && col == 1 { seed } else { nearest(points, &used, &p, tolerance)? };
            used[i] = true;
            *node = i;
        }
    }
    Some(Grid { rows })
}

/// Adds rows below/above and columns right/left while a complete line is found.
fn grow(points: &[Vector2<f64>], mut grid: Grid) -> Grid {
    let mut used = vec![false; points.len()];
    grid.rows.iter().flatten().for_each(|&i| used[i] = true);
    loop {
        let mut grew = false;
        for side in 0..4 {
            // Sides 0/1 grow rows at the bottom/top; 2/3 grow columns via the transpose.
            let mut g = if side < 2 { grid.clone() } else { grid.transposed() };
            if side % 2 == 1 {
                g.rows.reverse();
            }
            if let Some(line) = next_line(points, &used, &g) {
                line.iter().for_each(|&i| used[i] = true);
                g.rows.push(line);
                if side % 2 == 1 {
                    g.rows.reverse();
                }
                grid = if side < 2 { g } else { g.transposed() };
                grew = true;
            }
        }
        if !grew {
            return grid;
        }
    }
}

/// The row after the last one of `g`, extrapolated per column (quadratically when three rows
/// exist, else linearly); `None` unless every node finds a candidate.
fn next_line(points: &[Vector2<f64>], used: &[bool], g: &Grid) -> Option<Vec<usize>> {
    let n = g.height();
    let mut taken = used.to_vec();
    let mut line = Vec::with_capacity(g.width());
    for c in 0..g.width() {
        let a = points[g.rows[n - 1][c]];
        let b = points[g.rows[n - 2][c]];
        let predicted = if n >= 3 {
            let z = points[g.rows[n - 3][c]];
            a * 3.0 - b * 3.0 + z
        } else {
            a * 2.0 - b
        };
        let tolerance = MATCH_TOLERANCE * (a - b).norm();
        let i = nearest(points, &taken, &predicted, tolerance)?;
        taken[i] = true;
        line.push(i);
    }
    Some(line)
}

//! A gravity-aligned height-field grid: per cell the median surface height of the points in it.

use serde::Serialize;

/// Row-major grid of surface heights over the horizontal `(a, b)` plane of a
/// [`crate::GravityFrame`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeightField {
    /// `(a, b)` of the centre of cell `(0, 0)` (m).
    pub origin: [f64; 2],
    /// Cell side (m).
    pub cell_m: f64,
    /// Cells along `a`.
    pub nx: usize,
    /// Cells along `b`.
    pub ny: usize,
    /// Surface height along up (m) per cell, NaN where no point fell.
    pub height: Vec<f64>,
    /// Points per cell.
    pub count: Vec<u32>,
    /// Median absolute deviation of the cell's heights (m), NaN where unseen.
    pub spread: Vec<f64>,
}

impl HeightField {
    /// Grid covering `[a0, a1] × [b0, b1]` (m) with cells of `cell_m`, filled with the median
    /// height of the local points `[a, b, h]` in each cell having at least `min_points`.
    pub fn from_points(points: &[[f64; 3]], bounds: [f64; 4], cell_m: f64, min_points: usize) -> Self {
        let [a0, a1, b0, b1] = bounds;
        let nx = (((a1 - a0) / cell_m).ceil() as usize).max(1);
        let ny = (((b1 - b0) / cell_m).ceil() as usize).max(1);
        let origin = [a0 + 0.5 * cell_m, b0 + 0.5 * cell_m];
        let mut cells: Vec<Vec<f64>> = vec![Vec::new(); nx * ny];
        let mut field = Self {
            origin,
            cell_m,
            nx,
            ny,
            height: vec![f64::NAN; nx * ny],
            count: vec![0; nx * ny],
            spread: vec![f64::NAN; nx * ny],
        };
        for p in points {
            if let Some(k) = field.index(p[0], p[1]) {
                cells[k].push(p[2]);
            }
        }
        for (k, c) in cells.iter_mut().enumerate() {
            field.count[k] = c.len() as u32;
            if c.len() >= min_points.max(1) {
                let med = median(c);
                let mut dev: Vec<f64> = c.iter().map(|h| (h - med).abs()).collect();
                field.height[k] = med;
                field.spread[k] = median(&mut dev);
            }
        }
        field
    }

    /// Cell index containing `(a, b)` (m), if inside the grid.
    pub fn index(&self, a: f64, b: f64) -> Option<usize> {
        let i = ((a - self.origin[0]) / self.cell_m + 0.5).floor();
        let j = ((b - self.origin[1]) / self.cell_m + 0.5).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.nx && (j as usize) < self.ny)
            .then(|| j as usize * self.nx + i as usize)
    }

    /// `(a, b)` of the centre of cell `k` (m).
    pub fn centre(&self, k: usize) -> [f64; 2] {
        [
            self.origin[0] + (k % self.nx) as f64 * self.cell_m,
            self.origin[1] + (k / self.nx) as f64 * self.cell_m,
        ]
    }

    /// Indices of the 4-neighbours of cell `k` inside the grid.
    pub fn neighbours4(&self, k: usize) -> impl Iterator<Item = usize> + '_ {
        let (i, j) = ((k % self.nx) as isize, (k / self.nx) as isize);
        [(-1, 0), (1, 0), (0, -1), (0, 1)].into_iter().filter_map(move |(di, dj)| {
            let (x, y) = (i + di, j + dj);
            (x >= 0 && y >= 0 && (x as usize) < self.nx && (y as usize) < self.ny)
                .then(|| y as usize * self.nx + x as usize)
        })
    }

    /// Heights with the unseen cells where `mask` is true filled by harmonic interpolation
    /// (each such cell the mean of its 4-neighbours) from the seen cells around them; the fill
    /// stays within the seen heights, so an unseen pile top is flattened (underestimated).
    pub fn filled(&self, mask: &[bool]) -> Vec<f64> {
        let mut h = self.height.clone();
        let holes: Vec<usize> = (0..h.len()).filter(|&k| mask[k] && h[k].is_nan()).collect();
        if holes.is_empty() {
            return h;
        }
        let known: Vec<f64> = self.height.iter().copied().filter(|v| v.is_finite()).collect();
        let start = if known.is_empty() { 0.0 } else { known.iter().sum::<f64>() / known.len() as f64 };
        for &k in &holes {
            h[k] = start;
        }
        for _ in 0..(4 * (self.nx + self.ny)).min(3000) {
            let mut change = 0.0f64;
            for &k in &holes {
                let (s, n) = self
                    .neighbours4(k)
                    .filter(|&q| h[q].is_finite())
                    .fold((0.0, 0), |(s, n), q| (s + h[q], n + 1));
                if n > 0 {
                    change = change.max((s / n as f64 - h[k]).abs());
                    h[k] = s / n as f64;
                }
            }
            if change < 1e-6 {
                break;
            }
        }
        h
    }
}

fn median(v: &mut [f64]) -> f64 {
    let m = v.len() / 2;
    let (_, mid, _) = v.select_nth_unstable_by(m, |a, b| a.total_cmp(b));
    *mid
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn medians_per_cell_and_harmonic_fill_of_a_plane() {
        let mut pts = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                let (a, b) = (i as f64 * 0.05 + 0.01, j as f64 * 0.05 + 0.01);
                if (a - 1.0).abs() < 0.3 && (b - 1.0).abs() < 0.3 {
                    continue;
                }
                pts.push([a, b, 0.5 * a + 0.2 * b]);
            }
        }
        let f = HeightField::from_points(&pts, [0.0, 2.0, 0.0, 2.0], 0.1, 1);
        assert_eq!((f.nx, f.ny), (20, 20));
        let k = f.index(1.0, 1.0).unwrap();
        assert!(f.height[k].is_nan());
        let h = f.filled(&vec![true; 400]);
        // A smooth fill of a linear function is exact.
        let [a, b] = f.centre(k);
        assert!((h[k] - (0.5 * a + 0.2 * b)).abs() < 0.03, "{} vs {}", h[k], 0.5 * a + 0.2 * b);
    }
}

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

impl HeightField {
    /// [`HeightField::filled`], then every enclosed unseen patch (4-connected unseen cells of
    /// `mask` that touch neither the grid border nor a cell outside `mask`) is raised halfway
    /// towards the least-squares quadratic `h(a, b)` through the seen cells within `band_m` of
    /// it, where that is higher. A top hidden from eye height lies between the harmonic fill
    /// (flat, the lowest smooth surface) and the quadratic (its curvature continued, capped at
    /// `cap_m` above the patch's highest seen neighbour); the midpoint halves the worst case.
    pub fn dome_filled(&self, mask: &[bool], band_m: f64, cap_m: f64) -> Vec<f64> {
        let mut h = self.filled(mask);
        let unseen: Vec<bool> = (0..mask.len()).map(|k| mask[k] && self.height[k].is_nan()).collect();
        let band = (band_m / self.cell_m).ceil().max(1.0) as isize;
        for patch in crate::toe::components4(self.nx, &unseen) {
            let open = patch.iter().any(|&k| {
                let (i, j) = (k % self.nx, k / self.nx);
                i == 0
                    || j == 0
                    || i + 1 == self.nx
                    || j + 1 == self.ny
                    || self.neighbours4(k).any(|q| !mask[q])
            });
            if open {
                continue;
            }
            let mut near = vec![false; mask.len()];
            for &k in &patch {
                let (i, j) = ((k % self.nx) as isize, (k / self.nx) as isize);
                for dj in -band..=band {
                    for di in -band..=band {
                        let (x, y) = (i + di, j + dj);
                        if x >= 0 && y >= 0 && (x as usize) < self.nx && (y as usize) < self.ny {
                            near[y as usize * self.nx + x as usize] = true;
                        }
                    }
                }
            }
            let ring: Vec<usize> =
                (0..mask.len()).filter(|&k| near[k] && mask[k] && self.height[k].is_finite()).collect();
            let Some(q) = fit_quadratic(self, &ring) else { continue };
            let top = ring.iter().map(|&k| self.height[k]).fold(f64::NEG_INFINITY, f64::max) + cap_m;
            for &k in &patch {
                let [a, b] = self.centre(k);
                let v = quadratic_at(&q, a, b).min(top);
                if v > h[k] {
                    h[k] += 0.5 * (v - h[k]);
                }
            }
        }
        h
    }
}

/// Least-squares `h = q0 + q1 a + q2 b + q3 a² + q4 ab + q5 b²` through the heights of `cells`
/// (coordinates relative to the first cell, for conditioning); `None` with fewer than 12 cells
/// or a singular system.
fn fit_quadratic(field: &HeightField, cells: &[usize]) -> Option<([f64; 6], [f64; 2])> {
    if cells.len() < 12 {
        return None;
    }
    let o = field.centre(cells[0]);
    let mut ata = nalgebra::Matrix6::<f64>::zeros();
    let mut atb = nalgebra::Vector6::<f64>::zeros();
    for &k in cells {
        let [a, b] = field.centre(k);
        let (a, b) = (a - o[0], b - o[1]);
        let row = nalgebra::Vector6::new(1.0, a, b, a * a, a * b, b * b);
        ata += row * row.transpose();
        atb += row * field.height[k];
    }
    let q = ata.cholesky()?.solve(&atb);
    q.iter().all(|v| v.is_finite()).then(|| ([q[0], q[1], q[2], q[3], q[4], q[5]], o))
}

fn quadratic_at(q: &([f64; 6], [f64; 2]), a: f64, b: f64) -> f64 {
    let (c, o) = q;
    let (a, b) = (a - o[0], b - o[1]);
    c[0] + c[1] * a + c[2] * b + c[3] * a * a + c[4] * a * b + c[5] * b * b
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

    #[test]
    fn dome_fill_keeps_a_hidden_top_round() {
        // Paraboloid h = 1.5 (1 − r²/9) over r < 3 m; its top (r < 1.2 m) is unseen.
        let dome = |a: f64, b: f64| (1.5 * (1.0 - (a * a + b * b) / 9.0)).max(0.0);
        let mut pts = Vec::new();
        for i in 0..80 {
            for j in 0..80 {
                let (a, b) = (i as f64 * 0.1 - 3.95, j as f64 * 0.1 - 3.95);
                if a.hypot(b) > 1.2 {
                    pts.push([a, b, dome(a, b)]);
                }
            }
        }
        let f = HeightField::from_points(&pts, [-4.0, 4.0, -4.0, 4.0], 0.1, 1);
        let mask: Vec<bool> = (0..f.height.len())
            .map(|k| {
                let [a, b] = f.centre(k);
                a.hypot(b) < 3.0
            })
            .collect();
        let volume = |h: &[f64]| (0..h.len()).filter(|&k| mask[k]).map(|k| h[k] * 0.01).sum::<f64>();
        let truth: f64 = (0..mask.len())
            .filter(|&k| mask[k])
            .map(|k| {
                let [a, b] = f.centre(k);
                dome(a, b) * 0.01
            })
            .sum();
        let (flat, round) = (volume(&f.filled(&mask)), volume(&f.dome_filled(&mask, 0.6, 0.5)));
        assert!((truth - flat) / truth > 0.015, "harmonic {flat} vs {truth}: the test needs a visible loss");
        // Halfway between the flat cap and the exact quadratic: half the loss is recovered.
        let half = 0.5 * (truth + flat);
        assert!((round - half).abs() / truth < 0.002, "dome fill {round} vs {half}");
    }
}

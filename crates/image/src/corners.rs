//! Shi–Tomasi corners: the minimum eigenvalue of the gradient structure tensor and the
//! "good features to track" selection (quality relative to the best corner, minimum distance,
//! optional mask, maximum count).
//!
//! The structure tensor at a pixel sums `[gx², gx·gy; gx·gy, gy²]` of Sobel gradients (intensity
//! units per pixel) over a `block × block` window; its smaller eigenvalue is the response. The
//! response is computed in one fused, row-parallel pass (gradients, products, box sums and the
//! eigenvalue) without full-size intermediate images.

use rayon::prelude::*;

use crate::filter::reflect101;
use crate::{GrayF32Image, GrayImage, Image};

/// Corner detection was given unusable parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CornerError {
    /// The structure-tensor block must be odd and at least 3 pixels.
    #[error("corner block size must be odd and >= 3 pixels, got {0}")]
    BadBlock(usize),
    /// The quality level must lie in (0, 1].
    #[error("corner quality level must be in (0, 1], got {0}")]
    BadQuality(f32),
    /// The minimum distance must be finite and non-negative.
    #[error("corner minimum distance must be finite and >= 0 pixels, got {0}")]
    BadMinDistance(f32),
    /// The mask's size differs from the image's.
    #[error("corner mask is {mask:?} pixels but the image is {image:?}; pass a mask of the image's size")]
    MaskSize {
        /// Mask (width, height).
        mask: (usize, usize),
        /// Image (width, height).
        image: (usize, usize),
    },
}

/// A detected corner at pixel coordinates `(x, y)` with its Shi–Tomasi response.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Corner {
    /// Column, pixels.
    pub x: f32,
    /// Row, pixels.
    pub y: f32,
    /// Minimum structure-tensor eigenvalue, (intensity/pixel)² summed over the block.
    pub response: f32,
}

/// Parameters of [`good_features_to_track`] (defaults follow common KLT front ends).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GoodFeaturesParams {
    /// Maximum number of corners returned (strongest first); default 1100.
    pub max_corners: usize,
    /// Corners weaker than this fraction of the strongest response are dropped; default 0.01.
    pub quality_level: f32,
    /// No two returned corners are closer than this, pixels; default 8.
    pub min_distance: f32,
    /// Structure-tensor window side, pixels (odd, ≥ 3); default 3.
    pub block_size: usize,
}

impl Default for GoodFeaturesParams {
    fn default() -> Self {
        Self { max_corners: 1100, quality_level: 0.01, min_distance: 8.0, block_size: 3 }
    }
}

impl GoodFeaturesParams {
    /// Checks block size, quality level and minimum distance.
    pub fn validate(&self) -> Result<(), CornerError> {
        if self.block_size < 3 || self.block_size.is_multiple_of(2) {
            return Err(CornerError::BadBlock(self.block_size));
        }
        if !(self.quality_level > 0.0 && self.quality_level <= 1.0) {
            return Err(CornerError::BadQuality(self.quality_level));
        }
        if !(self.min_distance.is_finite() && self.min_distance >= 0.0) {
            return Err(CornerError::BadMinDistance(self.min_distance));
        }
        Ok(())
    }
}

/// Rows of output computed per parallel task (each task recomputes `block − 1` halo rows).
const CHUNK_ROWS: usize = 32;

/// Shi–Tomasi response (minimum eigenvalue of the `block × block` structure tensor) per pixel.
pub fn min_eigen_response(img: &GrayF32Image, block_size: usize) -> Result<GrayF32Image, CornerError> {
    if block_size < 3 || block_size.is_multiple_of(2) {
        return Err(CornerError::BadBlock(block_size));
    }
    let (w, h) = img.size();
    let mut out = Image::filled(w, h, 0.0f32);
    if w == 0 || h == 0 {
        return Ok(out);
    }
    let r = block_size / 2;
    out.as_mut_slice().par_chunks_mut(w * CHUNK_ROWS).enumerate().for_each(|(chunk, dst)| {
        let y0 = chunk * CHUNK_ROWS;
        let n_out = dst.len() / w;
        let n_in = n_out + 2 * r;
        // Horizontally box-summed products for rows y0 − r .. y0 + n_out + r.
        let mut sums = vec![0.0f32; 3 * n_in * w];
        let mut scratch = TensorRowScratch::new(w, r);
        for k in 0..n_in {
            let y = reflect101(y0 as isize + k as isize - r as isize, h);
            let (xx, rest) = sums[3 * k * w..3 * (k + 1) * w].split_at_mut(w);
            let (xy, yy) = rest.split_at_mut(w);
            scratch.box_summed_products(img, y, xx, xy, yy);
        }
        let mut acc = [vec![0.0f32; w], vec![0.0f32; w], vec![0.0f32; w]];
        for (j, out_row) in dst.chunks_exact_mut(w).enumerate() {
            acc.iter_mut().for_each(|a| a.fill(0.0));
            for k in j..j + block_size {
                for (c, a) in acc.iter_mut().enumerate() {
                    let src = &sums[(3 * k + c) * w..(3 * k + c + 1) * w];
                    a.iter_mut().zip(src).for_each(|(a, &s)| *a += s);
                }
            }
            let [a, b, c] = &acc;
            for x in 0..w {
                let half_diff = 0.5 * (a[x] - c[x]);
                out_row[x] = 0.5 * (a[x] + c[x]) - (half_diff * half_diff + b[x] * b[x]).sqrt();
            }
        }
    });
    Ok(out)
}

/// Per-task buffers for one row of Sobel gradient products.
struct TensorRowScratch {
    r: usize,
    smooth: Vec<f32>,
    diff: Vec<f32>,
    prods: [Vec<f32>; 3],
}

impl TensorRowScratch {
    fn new(w: usize, r: usize) -> Self {
        let padded = || vec![0.0f32; w + 2 * r];
        Self { r, smooth: vec![0.0; w + 2], diff: vec![0.0; w + 2], prods: [padded(), padded(), padded()] }
    }

    /// Writes the `block`-wide horizontal sums of gx², gx·gy, gy² of row `y`.
    fn box_summed_products(
        &mut self,
        img: &GrayF32Image,
        y: usize,
        xx: &mut [f32],
        xy: &mut [f32],
        yy: &mut [f32],
    ) {
        let (w, h) = img.size();
        let r = self.r;
        let above = img.row(reflect101(y as isize - 1, h));
        let here = img.row(y);
        let below = img.row(reflect101(y as isize + 1, h));
        let (smooth, diff) = (&mut self.smooth, &mut self.diff);
        for x in 0..w {
            smooth[x + 1] = above[x] + below[x] + 2.0 * here[x];
            diff[x + 1] = below[x] - above[x];
        }
        let (lo, hi) = (reflect101(-1, w) + 1, reflect101(w as isize, w) + 1);
        smooth[0] = smooth[lo];
        diff[0] = diff[lo];
        smooth[w + 1] = smooth[hi];
        diff[w + 1] = diff[hi];
        let [pxx, pxy, pyy] = &mut self.prods;
        for x in 0..w {
            let gx = 0.125 * (smooth[x + 2] - smooth[x]);
            let gy = 0.125 * (diff[x] + diff[x + 2] + 2.0 * diff[x + 1]);
            pxx[x + r] = gx * gx;
            pxy[x + r] = gx * gy;
            pyy[x + r] = gy * gy;
        }
        for p in [&mut *pxx, &mut *pxy, &mut *pyy] {
            for i in 0..r {
                p[r - 1 - i] = p[r + reflect101(-(i as isize) - 1, w)];
                p[r + w + i] = p[r + reflect101((w + i) as isize, w)];
            }
        }
        for (dst, p) in [(xx, &*pxx), (xy, &*pxy), (yy, &*pyy)] {
            dst.copy_from_slice(&p[..w]);
            for k in 1..=2 * r {
                dst.iter_mut().zip(&p[k..k + w]).for_each(|(d, &s)| *d += s);
            }
        }
    }
}

/// Local maxima of `response` (≥ their 8 neighbours, strictly above `threshold`), excluding the
/// one-pixel border and pixels where `mask` is 0, sorted strongest first (ties by position).
pub fn corner_candidates(response: &GrayF32Image, threshold: f32, mask: Option<&GrayImage>) -> Vec<Corner> {
    let (w, h) = response.size();
    if w < 3 || h < 3 {
        return Vec::new();
    }
    let mut found: Vec<Corner> = (1..h - 1)
        .into_par_iter()
        .flat_map_iter(|y| {
            let (up, row, down) = (response.row(y - 1), response.row(y), response.row(y + 1));
            let mrow = mask.map(|m| m.row(y));
            (1..w - 1).filter_map(move |x| {
                let v = row[x];
                let keep = v > threshold
                    && mrow.is_none_or(|m| m[x] != 0)
                    && v >= row[x - 1]
                    && v >= row[x + 1]
                    && v >= up[x - 1]
                    && v >= up[x]
                    && v >= up[x + 1]
                    && v >= down[x - 1]
                    && v >= down[x]
                    && v >= down[x + 1];
                keep.then_some(Corner { x: x as f32, y: y as f32, response: v })
            })
        })
        .collect();
    found.par_sort_unstable_by(|a, b| {
        b.response.total_cmp(&a.response).then(a.y.total_cmp(&b.y)).then(a.x.total_cmp(&b.x))
    });
    found
}

/// A uniform grid over the image for "is any point within `min_distance`?" queries.
#[derive(Clone, Debug)]
pub struct SpacingGrid {
    cell: f32,
    cols: usize,
    rows: usize,
    min_distance_sq: f32,
    cells: Vec<Vec<[f32; 2]>>,
}

impl SpacingGrid {
    /// An empty grid over a `width × height` pixel image for spacing `min_distance` pixels.
    pub fn new(width: usize, height: usize, min_distance: f32) -> Self {
        let cell = min_distance.max(1.0);
        let cols = ((width as f32 / cell).ceil() as usize).max(1);
        let rows = ((height as f32 / cell).ceil() as usize).max(1);
        Self {
            cell,
            cols,
            rows,
            min_distance_sq: min_distance * min_distance,
            cells: vec![Vec::new(); cols * rows],
        }
    }

    fn cell_of(&self, p: [f32; 2]) -> (usize, usize) {
        let cx = ((p[0] / self.cell).max(0.0) as usize).min(self.cols - 1);
        let cy = ((p[1] / self.cell).max(0.0) as usize).min(self.rows - 1);
        (cx, cy)
    }

    /// Whether no stored point lies strictly closer than the minimum distance to `p`.
    pub fn is_free(&self, p: [f32; 2]) -> bool {
        let (cx, cy) = self.cell_of(p);
        for gy in cy.saturating_sub(1)..(cy + 2).min(self.rows) {
            for gx in cx.saturating_sub(1)..(cx + 2).min(self.cols) {
                for q in &self.cells[gy * self.cols + gx] {
                    let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
                    if dx * dx + dy * dy < self.min_distance_sq {
                        return false;
                    }
                }
            }
        }
        true
    }

    /// Stores `p` (pixels).
    pub fn insert(&mut self, p: [f32; 2]) {
        let (cx, cy) = self.cell_of(p);
        self.cells[cy * self.cols + cx].push(p);
    }
}

/// All Shi–Tomasi corner candidates of `img`: local maxima of the minimum-eigenvalue response
/// (block `block_size`) above `quality_level ×` the image's best response, outside masked-out
/// pixels, strongest first. Empty for texture-less images.
pub fn shi_tomasi_candidates(
    img: &GrayF32Image,
    quality_level: f32,
    block_size: usize,
    mask: Option<&GrayImage>,
) -> Result<Vec<Corner>, CornerError> {
    if !(quality_level > 0.0 && quality_level <= 1.0) {
        return Err(CornerError::BadQuality(quality_level));
    }
    if let Some(m) = mask {
        if m.size() != img.size() {
            return Err(CornerError::MaskSize { mask: m.size(), image: img.size() });
        }
    }
    let response = min_eigen_response(img, block_size)?;
    let best = response.as_slice().par_iter().copied().reduce(|| 0.0f32, f32::max);
    if best <= 0.0 || !best.is_finite() {
        return Ok(Vec::new());
    }
    Ok(corner_candidates(&response, quality_level * best, mask))
}

/// Shi–Tomasi "good features to track": [`shi_tomasi_candidates`] greedily kept strongest first
/// when no kept corner is within `min_distance`, at most `max_corners` (`mask` 0 = excluded).
pub fn good_features_to_track(
    img: &GrayF32Image,
    params: &GoodFeaturesParams,
    mask: Option<&GrayImage>,
) -> Result<Vec<Corner>, CornerError> {
    params.validate()?;
    let candidates = shi_tomasi_candidates(img, params.quality_level, params.block_size, mask)?;
    let mut grid = SpacingGrid::new(img.width(), img.height(), params.min_distance);
    let mut kept = Vec::with_capacity(params.max_corners.min(candidates.len()));
    for c in candidates {
        if kept.len() >= params.max_corners {
            break;
        }
        if grid.is_free([c.x, c.y]) {
            grid.insert([c.x, c.y]);
            kept.push(c);
        }
    }
    Ok(kept)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A checkerboard of `sq`-pixel squares: its inner corners are at integer multiples of `sq`
    /// minus half a pixel (between pixels), so detected corners land within a pixel of them.
    fn checkerboard(w: usize, h: usize, sq: usize) -> GrayF32Image {
        Image::from_fn(w, h, |x, y| if (x / sq + y / sq).is_multiple_of(2) { 200.0 } else { 40.0 })
    }

    #[test]
    fn response_matches_direct_structure_tensor() {
        let img = Image::from_fn(23, 19, |x, y| ((x * 31 + y * 17 + x * y) % 29) as f32 * 5.0);
        let resp = min_eigen_response(&img, 5).unwrap();
        let g = crate::sobel_gradients(&img);
        for &(x, y) in &[(0usize, 0usize), (11, 9), (22, 18), (3, 17)] {
            let (mut a, mut b, mut c) = (0.0f64, 0.0f64, 0.0f64);
            for dy in -2isize..=2 {
                for dx in -2isize..=2 {
                    let xx = reflect101(x as isize + dx, 23);
                    let yy = reflect101(y as isize + dy, 19);
                    let (gx, gy) = (g.gx.get(xx, yy) as f64, g.gy.get(xx, yy) as f64);
                    a += gx * gx;
                    b += gx * gy;
                    c += gy * gy;
                }
            }
            let want = 0.5 * (a + c) - ((0.5 * (a - c)).powi(2) + b * b).sqrt();
            let got = resp.get(x, y) as f64;
            assert!((got - want).abs() < 1e-3 * want.abs().max(1.0), "({x},{y}) {got} vs {want}");
        }
    }

    #[test]
    fn checkerboard_corners_are_found_and_spaced() {
        let img = checkerboard(96, 64, 16);
        let params = GoodFeaturesParams { max_corners: 100, min_distance: 5.0, ..Default::default() };
        let corners = good_features_to_track(&img, &params, None).unwrap();
        // 5 × 3 inner corners at (16k − 0.5, 16m − 0.5).
        assert_eq!(corners.len(), 15, "{corners:?}");
        for c in &corners {
            let (kx, ky) = ((c.x + 0.5) / 16.0, (c.y + 0.5) / 16.0);
            assert!((kx - kx.round()).abs() * 16.0 <= 1.0 && (ky - ky.round()).abs() * 16.0 <= 1.0);
        }
        for (i, a) in corners.iter().enumerate() {
            for b in &corners[i + 1..] {
                assert!((a.x - b.x).hypot(a.y - b.y) >= 5.0);
            }
        }
    }

    #[test]
    fn mask_max_count_and_blank_images() {
        let img = checkerboard(96, 64, 16);
        let mut mask = GrayImage::filled(96, 64, 0);
        for y in 0..64 {
            for x in 0..40 {
                mask.set(x, y, 1);
            }
        }
        let p = GoodFeaturesParams { min_distance: 5.0, ..Default::default() };
        let left = good_features_to_track(&img, &p, Some(&mask)).unwrap();
        assert_eq!(left.len(), 6);
        assert!(left.iter().all(|c| c.x < 40.0));
        let two = good_features_to_track(&img, &GoodFeaturesParams { max_corners: 2, ..p }, None).unwrap();
        assert_eq!(two.len(), 2);
        assert!(good_features_to_track(&Image::filled(50, 40, 0.0), &p, None).unwrap().is_empty());
        assert!(good_features_to_track(&Image::filled(50, 40, 255.0), &p, None).unwrap().is_empty());
        assert!(matches!(
            good_features_to_track(&img, &p, Some(&GrayImage::filled(3, 3, 1))),
            Err(CornerError::MaskSize { .. })
        ));
        assert!(good_features_to_track(&img, &GoodFeaturesParams { block_size: 4, ..p }, None).is_err());
    }
}

//! The 128-d SIFT descriptor: gradients in a rotated window split into 4×4 cells of 8
//! orientation bins, Gaussian-weighted and trilinearly interpolated, normalised, clamped at 0.2,
//! renormalised; optionally mapped to RootSIFT (L1-normalised square roots).

use crate::fast_math;
use markerless_image::GrayF32Image;
use std::f32::consts::TAU;

/// Spatial cells per side.
const CELLS: usize = 4;
/// Orientation bins per cell.
const ORI_BINS: usize = 8;
/// Descriptor length.
pub(crate) const DIM: usize = CELLS * CELLS * ORI_BINS;
/// Cell width in units of the keypoint scale.
const CELL_FACTOR: f32 = 3.0;
/// Clamp of normalised entries (Lowe's illumination-robustness step).
const CLAMP: f32 = 0.2;

/// Descriptor of a keypoint at `(x, y)` (octave pixels) of `img`, orientation `angle` and scale
/// `sigma` (octave pixels), written into `out` (unit L2 norm; all zero on a flat patch).
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+avx512dq", "x86_64+avx2+fma"))]
pub(crate) fn describe(
    img: &GrayF32Image,
    x: f32,
    y: f32,
    angle: f32,
    sigma: f32,
    root: bool,
    out: &mut [f32],
) {
    const HIST_SIDE: usize = CELLS + 2;
    const HIST_ORI: usize = ORI_BINS + 2;
    let (w, h) = img.size();
    let cell = CELL_FACTOR * sigma;
    let radius = ((cell * std::f32::consts::SQRT_2 * (CELLS as f32 + 1.0) * 0.5).round() as isize)
        .min((w as f32).hypot(h as f32) as isize);
    let (cos_t, sin_t) = (angle.cos() / cell, angle.sin() / cell);
    let weight_scale = -1.0 / (0.5 * (CELLS * CELLS) as f32);
    let half = CELLS as f32 / 2.0 - 0.5;
    let mut hist = [0.0f32; HIST_SIDE * HIST_SIDE * HIST_ORI];
    let (cx, cy) = (x.round() as isize, y.round() as isize);
    let (x_lo, x_hi) = ((cx - radius).max(1), (cx + radius).min(w as isize - 2));
    let (y_lo, y_hi) = ((cy - radius).max(1), (cy + radius).min(h as isize - 2));
    if x_lo > x_hi || y_lo > y_hi {
        out.fill(0.0);
        return;
    }
    // The Gaussian weight exp(−(u² + v²)/8) depends on |offset| only, so it factors into
    // per-column and per-row terms in image offsets.
    let gauss = |d: f32| (d * d * weight_scale / (cell * cell)).exp();
    let col_weight: Vec<f32> = (x_lo..=x_hi).map(|px| gauss(px as f32 - x)).collect();
    let n = (x_hi - x_lo + 1) as usize;
    let (mut gx, mut gy, mut ori, mut mag) =
        (vec![0.0f32; n], vec![0.0f32; n], vec![0.0f32; n], vec![0.0f32; n]);
    let (mut base, mut fo) = (vec![0i32; n], vec![0.0f32; n]);
    let mut weights = [vec![0.0f32; n], vec![0.0f32; n], vec![0.0f32; n], vec![0.0f32; n]];
    // Samples land in the histogram while |u|, |v| < CELLS/2 + 1/2 cell widths.
    let reach = CELLS as f32 / 2.0 + 0.5;
    for py in y_lo..=y_hi {
        let dy = py as f32 - y;
        let Some((a, b)) = row_span(cos_t, sin_t, dy, reach, x, (x_lo, x_hi)) else { continue };
        let (i0, i1) = ((a - x_lo) as usize, (b - x_lo) as usize + 1);
        let (up, row, down) = (img.row(py as usize - 1), img.row(py as usize), img.row(py as usize + 1));
        let (px0, px1) = (a as usize, b as usize + 1);
        // Gradients, orientations and weighted magnitudes of the row's span, vectorised.
        let (gx, gy, ori, mag) = (&mut gx[i0..i1], &mut gy[i0..i1], &mut ori[i0..i1], &mut mag[i0..i1]);
        for (((g, &r), &l), (h, (&d, &u))) in gx
            .iter_mut()
            .zip(&row[px0 + 1..px1 + 1])
            .zip(&row[px0 - 1..px1 - 1])
            .zip(gy.iter_mut().zip(down[px0..px1].iter().zip(&up[px0..px1])))
        {
            *g = r - l;
            *h = d - u;
        }
        fast_math::atan2_slice(gy, gx, ori);
        let row_weight = gauss(dy);
        for (((m, &p), &q), &cw) in mag.iter_mut().zip(gx.iter()).zip(gy.iter()).zip(&col_weight[i0..i1]) {
            *m = (p * p + q * q).sqrt() * row_weight * cw;
        }
        // Histogram bin and trilinear weights of each sample, vectorised; `base` −1 outside.
        let (base, fo) = (&mut base[i0..i1], &mut fo[i0..i1]);
        let [w00, w01, w10, w11] = &mut weights;
        let (w00, w01, w10, w11) = (&mut w00[i0..i1], &mut w01[i0..i1], &mut w10[i0..i1], &mut w11[i0..i1]);
        for k in 0..ori.len() {
            let dx = (px0 + k) as f32 - x;
            // Offsets in the keypoint frame, in cell widths.
            let u = dx * cos_t + dy * sin_t;
            let v = -dx * sin_t + dy * cos_t;
            let (cbin, rbin) = (u + half, v + half);
            let inside = rbin > -1.0 && rbin < CELLS as f32 && cbin > -1.0 && cbin < CELLS as f32;
            // Orientation relative to the keypoint, wrapped into [0, 2π) without a division.
            let mut rel = ori[k] - angle;
            rel = if rel < 0.0 { rel + TAU } else { rel };
            rel = if rel < 0.0 { rel + TAU } else { rel };
            let obin = (rel * (ORI_BINS as f32 / TAU)).min(ORI_BINS as f32 - 1e-3);
            // rbin, cbin > −1 inside, so truncation after +1 is the floor (clamped: `3.9999999 + 1`
            // rounds to 5 in f32).
            let (r0, c0, o0) = (
                ((rbin + 1.0) as i32).clamp(0, CELLS as i32),
                ((cbin + 1.0) as i32).clamp(0, CELLS as i32),
                obin as i32,
            );
            let (fr, fc) = (rbin + 1.0 - r0 as f32, cbin + 1.0 - c0 as f32);
            fo[k] = obin - o0 as f32;
            base[k] = if inside { (r0 * HIST_SIDE as i32 + c0) * HIST_ORI as i32 + o0 } else { -1 };
            let m = mag[k];
            w00[k] = m * (1.0 - fr) * (1.0 - fc);
            w01[k] = m * (1.0 - fr) * fc;
            w10[k] = m * fr * (1.0 - fc);
            w11[k] = m * fr * fc;
        }
        for k in (0..ori.len()).filter(|&k| base[k] >= 0) {
            let b = base[k] as usize;
            let (a, f) = (1.0 - fo[k], fo[k]);
            for (offset, w) in [
                (0, w00[k]),
                (HIST_ORI, w01[k]),
                (HIST_SIDE * HIST_ORI, w10[k]),
                ((HIST_SIDE + 1) * HIST_ORI, w11[k]),
            ] {
                hist[b + offset] += w * a;
                hist[b + offset + 1] += w * f;
            }
        }
    }
    for r in 0..CELLS {
        for c in 0..CELLS {
            let base = ((r + 1) * HIST_SIDE + c + 1) * HIST_ORI;
            for o in 0..ORI_BINS {
                // Bin ORI_BINS wraps around to bin 0.
                let wrap = if o == 0 { hist[base + ORI_BINS] } else { 0.0 };
                out[(r * CELLS + c) * ORI_BINS + o] = hist[base + o] + wrap;
            }
        }
    }
    normalise(out, root);
}

/// Columns `[a, b]` (within `cols`) of the row at offset `dy` from the keypoint `x` whose
/// keypoint-frame offsets `u = dx·cos + dy·sin`, `v = −dx·sin + dy·cos` (`cos`, `sin` already
/// divided by the cell width) may satisfy `|u|, |v| < reach`, widened by a pixel against
/// rounding; `None` when no column can. The exact test is still applied per sample.
#[inline(always)]
fn row_span(cos: f32, sin: f32, dy: f32, reach: f32, x: f32, cols: (isize, isize)) -> Option<(isize, isize)> {
    let (mut lo, mut hi) = (f32::NEG_INFINITY, f32::INFINITY);
    // u = cos·dx + sin·dy and v = −sin·dx + cos·dy, each inside (−reach, reach).
    for (slope, offset) in [(cos, sin * dy), (-sin, cos * dy)] {
        if slope.abs() < 1e-9 {
            if offset.abs() >= reach {
                return None;
            }
            continue;
        }
        let (p, q) = ((-reach - offset) / slope, (reach - offset) / slope);
        lo = lo.max(p.min(q));
        hi = hi.min(p.max(q));
    }
    let a = ((x + lo).floor() as isize - 1).max(cols.0);
    let b = ((x + hi).ceil() as isize + 1).min(cols.1);
    (a <= b).then_some((a, b))
}

/// L2-normalises, clamps at [`CLAMP`], renormalises; RootSIFT then takes square roots of the
/// L1-normalised vector (unit L2 norm again). Leaves an all-zero vector unchanged.
#[inline(always)]
fn normalise(d: &mut [f32], root: bool) {
    let norm = d.iter().map(|v| v * v).sum::<f32>().sqrt();
    if norm <= 0.0 {
        return;
    }
    let limit = CLAMP * norm;
    d.iter_mut().for_each(|v| *v = v.min(limit));
    let norm = d.iter().map(|v| v * v).sum::<f32>().sqrt();
    d.iter_mut().for_each(|v| *v /= norm);
    if root {
        let l1: f32 = d.iter().sum();
        d.iter_mut().for_each(|v| *v = (*v / l1).sqrt());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use markerless_image::Image;

    fn blob_texture(x: usize, y: usize) -> f32 {
        let (x, y) = (x as f32, y as f32);
        ((x * 0.31).sin() + (y * 0.23 + x * 0.05).cos() + (0.17 * (x - y)).sin()) * 50.0 + 128.0
    }

    #[test]
    fn descriptor_is_unit_and_clamped() {
        let img = Image::from_fn(80, 80, blob_texture);
        for root in [false, true] {
            let mut d = [0.0f32; DIM];
            describe(&img, 40.3, 39.6, 0.7, 3.0, root, &mut d);
            let n = d.iter().map(|v| v * v).sum::<f32>().sqrt();
            assert!((n - 1.0).abs() < 1e-4, "norm {n}");
            assert!(d.iter().all(|&v| v >= 0.0));
        }
        let mut flat = [0.0f32; DIM];
        describe(&Image::filled(40, 40, 9.0), 20.0, 20.0, 0.0, 2.0, true, &mut flat);
        assert!(flat.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn normalisation_clamps_then_renormalises() {
        // [3, 4] has norm 5; both entries clamp to 0.2·5 = 1, then renormalise to 1/√2.
        let mut d = [0.0f32; DIM];
        d[0] = 3.0;
        d[1] = 4.0;
        normalise(&mut d, false);
        assert!((d[0] - 0.5f32.sqrt()).abs() < 1e-6 && (d[1] - 0.5f32.sqrt()).abs() < 1e-6);
        // RootSIFT: √(v / Σv) = √0.5 each as well.
        normalise(&mut d, true);
        assert!((d[0] - 0.5f32.sqrt()).abs() < 1e-6 && d[2] == 0.0);
    }

    #[test]
    fn row_spans_hold_every_sample_of_the_window() {
        // Brute force over a window: each column whose offsets fall inside the cells lies in
        // the row's span.
        let (x, cell) = (40.3f32, 4.2f32);
        for angle in [0.0f32, 0.4, std::f32::consts::FRAC_PI_2, 2.5, 4.0, 5.9] {
            let (c, s) = (angle.cos() / cell, angle.sin() / cell);
            for dy in -20..=20 {
                let dy = dy as f32 + 0.3;
                let inside: Vec<isize> = (0..=80)
                    .filter(|&px| {
                        let dx = px as f32 - x;
                        (dx * c + dy * s).abs() < 2.5 && (-dx * s + dy * c).abs() < 2.5
                    })
                    .collect();
                match row_span(c, s, dy, 2.5, x, (0, 80)) {
                    Some((a, b)) => assert!(inside.iter().all(|&px| px >= a && px <= b), "{angle} {dy}"),
                    None => assert!(inside.is_empty(), "{angle} {dy}"),
                }
            }
        }
    }

    #[test]
    fn descriptor_is_rotation_invariant() {
        // Rotating the image by 90° about the keypoint and adding 90° to the angle gives the
        // same descriptor (exactly, up to the pixel-grid symmetry of a quarter turn).
        let n = 81;
        let img = Image::from_fn(n, n, blob_texture);
        let rot = Image::from_fn(n, n, |x, y| img.get(y, n - 1 - x));
        // Pixel (p, q) of `img` appears at (n−1−q, p) of `rot`: offsets turn by +90° (+x towards +y).
        let (mut a, mut b) = ([0.0f32; DIM], [0.0f32; DIM]);
        describe(&img, 40.0, 40.0, 1.0, 3.0, false, &mut a);
        describe(&rot, 40.0, 40.0, 1.0 + std::f32::consts::FRAC_PI_2, 3.0, false, &mut b);
        let dot: f32 = a.iter().zip(&b).map(|(p, q)| p * q).sum();
        assert!(dot > 0.99, "dot {dot}");
    }
}

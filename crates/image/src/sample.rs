//! Bilinear sampling at sub-pixel positions (pixel `(0, 0)`'s centre is at `(0.0, 0.0)`).

use crate::GrayF32Image;

/// Bilinear value at `(x, y)` pixels, or `None` outside `[0, w−1] × [0, h−1]` or for non-finite
/// coordinates.
#[inline(always)]
pub fn sample_bilinear(img: &GrayF32Image, x: f32, y: f32) -> Option<f32> {
    let (w, h) = img.size();
    if !(x >= 0.0 && y >= 0.0 && x <= (w as f32 - 1.0) && y <= (h as f32 - 1.0)) {
        return None;
    }
    Some(sample_bilinear_clamped(img, x, y))
}

/// Bilinear value at `(x, y)` pixels with the border pixels repeated outside the image
/// (non-finite coordinates read pixel `(0, 0)`); the image must not be empty.
#[inline(always)]
pub fn sample_bilinear_clamped(img: &GrayF32Image, x: f32, y: f32) -> f32 {
    let (w, h) = img.size();
    let xc = if x.is_finite() { x.clamp(0.0, w as f32 - 1.0) } else { 0.0 };
    let yc = if y.is_finite() { y.clamp(0.0, h as f32 - 1.0) } else { 0.0 };
    let (x0, y0) = (xc.floor() as usize, yc.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (ax, ay) = (xc - x0 as f32, yc - y0 as f32);
    let (r0, r1) = (img.row(y0), img.row(y1));
    let top = r0[x0] + ax * (r0[x1] - r0[x0]);
    let bottom = r1[x0] + ax * (r1[x1] - r1[x0]);
    top + ay * (bottom - top)
}

/// Fills `out` (row-major, `rows` rows of `stride ≥ cols` values) with bilinear samples on the
/// unit grid whose first sample is at `(x0, y0)` pixels: `out[j * stride + i] = I(x0 + i, y0 + j)`
/// for `i < cols`; the `stride − cols` padding values of each row are left untouched.
///
/// All samples share one set of interpolation weights, so when the grid lies inside the image
/// this is four multiply-adds per sample over contiguous rows; grids that cross the border fall
/// back to border-repeating samples. Returns whether the grid lay fully inside the image.
/// `out.len()` must be `stride * rows` and the image must not be empty.
#[inline(always)]
pub fn sample_grid(
    img: &GrayF32Image,
    (x0, y0): (f32, f32),
    (cols, rows): (usize, usize),
    out: &mut [f32],
    stride: usize,
) -> bool {
    debug_assert!(stride >= cols && out.len() == stride * rows);
    let (w, h) = img.size();
    let finite = x0.is_finite() && y0.is_finite();
    let (x0, y0) = (if x0.is_finite() { x0 } else { 0.0 }, if y0.is_finite() { y0 } else { 0.0 });
    // Far-off grids read only border pixels; clamping keeps the integer arithmetic in range.
    let (x0, y0) = (
        x0.clamp(-2.0 * (cols + w) as f32, 2.0 * w as f32),
        y0.clamp(-2.0 * (rows + h) as f32, 2.0 * h as f32),
    );
    let (fx, fy) = (x0.floor(), y0.floor());
    let (ax, ay) = (x0 - fx, y0 - fy);
    let inside =
        finite && fx >= 0.0 && fy >= 0.0 && fx + (cols as f32) < w as f32 && fy + (rows as f32) < h as f32;
    let weights = [(1.0 - ax) * (1.0 - ay), ax * (1.0 - ay), (1.0 - ax) * ay, ax * ay];
    let (ix, iy) = (fx as isize, fy as isize);
    let clamp_row = |v: isize| v.clamp(0, h as isize - 1) as usize;
    for (j, out_row) in out.chunks_exact_mut(stride).enumerate() {
        let y = iy + j as isize;
        blend_row(img.row(clamp_row(y)), img.row(clamp_row(y + 1)), ix, weights, &mut out_row[..cols]);
    }
    inside
}

/// One row of a bilinear grid: `out[i]` blends columns `ix + i` and `ix + i + 1` of rows `r0`
/// (above) and `r1` (below) with `weights` `[w00, w01, w10, w11]`, repeating edge pixels for
/// columns outside the row. The inside stretch is a plain multiply-add loop over contiguous data.
#[inline(always)]
fn blend_row(r0: &[f32], r1: &[f32], ix: isize, weights: [f32; 4], out: &mut [f32]) {
    let (w, cols) = (r0.len() as isize, out.len() as isize);
    // Columns i < lo have both neighbours left of the image, i >= hi both at or right of its
    // last pixel; in between both neighbours are real pixels.
    let lo = (-ix).clamp(0, cols) as usize;
    let hi = (w - 1 - ix).clamp(lo as isize, cols) as usize;
    let [w00, w01, w10, w11] = weights;
    let edge = |c: usize| (w00 + w01) * r0[c] + (w10 + w11) * r1[c];
    out[..lo].fill(edge(0));
    if hi > lo {
        let x = (ix + lo as isize) as usize;
        let n = hi - lo;
        let (a0, a1) = (&r0[x..x + n], &r0[x + 1..x + 1 + n]);
        let (b0, b1) = (&r1[x..x + n], &r1[x + 1..x + 1 + n]);
        for ((((o, &p00), &p01), &p10), &p11) in out[lo..hi].iter_mut().zip(a0).zip(a1).zip(b0).zip(b1) {
            *o = w00 * p00 + w01 * p01 + w10 * p10 + w11 * p11;
        }
    }
    out[hi..].fill(edge(r0.len() - 1));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Image;

    #[test]
    fn bilinear_is_exact_on_planes_and_at_pixel_centres() {
        let img = Image::from_fn(10, 8, |x, y| 2.0 * x as f32 + 3.0 * y as f32 + 1.0);
        assert_eq!(sample_bilinear(&img, 3.0, 4.0), Some(img.get(3, 4)));
        let v = sample_bilinear(&img, 3.25, 4.5).unwrap();
        assert!((v - (2.0 * 3.25 + 3.0 * 4.5 + 1.0)).abs() < 1e-5);
        assert_eq!(sample_bilinear(&img, 9.0, 7.0), Some(img.get(9, 7)));
        assert_eq!(sample_bilinear(&img, 9.01, 1.0), None);
        assert_eq!(sample_bilinear(&img, -0.01, 1.0), None);
        assert_eq!(sample_bilinear(&img, f32::NAN, 1.0), None);
        assert_eq!(sample_bilinear_clamped(&img, -5.0, 100.0), img.get(0, 7));
    }

    #[test]
    fn grid_matches_pointwise_sampling_inside_and_across_borders() {
        let img = Image::from_fn(12, 9, |x, y| ((x * 7 + y * 13) % 17) as f32);
        for &(x0, y0) in &[(1.3f32, 2.6f32), (-1.5, 0.2), (8.9, 6.1), (-40.2, 30.7), (10.5, -0.5)] {
            let mut out = vec![-1.0; 5 * 3];
            let inside = sample_grid(&img, (x0, y0), (4, 3), &mut out, 5);
            assert_eq!(inside, x0 >= 0.0 && y0 >= 0.0 && x0 + 4.0 < 12.0 && y0 + 3.0 < 9.0);
            for j in 0..3 {
                for i in 0..4 {
                    let want = sample_bilinear_clamped(&img, x0 + i as f32, y0 + j as f32);
                    assert!((out[j * 5 + i] - want).abs() < 1e-4);
                }
                assert_eq!(out[j * 5 + 4], -1.0, "padding untouched");
            }
        }
    }
}

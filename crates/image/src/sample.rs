//! Bilinear sampling at sub-pixel positions (pixel `(0, 0)`'s centre is at `(0.0, 0.0)`).

use crate::GrayF32Image;

/// Bilinear value at `(x, y)` pixels, or `None` outside `[0, w−1] × [0, h−1]` or for non-finite
/// coordinates.
#[inline]
pub fn sample_bilinear(img: &GrayF32Image, x: f32, y: f32) -> Option<f32> {
    let (w, h) = img.size();
    if !(x >= 0.0 && y >= 0.0 && x <= (w as f32 - 1.0) && y <= (h as f32 - 1.0)) {
        return None;
    }
    Some(sample_bilinear_clamped(img, x, y))
}

/// Bilinear value at `(x, y)` pixels with the border pixels repeated outside the image
/// (non-finite coordinates read pixel `(0, 0)`); the image must not be empty.
#[inline]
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

/// Fills `out` (row-major `cols × rows`) with bilinear samples on the unit grid whose first
/// sample is at `(x0, y0)` pixels: `out[j * cols + i] = I(x0 + i, y0 + j)`.
///
/// All samples share one set of interpolation weights, so when the grid lies inside the image
/// this is four multiply-adds per sample over contiguous rows; grids that cross the border fall
/// back to border-repeating samples. Returns whether the grid lay fully inside the image.
/// `out.len()` must be `cols * rows` and the image must not be empty.
pub fn sample_grid(img: &GrayF32Image, x0: f32, y0: f32, cols: usize, rows: usize, out: &mut [f32]) -> bool {
    debug_assert_eq!(out.len(), cols * rows);
    let (w, h) = img.size();
    let (fx, fy) = (x0.floor(), y0.floor());
    let inside = fx >= 0.0
        && fy >= 0.0
        && fx + (cols as f32) < w as f32
        && fy + (rows as f32) < h as f32
        && x0.is_finite()
        && y0.is_finite();
    if !inside {
        for (j, out_row) in out.chunks_exact_mut(cols).enumerate() {
            for (i, o) in out_row.iter_mut().enumerate() {
                *o = sample_bilinear_clamped(img, x0 + i as f32, y0 + j as f32);
            }
        }
        return false;
    }
    let (ix, iy) = (fx as usize, fy as usize);
    let (ax, ay) = (x0 - fx, y0 - fy);
    let w00 = (1.0 - ax) * (1.0 - ay);
    let w01 = ax * (1.0 - ay);
    let w10 = (1.0 - ax) * ay;
    let w11 = ax * ay;
    for (j, out_row) in out.chunks_exact_mut(cols).enumerate() {
        let r0 = &img.row(iy + j)[ix..ix + cols + 1];
        let r1 = &img.row(iy + j + 1)[ix..ix + cols + 1];
        let (a0, a1) = (&r0[..cols], &r0[1..]);
        let (b0, b1) = (&r1[..cols], &r1[1..]);
        for i in 0..cols {
            out_row[i] = w00 * a0[i] + w01 * a1[i] + w10 * b0[i] + w11 * b1[i];
        }
    }
    true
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
        for &(x0, y0) in &[(1.3f32, 2.6f32), (-1.5, 0.2), (8.9, 6.1)] {
            let mut out = vec![0.0; 4 * 3];
            let inside = sample_grid(&img, x0, y0, 4, 3, &mut out);
            assert_eq!(inside, x0 >= 0.0 && x0 + 4.0 < 12.0 && y0 + 3.0 < 9.0);
            for j in 0..3 {
                for i in 0..4 {
                    let want = sample_bilinear_clamped(&img, x0 + i as f32, y0 + j as f32);
                    assert!((out[j * 4 + i] - want).abs() < 1e-4);
                }
            }
        }
    }
}

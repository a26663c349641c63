//! Separable Gaussian blur for the scale spaces: symmetric taps folded in pairs, the vertical
//! pass and the horizontal pass fused row by row (no intermediate image), reflect-101 borders
//! (index −1 reads 1), rows in parallel with rayon.

use markerless_image::{GrayF32Image, GrayImage, Image};
use rayon::prelude::*;

/// The right half `[k0, k1, …, kr]` of a normalised Gaussian of `sigma` pixels and radius ⌈3σ⌉.
pub(crate) fn half_kernel(sigma: f32) -> Vec<f32> {
    let radius = (3.0 * sigma).ceil().max(1.0) as usize;
    let full: Vec<f32> = (0..=radius).map(|i| (-((i * i) as f32) / (2.0 * sigma * sigma)).exp()).collect();
    let sum = full[0] + 2.0 * full[1..].iter().sum::<f32>();
    full.into_iter().map(|v| v / sum).collect()
}

/// Reflect-101 index of `i` into `0..n` (`n` ≥ 2, `i` at most `n − 2` outside).
#[inline(always)]
fn reflect(i: isize, n: usize) -> usize {
    let n = n as isize;
    let i = if i < 0 { -i } else { i };
    (if i >= n { 2 * (n - 1) - i } else { i }) as usize
}

/// The half kernel cut to a radius the image can reflect (`side − 1`) and renormalised.
fn fitted(img: &GrayF32Image, half: &[f32]) -> Vec<f32> {
    let r = (half.len() - 1).min(img.width() - 1).min(img.height() - 1);
    let sum = half[0] + 2.0 * half[1..=r].iter().sum::<f32>();
    half[..=r].iter().map(|k| k / sum).collect()
}

/// `img` (8-bit) convolved with the symmetric kernel whose right half is `half` along both axes
/// and rounded, in fixed point as OpenCV's 8-bit Gaussian blur: taps scaled to sum to 256, the
/// vertical pass in `u16`, the horizontal one in `u32`. The radius must be below both sides.
pub(crate) fn blur_u8(img: &GrayImage, half: &[f32]) -> GrayImage {
    let (w, h) = img.size();
    let r = half.len() - 1;
    if w <= r || h <= r {
        return img.clone();
    }
    // Integer taps summing to exactly 256 (the rounding remainder goes to the centre).
    let mut k: Vec<u16> = half.iter().map(|&v| (v * 256.0).round() as u16).collect();
    let total = k[0] + 2 * k[1..].iter().sum::<u16>();
    k[0] = (k[0] + 256).saturating_sub(total);
    let mut out = Image::filled(w, h, 0u8);
    out.as_mut_slice().par_chunks_mut(w).enumerate().for_each_init(
        || (vec![0u16; w + 2 * r], vec![0u32; w]),
        |(col, acc), (y, dst)| blur_u8_row(img, &k, y, col, acc, dst),
    );
    out
}

/// Row `y` of [`blur_u8`] with integer taps `k` (right half, summing to 256 over both sides)
/// into `dst`, with scratch `col` (`width + 2r` values) and `acc` (`width`). Compiled also for
/// AVX-512 (F, BW, VL, DQ) and for AVX2, chosen at run time (integer arithmetic: same results).
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+avx512dq", "x86_64+avx2+fma"))]
fn blur_u8_row(img: &GrayImage, k: &[u16], y: usize, col: &mut [u16], acc: &mut [u32], dst: &mut [u8]) {
    let (w, h) = img.size();
    let r = k.len() - 1;
    let mid = &mut col[r..r + w];
    mid.iter_mut().zip(img.row(y)).for_each(|(m, &c)| *m = k[0] * u16::from(c));
    for (i, &ki) in k.iter().enumerate().skip(1) {
        let up = img.row(reflect(y as isize - i as isize, h));
        let down = img.row(reflect((y + i) as isize, h));
        for ((m, &p), &q) in mid.iter_mut().zip(up).zip(down) {
            *m += ki * (u16::from(p) + u16::from(q));
        }
    }
    reflect_ends(col, r, w);
    acc.iter_mut().zip(&col[r..r + w]).for_each(|(a, &c)| *a = u32::from(k[0]) * u32::from(c));
    for (i, &ki) in k.iter().enumerate().skip(1) {
        let (p, q) = (&col[r - i..r - i + w], &col[r + i..r + i + w]);
        for ((a, &p), &q) in acc.iter_mut().zip(p).zip(q) {
            *a += u32::from(ki) * (u32::from(p) + u32::from(q));
        }
    }
    dst.iter_mut().zip(acc.iter()).for_each(|(d, &a)| *d = ((a + (1 << 15)) >> 16) as u8);
}

/// Fills the `r` values at each end of `col` (a row of `w` values in its middle) with the
/// middle's values reflected about its ends, as [`reflect`] does.
#[inline(always)]
fn reflect_ends<T: Copy>(col: &mut [T], r: usize, w: usize) {
    for i in 1..=r {
        col[r - i] = col[r + reflect(-(i as isize), w)];
        col[r + w - 1 + i] = col[r + reflect((w - 1 + i) as isize, w)];
    }
}

/// Blurred row `y` into `dst`: the vertical pass (pairs of rows symmetric about `y`) into the
/// middle of `col` (scratch of `width + 2r` values), its ends reflected, then the horizontal pass.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+avx512dq", "x86_64+avx2+fma"))]
fn blur_row(img: &GrayF32Image, half: &[f32], y: usize, col: &mut [f32], dst: &mut [f32]) {
    let (w, h) = img.size();
    let r = half.len() - 1;
    let mid = &mut col[r..r + w];
    mid.iter_mut().zip(img.row(y)).for_each(|(m, &c)| *m = half[0] * c);
    for (i, &k) in half.iter().enumerate().skip(1) {
        let up = img.row(reflect(y as isize - i as isize, h));
        let down = img.row(reflect((y + i) as isize, h));
        for ((m, &p), &q) in mid.iter_mut().zip(up).zip(down) {
            *m += k * (p + q);
        }
    }
    reflect_ends(col, r, w);
    dst.iter_mut().zip(&col[r..r + w]).for_each(|(d, &c)| *d = half[0] * c);
    for (i, &k) in half.iter().enumerate().skip(1) {
        let (p, q) = (&col[r - i..r - i + w], &col[r + i..r + i + w]);
        for ((d, &p), &q) in dst.iter_mut().zip(p).zip(q) {
            *d += k * (p + q);
        }
    }
}

/// `img` convolved with the symmetric kernel whose right half is `half` along both axes.
/// Kernels wider than the image are cut to a radius of `side − 1` and renormalised.
pub(crate) fn blur_symmetric(img: &GrayF32Image, half: &[f32]) -> GrayF32Image {
    let (w, h) = img.size();
    if w < 2 || h < 2 {
        return img.clone();
    }
    let half = fitted(img, half);
    let r = half.len() - 1;
    let mut out = crate::spare::scratch(w, h);
    out.as_mut_slice()
        .par_chunks_mut(w)
        .enumerate()
        .for_each_init(|| vec![0.0f32; w + 2 * r], |col, (y, dst)| blur_row(img, &half, y, col, dst));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_reference_separable_blur() {
        let img = Image::from_fn(37, 23, |x, y| ((x * 17 + y * 29) % 41) as f32 + 0.1 * (x * y) as f32);
        for sigma in [0.7f32, 1.6, 3.1] {
            let ours = blur_symmetric(&img, &half_kernel(sigma));
            let reference = markerless_image::gaussian_blur(&img, sigma).unwrap();
            for (a, b) in ours.as_slice().iter().zip(reference.as_slice()) {
                assert!((a - b).abs() < 1e-3, "σ {sigma}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn fixed_point_blur_is_within_one_and_a_half_levels_of_the_float_blur() {
        let img = Image::from_fn(41, 29, |x, y| ((x * 37 + y * 91) % 256) as u8);
        // ORB's 7-tap σ = 2 kernel, normalised over its 7 taps.
        let raw = &half_kernel(2.0)[..4];
        let sum = raw[0] + 2.0 * raw[1..].iter().sum::<f32>();
        let half: Vec<f32> = raw.iter().map(|k| k / sum).collect();
        let float = blur_symmetric(&img.to_f32(), &half);
        let fixed = blur_u8(&img, &half);
        for (a, b) in fixed.as_slice().iter().zip(float.as_slice()) {
            assert!((f32::from(*a) - b).abs() <= 1.5, "{a} vs {b}");
        }
    }

    #[test]
    fn kernels_wider_than_the_image_stay_normalised() {
        let img = Image::filled(3, 2, 5.0f32);
        let out = blur_symmetric(&img, &half_kernel(4.0));
        assert!(out.as_slice().iter().all(|&v| (v - 5.0).abs() < 1e-3), "{:?}", out.as_slice());
    }
}

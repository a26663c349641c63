//! Separable Gaussian blur for the scale spaces: symmetric taps folded in pairs, the vertical
//! pass and the horizontal pass fused row by row (no intermediate image), reflect-101 borders
//! (index −1 reads 1), rows in parallel with rayon.

use markerless_image::{GrayF32Image, Image};
use rayon::prelude::*;

/// The right half `[k0, k1, …, kr]` of a normalised Gaussian of `sigma` pixels and radius ⌈3σ⌉.
pub(crate) fn half_kernel(sigma: f32) -> Vec<f32> {
    let radius = (3.0 * sigma).ceil().max(1.0) as usize;
    let full: Vec<f32> = (0..=radius).map(|i| (-((i * i) as f32) / (2.0 * sigma * sigma)).exp()).collect();
    let sum = full[0] + 2.0 * full[1..].iter().sum::<f32>();
    full.into_iter().map(|v| v / sum).collect()
}

/// Reflect-101 index of `i` into `0..n` (`n` ≥ 2, `i` at most `n − 2` outside).
#[inline]
fn reflect(i: isize, n: usize) -> usize {
    let n = n as isize;
    let i = if i < 0 { -i } else { i };
    (if i >= n { 2 * (n - 1) - i } else { i }) as usize
}

/// `img` convolved with the symmetric kernel whose right half is `half` along both axes.
/// Kernels wider than the image are cut to a radius of `side − 1` and renormalised.
pub(crate) fn blur_symmetric(img: &GrayF32Image, half: &[f32]) -> GrayF32Image {
    let (w, h) = img.size();
    if w < 2 || h < 2 {
        return img.clone();
    }
    let r = (half.len() - 1).min(w - 1).min(h - 1);
    let sum = half[0] + 2.0 * half[1..=r].iter().sum::<f32>();
    let half: Vec<f32> = half[..=r].iter().map(|k| k / sum).collect();
    let mut out = Image::filled(w, h, 0.0f32);
    out.as_mut_slice().par_chunks_mut(w).enumerate().for_each_init(
        || vec![0.0f32; w + 2 * r],
        |col, (y, dst)| {
            // Vertical pass into the middle of `col`, pairs of rows symmetric about y.
            let mid = &mut col[r..r + w];
            let centre = img.row(y);
            mid.iter_mut().zip(centre).for_each(|(m, &c)| *m = half[0] * c);
            for (i, &k) in half.iter().enumerate().skip(1) {
                let a = img.row(reflect(y as isize - i as isize, h));
                let b = img.row(reflect((y + i) as isize, h));
                for ((m, &p), &q) in mid.iter_mut().zip(a).zip(b) {
                    *m += k * (p + q);
                }
            }
            for i in 1..=r {
                col[r - i] = col[r + reflect(-(i as isize), w)];
                col[r + w - 1 + i] = col[r + reflect((w - 1 + i) as isize, w)];
            }
            // Horizontal pass.
            dst.iter_mut().zip(&col[r..r + w]).for_each(|(d, &c)| *d = half[0] * c);
            for (i, &k) in half.iter().enumerate().skip(1) {
                let (a, b) = (&col[r - i..r - i + w], &col[r + i..r + i + w]);
                for ((d, &p), &q) in dst.iter_mut().zip(a).zip(b) {
                    *d += k * (p + q);
                }
            }
        },
    );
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
    fn kernels_wider_than_the_image_stay_normalised() {
        let img = Image::filled(3, 2, 5.0f32);
        let out = blur_symmetric(&img, &half_kernel(4.0));
        assert!(out.as_slice().iter().all(|&v| (v - 5.0).abs() < 1e-3), "{:?}", out.as_slice());
    }
}

//! Separable Gaussian blur and Scharr/Sobel image gradients on `GrayF32Image`.
//!
//! Borders are handled by mirror reflection without repeating the edge pixel ("reflect 101",
//! OpenCV's default: index −1 reads 1, index `n` reads `n − 2`). Rows are processed in parallel
//! with rayon; run inside a one-thread `rayon::ThreadPool` to stay single-threaded.

use rayon::prelude::*;

use crate::{GrayF32Image, Image};

/// A filter was given parameters it cannot work with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilterError {
    /// The Gaussian standard deviation was not a finite positive number of pixels.
    #[error("Gaussian sigma must be a finite number > 0 pixels, got {0}")]
    BadSigma(f32),
    /// A convolution kernel was empty or of even length.
    #[error("convolution kernel length must be odd and > 0, got {0}")]
    BadKernel(usize),
}

/// Reflect-101 index into `0..n` for an index that may lie up to `n − 1` outside it.
#[inline]
pub(crate) fn reflect101(i: isize, n: usize) -> usize {
    let n = n as isize;
    if n == 1 {
        return 0;
    }
    let mut i = i;
    // Periodic with period 2(n − 1); fold until inside (one fold suffices for small overhangs).
    let period = 2 * (n - 1);
    i = i.rem_euclid(period);
    if i >= n {
        i = period - i;
    }
    i as usize
}

/// Normalised 1-D Gaussian kernel of standard deviation `sigma` pixels and radius ⌈3σ⌉.
pub fn gaussian_kernel(sigma: f32) -> Result<Vec<f32>, FilterError> {
    if !(sigma.is_finite() && sigma > 0.0) {
        return Err(FilterError::BadSigma(sigma));
    }
    let radius = (3.0 * sigma).ceil() as isize;
    let mut k: Vec<f32> =
        (-radius..=radius).map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp()).collect();
    let sum: f32 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= sum);
    Ok(k)
}

/// Copies `row` into `padded` with `r` reflect-101 pixels on each side (`padded.len() == row.len() + 2r`).
#[inline]
fn pad_row(row: &[f32], r: usize, padded: &mut [f32]) {
    let n = row.len();
    padded[r..r + n].copy_from_slice(row);
    for i in 0..r {
        padded[r - 1 - i] = row[reflect101(-(i as isize) - 1, n)];
        padded[r + n + i] = row[reflect101((n + i) as isize, n)];
    }
}

/// Convolves `img` with `kx` along rows and then `ky` along columns (kernels of odd length,
/// centred, applied as correlation). Output has the input's size.
pub fn convolve_separable(img: &GrayF32Image, kx: &[f32], ky: &[f32]) -> Result<GrayF32Image, FilterError> {
    for k in [kx, ky] {
        if k.is_empty() || k.len().is_multiple_of(2) {
            return Err(FilterError::BadKernel(k.len()));
        }
    }
    let (w, h) = img.size();
    if w == 0 || h == 0 {
        return Ok(img.clone());
    }
    let (rx, ry) = (kx.len() / 2, ky.len() / 2);
    let mut tmp = Image::filled(w, h, 0.0f32);
    tmp.as_mut_slice().par_chunks_mut(w).enumerate().for_each_init(
        || vec![0.0f32; w + 2 * rx],
        |padded, (y, out)| {
            pad_row(img.row(y), rx, padded);
            out.fill(0.0);
            for (i, &k) in kx.iter().enumerate() {
                let src = &padded[i..i + w];
                out.iter_mut().zip(src).for_each(|(o, &s)| *o += k * s);
            }
        },
    );
    let mut out = Image::filled(w, h, 0.0f32);
    out.as_mut_slice().par_chunks_mut(w).enumerate().for_each(|(y, dst)| {
        dst.fill(0.0);
        for (i, &k) in ky.iter().enumerate() {
            let src = tmp.row(reflect101(y as isize + i as isize - ry as isize, h));
            dst.iter_mut().zip(src).for_each(|(o, &s)| *o += k * s);
        }
    });
    Ok(out)
}

/// Gaussian blur with standard deviation `sigma` pixels in both directions.
pub fn gaussian_blur(img: &GrayF32Image, sigma: f32) -> Result<GrayF32Image, FilterError> {
    let k = gaussian_kernel(sigma)?;
    convolve_separable(img, &k, &k)
}

/// Horizontal and vertical intensity derivatives, in intensity units per pixel
/// (`gx` = ∂I/∂x towards +x/right, `gy` = ∂I/∂y towards +y/down).
#[derive(Clone, Debug, PartialEq)]
pub struct Gradients {
    /// ∂I/∂x per pixel.
    pub gx: GrayF32Image,
    /// ∂I/∂y per pixel.
    pub gy: GrayF32Image,
}

/// 3×3 derivative operator: smoothing weights `[s, c, s]` across, central difference along.
#[derive(Clone, Copy)]
struct Derivative3 {
    side: f32,
    centre: f32,
}

impl Derivative3 {
    /// Normalisation that turns the raw response into intensity units per pixel.
    fn norm(self) -> f32 {
        1.0 / (2.0 * (2.0 * self.side + self.centre))
    }
}

fn gradients3(img: &GrayF32Image, op: Derivative3) -> Gradients {
    let (w, h) = img.size();
    let mut gx = Image::filled(w, h, 0.0f32);
    let mut gy = Image::filled(w, h, 0.0f32);
    if w == 0 || h == 0 {
        return Gradients { gx, gy };
    }
    let (s, c, norm) = (op.side, op.centre, op.norm());
    gx.as_mut_slice().par_chunks_mut(w).zip(gy.as_mut_slice().par_chunks_mut(w)).enumerate().for_each_init(
        || (vec![0.0f32; w + 2], vec![0.0f32; w + 2]),
        |(smooth, diff), (y, (ox, oy))| {
            let above = img.row(reflect101(y as isize - 1, h));
            let here = img.row(y);
            let below = img.row(reflect101(y as isize + 1, h));
            for x in 0..w {
                smooth[x + 1] = s * (above[x] + below[x]) + c * here[x];
                diff[x + 1] = below[x] - above[x];
            }
            let (l, r) = (reflect101(-1, w) + 1, reflect101(w as isize, w) + 1);
            smooth[0] = smooth[l];
            diff[0] = diff[l];
            smooth[w + 1] = smooth[r];
            diff[w + 1] = diff[r];
            for x in 0..w {
                ox[x] = norm * (smooth[x + 2] - smooth[x]);
                oy[x] = norm * (s * (diff[x] + diff[x + 2]) + c * diff[x + 1]);
            }
        },
    );
    Gradients { gx, gy }
}

/// Scharr gradients (weights 3, 10, 3), normalised to intensity units per pixel.
pub fn scharr_gradients(img: &GrayF32Image) -> Gradients {
    gradients3(img, Derivative3 { side: 3.0, centre: 10.0 })
}

/// Sobel 3×3 gradients (weights 1, 2, 1), normalised to intensity units per pixel.
pub fn sobel_gradients(img: &GrayF32Image) -> Gradients {
    gradients3(img, Derivative3 { side: 1.0, centre: 2.0 })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflect101_matches_opencv() {
        assert_eq!(reflect101(-1, 5), 1);
        assert_eq!(reflect101(-2, 5), 2);
        assert_eq!(reflect101(5, 5), 3);
        assert_eq!(reflect101(6, 5), 2);
        assert_eq!(reflect101(3, 1), 0);
    }

    #[test]
    fn gaussian_kernel_is_normalised_and_symmetric() {
        let k = gaussian_kernel(1.5).unwrap();
        assert_eq!(k.len(), 11);
        assert!((k.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert!((k[0] - k[10]).abs() < 1e-9);
        assert!(gaussian_kernel(0.0).is_err());
        assert!(gaussian_kernel(f32::NAN).is_err());
    }

    #[test]
    fn blur_keeps_constant_and_linear_ramps() {
        // A Gaussian preserves constants and (away from borders) linear ramps exactly.
        let ramp = Image::from_fn(40, 30, |x, y| 2.0 * x as f32 + 0.5 * y as f32 + 10.0);
        let b = gaussian_blur(&ramp, 1.2).unwrap();
        for y in 5..25 {
            for x in 5..35 {
                assert!((b.get(x, y) - ramp.get(x, y)).abs() < 1e-3);
            }
        }
        let c = gaussian_blur(&Image::filled(7, 3, 42.0), 2.0).unwrap();
        assert!(c.as_slice().iter().all(|v| (v - 42.0).abs() < 1e-4));
    }

    #[test]
    fn blur_variance_matches_sigma() {
        // Blurring a single impulse yields the kernel; its second moment is σ² (sampled).
        let mut img = Image::filled(41, 41, 0.0f32);
        img.set(20, 20, 1.0);
        let b = gaussian_blur(&img, 2.0).unwrap();
        let var: f32 = (0..41).map(|x| b.get(x, 20) * ((x as f32 - 20.0).powi(2))).sum::<f32>()
            / (0..41).map(|x| b.get(x, 20)).sum::<f32>();
        assert!((var - 4.0).abs() < 0.05, "variance {var}");
    }

    #[test]
    fn gradients_of_a_plane_are_exact() {
        let plane = Image::from_fn(20, 15, |x, y| 3.0 * x as f32 - 1.5 * y as f32);
        for g in [scharr_gradients(&plane), sobel_gradients(&plane)] {
            for y in 1..14 {
                for x in 1..19 {
                    assert!((g.gx.get(x, y) - 3.0).abs() < 1e-4);
                    assert!((g.gy.get(x, y) + 1.5).abs() < 1e-4);
                }
            }
            // Reflect-101 makes the derivative vanish on the border columns.
            assert_eq!(g.gx.get(0, 5), 0.0);
        }
    }
}

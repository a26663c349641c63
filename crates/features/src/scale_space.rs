//! Gaussian and difference-of-Gaussian scale space (Lowe 2004): octaves of `layers + 3` blurred
//! images with σ growing by `2^(1/layers)` per image, and their `layers + 2` differences.

use crate::blur::{blur_symmetric, half_kernel};
use crate::spare;
use markerless_image::GrayF32Image;
use rayon::prelude::*;

/// Blur the camera is assumed to have applied already, pixels.
const ASSUMED_BLUR: f32 = 0.5;

/// One octave: all images share one size.
pub(crate) struct Octave {
    /// The Gaussian images the descriptors sample, i = 1..=layers: `gauss[i − 1]` has
    /// σ = `sigma · 2^(i/layers)` in octave pixels (the others only feed the DoG).
    pub gauss: Vec<GrayF32Image>,
    /// `gauss[i + 1] − gauss[i]`.
    pub dog: Vec<GrayF32Image>,
    /// Octave index: −1 for the upsampled base, then 0, 1, ...
    pub index: i32,
    /// Input-image pixels per octave pixel (`2^index`).
    pub to_input: f32,
}

impl Drop for Octave {
    /// Hands the images back for the next octave or photo.
    fn drop(&mut self) {
        std::mem::take(&mut self.gauss)
            .into_iter()
            .chain(std::mem::take(&mut self.dog))
            .for_each(spare::recycle);
    }
}

/// Doubles the resolution by linear interpolation so that output pixel `2x` is input pixel `x`
/// (exact halving maps coordinates back): `(2w − 1) × (2h − 1)` pixels.
fn upsample2(img: &GrayF32Image) -> GrayF32Image {
    let (w, h) = img.size();
    let (uw, uh) = (2 * w - 1, 2 * h - 1);
    let mut out = spare::scratch(uw, uh);
    out.as_mut_slice().par_chunks_mut(uw).enumerate().for_each(|(y, dst)| {
        let (y0, odd_y) = (y / 2, y % 2 == 1);
        let r0 = img.row(y0);
        let r1 = img.row(if odd_y { y0 + 1 } else { y0 });
        for (x, o) in dst.iter_mut().enumerate() {
            let (x0, odd_x) = (x / 2, x % 2 == 1);
            let x1 = if odd_x { x0 + 1 } else { x0 };
            *o = 0.25 * (r0[x0] + r0[x1] + r1[x0] + r1[x1]);
        }
    });
    out
}

/// Keeps every other pixel: output pixel `x` is input pixel `2x`.
fn half_sample(img: &GrayF32Image) -> GrayF32Image {
    let (w, h) = img.size();
    let mut out = spare::scratch(w.div_ceil(2), h.div_ceil(2));
    for (y, row) in out.rows_mut().enumerate() {
        let src = img.row(2 * y);
        row.iter_mut().enumerate().for_each(|(x, o)| *o = src[2 * x]);
    }
    out
}

/// Blurs by `sigma`, skipping negligible blurs (the kernel would be a delta).
fn blur(img: &GrayF32Image, sigma: f32) -> GrayF32Image {
    if sigma < 0.05 {
        img.clone()
    } else {
        blur_symmetric(img, &half_kernel(sigma))
    }
}

/// The octave layout: scales per octave, base σ and the incremental blurs.
pub(crate) struct ScaleSpace {
    /// Scales per octave (DoG layers searched).
    layers: usize,
    /// σ of the first image of each octave, octave pixels.
    sigma: f32,
    /// Incremental σ taking image i to image i + 1 within an octave.
    steps: Vec<f32>,
    /// Octaves stop once a side would drop below this many pixels.
    min_side: usize,
}

impl ScaleSpace {
    /// A layout of `layers` scales per octave starting at `sigma`; octaves end below `min_side`.
    pub(crate) fn new(layers: usize, sigma: f32, min_side: usize) -> Self {
        let k = 2f32.powf(1.0 / layers as f32);
        let steps = (1..layers + 3)
            .map(|i| {
                let prev = sigma * k.powi(i as i32 - 1);
                ((prev * k).powi(2) - prev * prev).sqrt()
            })
            .collect();
        Self { layers, sigma, steps, min_side }
    }

    /// Octaves of `img` (intensities 0–1), finest first, built lazily so that only about one
    /// octave is in memory at a time; `upsample` doubles the input first (octave −1).
    pub(crate) fn octaves<'a>(
        &'a self,
        img: &GrayF32Image,
        upsample: bool,
    ) -> impl Iterator<Item = Octave> + 'a {
        let (base, index) = if upsample { (upsample2(img), -1) } else { (img.clone(), 0) };
        let prior = if upsample { 2.0 * ASSUMED_BLUR } else { ASSUMED_BLUR };
        let blurred = blur(&base, (self.sigma * self.sigma - prior * prior).max(0.0).sqrt());
        spare::recycle(base);
        let base = blurred;
        let first = self.fits(&base).then(|| self.octave(base, index));
        std::iter::successors(first, move |prev: &Octave| {
            let base = half_sample(&prev.gauss[self.layers - 1]);
            self.fits(&base).then(|| self.octave(base, prev.index + 1))
        })
    }

    fn fits(&self, img: &GrayF32Image) -> bool {
        img.width().min(img.height()) >= self.min_side
    }

    fn octave(&self, base: GrayF32Image, index: i32) -> Octave {
        let n = self.layers + 3;
        let mut gauss = Vec::with_capacity(n);
        gauss.push(base);
        for &s in &self.steps {
            let next = blur(gauss.last().expect("non-empty"), s);
            gauss.push(next);
        }
        // DoG i = gauss[i + 1] − gauss[i]. Images 0, n − 2 and n − 1 are needed by no
        // descriptor, so their differences overwrite them (fewer fresh octave-sized buffers).
        let top = gauss.pop().expect("layers + 3 images");
        let below = gauss.pop().expect("layers + 3 images");
        let last = difference_into(top, &below);
        let second_last = difference_into(below, &gauss[n - 3]);
        let zeroth = gauss.remove(0);
        let first = reverse_difference_into(&gauss[0], zeroth);
        let mut dog = Vec::with_capacity(n - 1);
        dog.push(first);
        for i in 0..n - 4 {
            let (w, h) = gauss[i].size();
            let mut d = spare::scratch(w, h);
            d.as_mut_slice()
                .iter_mut()
                .zip(gauss[i + 1].as_slice().iter().zip(gauss[i].as_slice()))
                .for_each(|(d, (&hi, &lo))| *d = hi - lo);
            dog.push(d);
        }
        dog.push(second_last);
        dog.push(last);
        Octave { gauss, dog, index, to_input: 2f32.powi(index) }
    }
}

/// `hi − lo`, written over `hi`.
fn difference_into(mut hi: GrayF32Image, lo: &GrayF32Image) -> GrayF32Image {
    hi.as_mut_slice().iter_mut().zip(lo.as_slice()).for_each(|(h, &l)| *h -= l);
    hi
}

/// `hi − lo`, written over `lo`.
fn reverse_difference_into(hi: &GrayF32Image, mut lo: GrayF32Image) -> GrayF32Image {
    lo.as_mut_slice().iter_mut().zip(hi.as_slice()).for_each(|(l, &h)| *l = h - *l);
    lo
}

#[cfg(test)]
mod tests {
    use super::*;
    use markerless_image::Image;

    #[test]
    fn upsample_then_half_sample_is_identity() {
        let img = Image::from_fn(7, 5, |x, y| (x * 3 + y * 11) as f32);
        let up = upsample2(&img);
        assert_eq!(up.size(), (13, 9));
        assert_eq!(half_sample(&up), img);
        // Odd pixels interpolate linearly: a ramp stays a ramp at half steps.
        assert!((up.get(3, 2) - (1.5 * 3.0 + 11.0)).abs() < 1e-5);
    }

    #[test]
    fn blob_response_peaks_at_its_scale() {
        // A Gaussian blob of σ_b has its strongest normalised DoG response at scale σ ≈ σ_b.
        let sb = 4.0f32;
        let img = Image::from_fn(64, 64, |x, y| {
            let r2 = (x as f32 - 32.0).powi(2) + (y as f32 - 32.0).powi(2);
            (-r2 / (2.0 * sb * sb)).exp()
        });
        let space = ScaleSpace::new(3, 1.6, 16);
        // The DoG layers are the differences of the blurs that built them.
        let o = space.octaves(&img, false).next().unwrap();
        assert_eq!((o.gauss.len(), o.dog.len()), (3, 5));
        let direct = blur(&o.gauss[1], space.steps[2]);
        for (d, (a, b)) in o.dog[2].as_slice().iter().zip(direct.as_slice().iter().zip(o.gauss[1].as_slice()))
        {
            assert_eq!(*d, a - b);
        }
        let mut best = (0.0f32, 0.0f32);
        for o in space.octaves(&img, false) {
            for (i, d) in o.dog.iter().enumerate() {
                let c = (32.0 / o.to_input).round() as usize;
                let v = d.get(c, c).abs();
                let s = 1.6 * 2f32.powf(i as f32 / 3.0) * o.to_input;
                if v > best.0 {
                    best = (v, s);
                }
            }
        }
        assert!(best.1 > sb / 1.5 && best.1 < sb * 1.5, "peak at σ {}", best.1);
    }
}

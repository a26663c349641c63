//! Gaussian image pyramids by half-sampling with the 5-tap binomial kernel `[1 4 6 4 1]/16`
//! (the same filter and output size as OpenCV's `pyrDown`).
//!
//! With the pixel-centre convention, pixel `x` of level `l + 1` is centred on pixel `2x` of
//! level `l`, so a point at level-0 coordinates `p` sits at `p / 2^l` on level `l`.

use rayon::prelude::*;

use crate::filter::reflect101;
use crate::{GrayF32Image, Image};

/// A pyramid could not be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PyramidError {
    /// The base image has no pixels.
    #[error("cannot build a pyramid of an empty {0}x{1} image")]
    Empty(usize, usize),
    /// Zero levels were asked for.
    #[error("a pyramid needs at least one level")]
    NoLevels,
}

/// Halves an image: `((w + 1) / 2) × ((h + 1) / 2)` pixels, each the 5×5 binomial-weighted mean
/// of the source around pixel `(2x, 2y)`, reflect-101 borders.
pub fn pyr_down(img: &GrayF32Image) -> GrayF32Image {
    let (w, h) = img.size();
    let mut out = Image::filled(w.div_ceil(2), h.div_ceil(2), 0.0f32);
    pyr_down_into(img, &mut out);
    out
}

/// [`pyr_down`] into `out`, which must be `((w + 1) / 2) × ((h + 1) / 2)`.
fn pyr_down_into(img: &GrayF32Image, out: &mut GrayF32Image) {
    let (w, h) = img.size();
    let (dw, dh) = (w.div_ceil(2), h.div_ceil(2));
    debug_assert_eq!(out.size(), (dw, dh));
    if dw == 0 || dh == 0 {
        return;
    }
    // Column weights applied to the 5 source rows, then the same weights along the row.
    const K: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
    out.as_mut_slice().par_chunks_mut(dw).enumerate().for_each_init(
        || vec![0.0f32; w + 4],
        |v, (y, dst)| {
            let rows: [&[f32]; 5] =
                std::array::from_fn(|i| img.row(reflect101(2 * y as isize + i as isize - 2, h)));
            let body = &mut v[2..2 + w];
            for (x, o) in body.iter_mut().enumerate() {
                *o = K[0] * (rows[0][x] + rows[4][x]) + K[1] * (rows[1][x] + rows[3][x]) + K[2] * rows[2][x];
            }
            for i in 0..2 {
                v[1 - i] = v[2 + reflect101(-(i as isize) - 1, w)];
                v[2 + w + i] = v[2 + reflect101((w + i) as isize, w)];
            }
            for (x, o) in dst.iter_mut().enumerate() {
                let c = 2 * x + 2;
                *o = K[0] * (v[c - 2] + v[c + 2]) + K[1] * (v[c - 1] + v[c + 1]) + K[2] * v[c];
            }
        },
    );
}

/// A Gaussian pyramid: level 0 is the input, each further level is `pyr_down` of the previous.
#[derive(Clone, Debug, PartialEq)]
pub struct Pyramid {
    levels: Vec<GrayF32Image>,
}

impl Pyramid {
    /// Builds up to `levels` levels (fewer when an image side would drop below 4 pixels).
    pub fn build(img: &GrayF32Image, levels: usize) -> Result<Self, PyramidError> {
        Self::from_base(img.clone(), levels)
    }

    /// [`Pyramid::build`] on a base image it keeps (no copy).
    pub fn from_base(img: GrayF32Image, levels: usize) -> Result<Self, PyramidError> {
        if levels == 0 {
            return Err(PyramidError::NoLevels);
        }
        if img.width() == 0 || img.height() == 0 {
            return Err(PyramidError::Empty(img.width(), img.height()));
        }
        let mut out = Vec::with_capacity(levels);
        out.push(img);
        while out.len() < levels {
            let last = &out[out.len() - 1];
            if last.width() < 8 || last.height() < 8 {
                break;
            }
            let next = pyr_down(last);
            out.push(next);
        }
        Ok(Self { levels: out })
    }

    /// The levels, finest (the input) first.
    pub fn levels(&self) -> &[GrayF32Image] {
        &self.levels
    }

    /// Number of levels actually built.
    pub fn len(&self) -> usize {
        self.levels.len()
    }

    /// Always false: a pyramid holds at least its base image.
    pub fn is_empty(&self) -> bool {
        self.levels.is_empty()
    }

    /// Level `l` (0 = finest); panics when `l >= len()`.
    pub fn level(&self, l: usize) -> &GrayF32Image {
        &self.levels[l]
    }

    /// The same pyramid on a new base image of the same size, written by `fill` into the old
    /// base's buffer, every level recomputed in place (no allocation: for a stream of frames).
    pub fn rebuild(&mut self, fill: impl FnOnce(&mut GrayF32Image)) {
        fill(&mut self.levels[0]);
        for l in 1..self.levels.len() {
            let (finer, coarser) = self.levels.split_at_mut(l);
            pyr_down_into(&finer[l - 1], &mut coarser[0]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rebuilt_pyramid_is_the_pyramid_built_anew() {
        let a = Image::from_fn(37, 21, |x, y| (x * 7 + y * 3) as f32);
        let b = Image::from_fn(37, 21, |x, y| ((x * y) % 11) as f32);
        let mut p = Pyramid::build(&a, 4).unwrap();
        p.rebuild(|base| base.as_mut_slice().copy_from_slice(b.as_slice()));
        assert_eq!(p, Pyramid::build(&b, 4).unwrap());
    }

    #[test]
    fn pyr_down_size_and_constant() {
        let img = Image::filled(13, 8, 7.0f32);
        let d = pyr_down(&img);
        assert_eq!(d.size(), (7, 4));
        assert!(d.as_slice().iter().all(|v| (v - 7.0).abs() < 1e-5));
    }

    #[test]
    fn pyr_down_samples_a_ramp_at_even_pixels() {
        // The symmetric kernel reproduces a linear ramp at the centre pixel 2x (interior).
        let img = Image::from_fn(32, 32, |x, y| x as f32 + 2.0 * y as f32);
        let d = pyr_down(&img);
        for y in 1..15 {
            for x in 1..15 {
                assert!((d.get(x, y) - (2 * x) as f32 - 4.0 * y as f32).abs() < 1e-4);
            }
        }
    }

    #[test]
    fn pyr_down_matches_opencv_reference_values() {
        // cv2.pyrDown(np.arange(25, dtype=np.float32).reshape(5, 5)) computed by hand:
        // rows/cols reflect-101, so pixel (0, 0) = 0 and pixel (1, 1) is centred on (2, 2) = 12.
        let img = Image::from_fn(5, 5, |x, y| (5 * y + x) as f32);
        let d = pyr_down(&img);
        assert_eq!(d.size(), (3, 3));
        assert!((d.get(1, 1) - 12.0).abs() < 1e-5);
        // (0,0): columns reflect [2,1,0,1,2] → weighted mean of x = (2+4+0+4+2)/16 = 0.75, same for y*5.
        assert!((d.get(0, 0) - (0.75 + 5.0 * 0.75)).abs() < 1e-5);
    }

    #[test]
    fn pyramid_stops_at_tiny_levels() {
        let p = Pyramid::build(&Image::filled(16, 16, 1.0f32), 10).unwrap();
        assert_eq!(p.len(), 3);
        assert_eq!(p.level(2).size(), (4, 4));
        assert!(Pyramid::build(&Image::filled(0, 5, 1.0f32), 3).is_err());
        assert!(Pyramid::build(&Image::filled(5, 5, 1.0f32), 0).is_err());
    }
}

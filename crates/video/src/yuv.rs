//! RGB → YUV 4:2:0 (BT.601, limited range), the colour space the encoder signals and
//! decoders (OpenH264, FFmpeg) assume for untagged streams.

use markerless_image::RgbImage;
use rayon::prelude::*;

/// Planar I420 buffer: full-size Y, then half-size U and V planes.
pub(crate) struct Yuv420 {
    pub width: usize,
    pub height: usize,
    pub y: Vec<u8>,
    pub u: Vec<u8>,
    pub v: Vec<u8>,
}

impl Yuv420 {
    /// Zeroed planes for an even `width` × `height`.
    pub fn new(width: usize, height: usize) -> Self {
        let chroma = (width / 2) * (height / 2);
        Self { width, height, y: vec![0; width * height], u: vec![0; chroma], v: vec![0; chroma] }
    }

    /// Converts `image` (same even size) into the planes; chroma is the 2×2 block average.
    /// Rows are converted in parallel.
    pub fn fill_from(&mut self, image: &RgbImage) {
        debug_assert_eq!(image.size(), (self.width, self.height));
        let (w, half_w) = (self.width, self.width / 2);
        let rgb = image.as_slice();
        self.y.par_chunks_mut(w).zip(rgb.par_chunks(w)).for_each(|(y_row, rgb_row)| {
            for (out, &[r, g, b]) in y_row.iter_mut().zip(rgb_row) {
                let (r, g, b) = (f32::from(r), f32::from(g), f32::from(b));
                *out = quantize(16.0 + (65.481 * r + 128.553 * g + 24.966 * b) / 255.0);
            }
        });
        let planes = self.u.par_chunks_mut(half_w).zip(self.v.par_chunks_mut(half_w));
        rgb.par_chunks(2 * w).zip(planes).for_each(|(pair, (u_row, v_row))| {
            let (top, bottom) = pair.split_at(w);
            for (i, (u, v)) in u_row.iter_mut().zip(v_row.iter_mut()).enumerate() {
                let mut sum = [0f32; 3];
                for px in [top[2 * i], top[2 * i + 1], bottom[2 * i], bottom[2 * i + 1]] {
                    for (s, c) in sum.iter_mut().zip(px) {
                        *s += f32::from(c);
                    }
                }
                let [r, g, b] = sum.map(|s| s / 4.0);
                *u = quantize(128.0 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255.0);
                *v = quantize(128.0 + (112.0 * r - 93.786 * g - 18.214 * b) / 255.0);
            }
        });
    }
}

/// `value` rounded to the nearest code, half up, clamped to 0–255 (the cast saturates).
#[inline]
fn quantize(value: f32) -> u8 {
    (value + 0.5) as u8
}

#[cfg(test)]
mod tests {
    use super::*;
    use markerless_image::Image;

    #[test]
    fn converts_reference_colours() {
        let colours = [[0, 0, 0], [255, 255, 255], [255, 0, 0], [0, 0, 255]];
        // BT.601 limited range: black (16,128,128), white (235,128,128), red (81,90,240),
        // blue (41,240,110).
        let expected = [(16, 128, 128), (235, 128, 128), (81, 90, 240), (41, 240, 110)];
        for (rgb, (ey, eu, ev)) in colours.into_iter().zip(expected) {
            let mut yuv = Yuv420::new(4, 2);
            yuv.fill_from(&Image::filled(4, 2, rgb));
            assert!(yuv.y.iter().all(|&y| y == ey), "{rgb:?}: {:?}", yuv.y);
            assert_eq!((yuv.u[1], yuv.v[1]), (eu, ev), "{rgb:?}");
        }
    }
}

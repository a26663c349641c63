//! A contiguous, row-major image buffer generic over its pixel type.

/// An RGB pixel, 8 bits per channel.
pub type Rgb = [u8; 3];
/// 8-bit single-channel image.
pub type GrayImage = Image<u8>;
/// 32-bit float single-channel image (intensities keep the 0–255 range of the source).
pub type GrayF32Image = Image<f32>;
/// 8-bit RGB image.
pub type RgbImage = Image<Rgb>;

/// The pixel data did not match the stated width and height.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("image buffer holds {len} pixels but {width}x{height} needs {expected}")]
pub struct ImageSizeError {
    /// Stated width in pixels.
    pub width: usize,
    /// Stated height in pixels.
    pub height: usize,
    /// Pixels required (`width * height`).
    pub expected: usize,
    /// Pixels supplied.
    pub len: usize,
}

/// A `width × height` image stored row by row without padding.
#[derive(Clone, PartialEq, Debug)]
pub struct Image<T> {
    width: usize,
    height: usize,
    data: Vec<T>,
}

impl<T: Copy> Image<T> {
    /// An image with every pixel set to `value`.
    pub fn filled(width: usize, height: usize, value: T) -> Self {
        Self { width, height, data: vec![value; width * height] }
    }

    /// Wraps row-major pixel data; fails when its length is not `width * height`.
    pub fn from_vec(width: usize, height: usize, data: Vec<T>) -> Result<Self, ImageSizeError> {
        let expected = width * height;
        if data.len() != expected {
            return Err(ImageSizeError { width, height, expected, len: data.len() });
        }
        Ok(Self { width, height, data })
    }

    /// An image whose pixel `(x, y)` is `f(x, y)`.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> T) -> Self {
        let mut data = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        Self { width, height, data }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// `(width, height)` in pixels.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// The pixel at column `x`, row `y`; panics when out of bounds, like slice indexing.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> T {
        debug_assert!(x < self.width && y < self.height);
        self.data[y * self.width + x]
    }

    /// The pixel at `(x, y)`, or `None` outside the image.
    #[inline]
    pub fn try_get(&self, x: usize, y: usize) -> Option<T> {
        (x < self.width && y < self.height).then(|| self.data[y * self.width + x])
    }

    /// Sets the pixel at column `x`, row `y`.
    #[inline]
    pub fn set(&mut self, x: usize, y: usize, value: T) {
        debug_assert!(x < self.width && y < self.height);
        self.data[y * self.width + x] = value;
    }

    /// Row `y` as a slice of `width` pixels.
    #[inline]
    pub fn row(&self, y: usize) -> &[T] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// Row `y` as a mutable slice of `width` pixels.
    #[inline]
    pub fn row_mut(&mut self, y: usize) -> &mut [T] {
        &mut self.data[y * self.width..(y + 1) * self.width]
    }

    /// Rows as mutable slices, for filling in parallel (e.g. with rayon's `par_chunks_mut`).
    pub fn rows_mut(&mut self) -> std::slice::ChunksExactMut<'_, T> {
        self.data.chunks_exact_mut(self.width.max(1))
    }

    /// All pixels, row-major.
    pub fn as_slice(&self) -> &[T] {
        &self.data
    }

    /// All pixels, row-major, mutable.
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// Consumes the image and returns its row-major pixels.
    pub fn into_vec(self) -> Vec<T> {
        self.data
    }

    /// A new image with `f` applied to every pixel.
    pub fn map<U: Copy>(&self, f: impl FnMut(T) -> U) -> Image<U> {
        Image { width: self.width, height: self.height, data: self.data.iter().copied().map(f).collect() }
    }
}

/// Luma of an sRGB pixel by the ITU-R BT.601 weights (as OpenCV's `cvtColor` RGB→GRAY).
#[inline]
fn luma(p: Rgb) -> f32 {
    0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32
}

impl RgbImage {
    /// Grey version by the BT.601 weights, rounded to 8 bits.
    pub fn to_gray(&self) -> GrayImage {
        self.map(|p| (luma(p) + 0.5) as u8)
    }

    /// Grey version by the BT.601 weights, unrounded (0–255).
    pub fn to_gray_f32(&self) -> GrayF32Image {
        let (w, h) = self.size();
        let mut out = Image::filled(w, h, 0.0);
        self.gray_f32_into(&mut out);
        out
    }

    /// [`RgbImage::to_gray_f32`] into `out` (same size), rows converted in parallel.
    pub fn gray_f32_into(&self, out: &mut GrayF32Image) {
        use rayon::prelude::*;
        assert_eq!(out.size(), self.size(), "grey image of the colour image's size");
        let w = self.width().max(1);
        out.as_mut_slice().par_chunks_mut(w).zip(self.as_slice().par_chunks(w)).for_each(|(o, i)| {
            for (o, &p) in o.iter_mut().zip(i) {
                *o = luma(p);
            }
        });
    }
}

impl GrayImage {
    /// Float version with the same 0–255 intensities.
    pub fn to_f32(&self) -> GrayF32Image {
        self.map(f32::from)
    }

    /// RGB version with equal channels.
    pub fn to_rgb(&self) -> RgbImage {
        self.map(|v| [v, v, v])
    }
}

impl GrayF32Image {
    /// 8-bit version, rounded and clamped to 0–255.
    pub fn to_u8(&self) -> GrayImage {
        self.map(|v| (v + 0.5).clamp(0.0, 255.0) as u8)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_vec_checks_size() {
        let err = Image::from_vec(3, 2, vec![0u8; 5]).unwrap_err();
        assert_eq!(err.expected, 6);
        assert!(Image::from_vec(3, 2, vec![0u8; 6]).is_ok());
    }

    #[test]
    fn rows_and_pixels_are_row_major() {
        let img = Image::from_fn(4, 3, |x, y| (10 * y + x) as u8);
        assert_eq!(img.get(2, 1), 12);
        assert_eq!(img.row(2), &[20, 21, 22, 23]);
        assert_eq!(img.try_get(4, 0), None);
    }

    #[test]
    fn gray_conversion_uses_bt601() {
        let img = RgbImage::from_vec(3, 1, vec![[255, 0, 0], [0, 255, 0], [0, 0, 255]]).unwrap();
        assert_eq!(img.to_gray().as_slice(), &[76, 150, 29]);
        assert_eq!(GrayImage::filled(1, 1, 200).to_f32().to_u8().get(0, 0), 200);
    }
}

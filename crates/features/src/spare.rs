//! Recycled `f32` image buffers for the scale spaces. Each photo's octaves allocate and drop
//! a dozen images of up to ~5 MB; the allocator returns such blocks to the system, so every
//! fresh one is paged in again (about 180 000 page faults over a 16-photo set). Dropped octave
//! images come back here and are handed out again, shared by all threads, up to a byte budget.

use markerless_image::{GrayF32Image, Image};
use std::sync::Mutex;

/// Most bytes kept for reuse (about a dozen octave-sized images of a 640 × 480 photo).
const BUDGET_BYTES: usize = 64 << 20;

/// Buffers waiting for reuse, and their total capacity in bytes.
static SPARE: Mutex<(Vec<Vec<f32>>, usize)> = Mutex::new((Vec::new(), 0));

/// A `width × height` image for a caller that writes every pixel: a recycled buffer (holding
/// stale values) when one is large enough, else zeros.
pub(crate) fn scratch(width: usize, height: usize) -> GrayF32Image {
    let len = width * height;
    let reused = {
        let mut spare = SPARE.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        // The smallest buffer that fits.
        let fit = (0..spare.0.len())
            .filter(|&i| spare.0[i].capacity() >= len)
            .min_by_key(|&i| spare.0[i].capacity());
        fit.map(|i| {
            let v = spare.0.swap_remove(i);
            spare.1 -= v.capacity() * size_of::<f32>();
            v
        })
    };
    let mut data = reused.unwrap_or_default();
    data.truncate(len);
    data.resize(len, 0.0);
    Image::from_vec(width, height, data).expect("width × height values")
}

/// Keeps `img`'s buffer for reuse unless the budget is spent.
pub(crate) fn recycle(img: GrayF32Image) {
    let data = img.into_vec();
    let bytes = data.capacity() * size_of::<f32>();
    let mut spare = SPARE.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    if spare.1 + bytes <= BUDGET_BYTES {
        spare.1 += bytes;
        spare.0.push(data);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scratch_images_have_the_asked_size_and_reuse_buffers() {
        let mut a = scratch(30, 20);
        a.as_mut_slice().fill(7.0);
        let ptr = a.as_slice().as_ptr();
        recycle(a);
        // Other tests share the pool, so the buffer may have been taken meanwhile; when it
        // comes back here it holds its old values.
        let b = scratch(10, 5);
        assert_eq!((b.size(), b.as_slice().len()), ((10, 5), 50));
        if b.as_slice().as_ptr() == ptr {
            assert!(b.as_slice().iter().all(|&v| v == 7.0));
        }
        let c = scratch(40, 40);
        assert_eq!(c.as_slice().len(), 1600);
    }
}

//! Shrinking a photo larger than the feature size limit before SIFT (as COLMAP's
//! `max_image_size`), by area averaging, and mapping keypoints back to the full photo.

use markerless_features::SiftFeatures;
use markerless_image::GrayF32Image;

/// Per output index, the input indices it covers and their weights (overlap of the output
/// pixel `[i·f, (i+1)·f)` with each input pixel, edges in input pixels, normalised).
fn area_weights(from: usize, to: usize) -> Vec<Vec<(usize, f32)>> {
    let f = from as f64 / to as f64;
    (0..to)
        .map(|i| {
            let (lo, hi) = (i as f64 * f, ((i + 1) as f64 * f).min(from as f64));
            let first = lo.floor() as usize;
            let last = (hi.ceil() as usize).min(from);
            (first..last)
                .map(|k| {
                    let overlap = (hi.min(k as f64 + 1.0) - lo.max(k as f64)).max(0.0);
                    (k, (overlap / (hi - lo)) as f32)
                })
                .collect()
        })
        .collect()
}

/// `img` resampled to `width` × `height` (no larger than it) by area averaging.
pub fn shrink_area(img: &GrayF32Image, width: usize, height: usize) -> GrayF32Image {
    let (cols, rows) = (area_weights(img.width(), width), area_weights(img.height(), height));
    let horizontal: Vec<Vec<f32>> = (0..img.height())
        .map(|y| {
            let row = img.row(y);
            cols.iter().map(|w| w.iter().map(|&(k, a)| a * row[k]).sum()).collect()
        })
        .collect();
    GrayF32Image::from_fn(width, height, |x, y| rows[y].iter().map(|&(k, a)| a * horizontal[k][x]).sum())
}

/// The size a `width` × `height` photo is shrunk to so that its larger side is at most
/// `max_side` (aspect ratio kept), or `None` when it is small enough.
pub fn shrunk_size(width: usize, height: usize, max_side: usize) -> Option<(usize, usize)> {
    let side = width.max(height);
    if side <= max_side || max_side == 0 {
        return None;
    }
    let s = max_side as f64 / side as f64;
    Some((((width as f64 * s).round() as usize).max(1), ((height as f64 * s).round() as usize).max(1)))
}

/// Keypoints of a `small` image moved to the `full` image it was shrunk from: centre of pixel
/// `i` of the small image is at input-pixel `(i + 0.5) · f − 0.5`; sizes scale by `f`.
pub fn to_full_resolution(features: &mut SiftFeatures, small: (usize, usize), full: (usize, usize)) {
    let (fx, fy) = (full.0 as f32 / small.0 as f32, full.1 as f32 / small.1 as f32);
    for k in &mut features.keypoints {
        k.x = (k.x + 0.5) * fx - 0.5;
        k.y = (k.y + 0.5) * fy - 0.5;
        k.size *= (fx + fy) / 2.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn area_shrink_keeps_means_and_maps_centres() {
        let ramp = |x: usize, y: usize| 2.0 * x as f32 + 0.5 * y as f32;
        // By 2: each output pixel is the mean of 2 x 2 input pixels, exactly the ramp at the
        // mapped centre `(i + 0.5) · 2 − 0.5`.
        let img = GrayF32Image::from_fn(400, 300, ramp);
        assert_eq!(shrunk_size(400, 300, 200), Some((200, 150)));
        let small = shrink_area(&img, 200, 150);
        for (x, y) in [(0usize, 0usize), (10, 100), (199, 149)] {
            let expect = 2.0 * (2.0 * x as f32 + 0.5) + 0.5 * (2.0 * y as f32 + 0.5);
            assert!((small.get(x, y) - expect).abs() < 1e-3, "({x}, {y}): {} vs {expect}", small.get(x, y));
        }
        // By 403 / 320: the image mean is kept, and every value is within half an input pixel
        // of the ramp at the mapped centre (the input is piecewise constant).
        let img = GrayF32Image::from_fn(403, 302, ramp);
        let (w, h) = shrunk_size(403, 302, 320).unwrap();
        assert_eq!((w, h), (320, 240));
        let small = shrink_area(&img, w, h);
        let mean = |i: &GrayF32Image| {
            i.as_slice().iter().map(|&v| v as f64).sum::<f64>() / i.as_slice().len() as f64
        };
        assert!((mean(&small) - mean(&img)).abs() < 1e-2, "{} vs {}", mean(&small), mean(&img));
        let (fx, fy) = (403.0 / 320.0, 302.0 / 240.0);
        for y in 0..h {
            for x in 0..w {
                let (gx, gy) = ((x as f32 + 0.5) * fx - 0.5, (y as f32 + 0.5) * fy - 0.5);
                let expect = 2.0 * gx + 0.5 * gy;
                assert!((small.get(x, y) - expect).abs() <= 0.5 * (2.0 + 0.5) + 1e-3, "({x}, {y})");
            }
        }
        assert_eq!(shrunk_size(3200, 2400, 3200), None);
    }
}

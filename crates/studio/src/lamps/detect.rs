//! Bright spots in one frame: seeds are pixels saturated in every channel; each seed region
//! grows into the neighbouring pixels whose intensity lies within the 99 % confidence interval
//! of the seed neighbourhood's intensity, and its intensity-weighted centroid is the spot.

use markerless_image::RgbImage;
use markerless_track::ImageCircle;
use nalgebra::Vector2;

/// A bright spot: sub-pixel centroid (pixels) and size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spot {
    /// Intensity-weighted centroid, pixels.
    pub pixel: Vector2<f64>,
    /// Pixels in the grown region.
    pub area: usize,
}

/// Settings of the spot detector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DetectOptions {
    /// A seed pixel has every channel at or above this value (0–255).
    pub saturation: u8,
    /// Seed regions larger than this (pixels) are not lamps (a bright poster, a window).
    pub max_seed_area: usize,
    /// A region grows at most this many pixels beyond its seed.
    pub max_growth_px: usize,
}

impl Default for DetectOptions {
    fn default() -> Self {
        Self { saturation: 250, max_seed_area: 600, max_growth_px: 3 }
    }
}

/// 99 % two-sided quantile of the normal distribution.
const Z99: f64 = 2.576;

/// The bright spots of `img` inside `circle` (the whole frame when `None`).
pub fn detect_spots(img: &RgbImage, circle: Option<ImageCircle>, options: &DetectOptions) -> Vec<Spot> {
    let (w, h) = img.size();
    let inside = |x: usize, y: usize| circle.is_none_or(|c| c.holds([x as f32, y as f32], 1.0));
    let grey = |x: usize, y: usize| {
        let p = img.get(x, y);
        (p[0] as f64 + p[1] as f64 + p[2] as f64) / 3.0
    };
    let seed = |x: usize, y: usize| inside(x, y) && img.get(x, y).iter().all(|&c| c >= options.saturation);
    let mut label = vec![0u32; w * h];
    let mut spots = Vec::new();
    for start in 0..w * h {
        let (sx, sy) = (start % w, start / w);
        if label[start] != 0 || !seed(sx, sy) {
            continue;
        }
        let id = spots.len() as u32 + 1;
        // The seed region: 4-connected saturated pixels.
        let mut region = vec![start];
        label[start] = id;
        let mut k = 0;
        while k < region.len() {
            let (x, y) = (region[k] % w, region[k] / w);
            for (nx, ny) in neighbours(x, y, w, h) {
                let n = ny * w + nx;
                if label[n] == 0 && seed(nx, ny) {
                    label[n] = id;
                    region.push(n);
                }
            }
            k += 1;
        }
        if region.len() > options.max_seed_area {
            spots.push(None);
            continue;
        }
        // The seed neighbourhood: the seed and the ring of pixels around it.
        let ring: Vec<usize> = ring_of(&region, &label, id, w, h);
        let values: Vec<f64> = region.iter().chain(&ring).map(|&i| grey(i % w, i / w)).collect();
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / values.len() as f64;
        let (lo, hi) = (mean - Z99 * var.sqrt(), mean + Z99 * var.sqrt());
        let mut frontier = region.clone();
        for _ in 0..options.max_growth_px {
            let mut next = Vec::new();
            for &i in &frontier {
                for (nx, ny) in neighbours(i % w, i / w, w, h) {
                    let n = ny * w + nx;
                    let v = grey(nx, ny);
                    if label[n] == 0 && inside(nx, ny) && v >= lo && v <= hi {
                        label[n] = id;
                        next.push(n);
                    }
                }
            }
            region.extend(&next);
            frontier = next;
        }
        let (mut sum, mut sx, mut sy) = (0.0, 0.0, 0.0);
        for &i in &region {
            let v = grey(i % w, i / w);
            sum += v;
            sx += v * (i % w) as f64;
            sy += v * (i / w) as f64;
        }
        spots.push(Some(Spot { pixel: Vector2::new(sx / sum, sy / sum), area: region.len() }));
    }
    spots.into_iter().flatten().collect()
}

/// The 4-neighbours of `(x, y)` inside a `w × h` image.
fn neighbours(x: usize, y: usize, w: usize, h: usize) -> impl Iterator<Item = (usize, usize)> {
    [(x.wrapping_sub(1), y), (x + 1, y), (x, y.wrapping_sub(1)), (x, y + 1)]
        .into_iter()
        .filter(move |&(a, b)| a < w && b < h)
}

/// Pixels 4-adjacent to `region` (labelled `id`) that are not in it.
fn ring_of(region: &[usize], label: &[u32], id: u32, w: usize, h: usize) -> Vec<usize> {
    let mut ring: Vec<usize> = region
        .iter()
        .flat_map(|&i| neighbours(i % w, i / w, w, h))
        .map(|(x, y)| y * w + x)
        .filter(|&n| label[n] != id)
        .collect();
    ring.sort_unstable();
    ring.dedup();
    ring
}

#[cfg(test)]
mod tests {
    use super::*;
    use markerless_image::Image;

    /// A dim textured frame with a saturated disc (radius 3 px, soft 2-px halo) at `centre`.
    fn frame(centres: &[[f64; 2]]) -> RgbImage {
        Image::from_fn(120, 90, |x, y| {
            let mut v = 40.0 + 20.0 * ((x as f64 * 0.7).sin() * (y as f64 * 0.4).cos());
            for c in centres {
                let r = (x as f64 - c[0]).hypot(y as f64 - c[1]);
                v += 255.0 * (1.0 - (r - 3.0) / 2.0).clamp(0.0, 1.0) * 1.2;
            }
            let v = v.min(255.0) as u8;
            [v, v, v]
        })
    }

    #[test]
    fn finds_the_centre_of_each_saturated_spot_within_a_tenth_of_a_pixel() {
        let truth = [[30.3, 40.6], [80.75, 20.2]];
        let spots = detect_spots(&frame(&truth), None, &DetectOptions::default());
        assert_eq!(spots.len(), 2, "{spots:?}");
        for (s, t) in spots.iter().zip([truth[1], truth[0]]) {
            let err = (s.pixel - Vector2::new(t[0], t[1])).norm();
            assert!(err < 0.1, "spot {s:?} vs {t:?}: {err:.3} px");
        }
    }

    #[test]
    fn large_saturated_regions_and_spots_outside_the_circle_are_not_lamps() {
        let mut img = frame(&[[30.3, 40.6], [110.0, 80.0]]);
        for y in 52..82 {
            for x in 40..80 {
                img.set(x, y, [255, 255, 255]);
            }
        }
        let circle = ImageCircle { cx: 60.0, cy: 45.0, radius: 45.0 };
        let spots = detect_spots(&img, Some(circle), &DetectOptions::default());
        assert_eq!(spots.len(), 1, "{spots:?}");
        assert!((spots[0].pixel - Vector2::new(30.3, 40.6)).norm() < 0.1);
    }
}

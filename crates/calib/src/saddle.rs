//! Chessboard inner-corner candidates: saddle points of the smoothed intensity (negative
//! Hessian determinant) that look like an "X" on a small circle around them.

use markerless_image::{gaussian_blur, GrayF32Image};
use nalgebra::Vector2;

/// A corner candidate in pixels (`(0, 0)` the centre of the top-left pixel) with its saddle
/// strength (−det of the Hessian of the smoothed image, intensity²/pixel⁴).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Position in pixels.
    pub position: Vector2<f64>,
    /// Saddle strength; larger is sharper.
    pub strength: f64,
}

/// Number of samples on the test circle.
const CIRCLE_SAMPLES: usize = 32;

/// Smoothing scale in pixels for an image whose shorter side is `short_side` pixels: 1.5 px at
/// 480 px, growing with the resolution (boards scale with it).
pub fn smoothing_sigma(short_side: usize) -> f32 {
    (1.5 * short_side as f32 / 480.0).clamp(1.0, 4.0)
}

/// Saddle-point candidates of `img` (0–255 intensities), strongest first.
///
/// Steps: Gaussian smoothing at [`smoothing_sigma`], the saddle response `Ixy² − Ixx·Iyy` from
/// second differences, non-maximum suppression over a (2·radius+1)² window, a threshold at 1 %
/// of the strongest response, and the X test of [`looks_like_x`] on a circle of radius
/// `3·σ` pixels (at least 4).
pub fn saddle_candidates(img: &GrayF32Image) -> Vec<Candidate> {
    let (w, h) = img.size();
    if w < 16 || h < 16 {
        return Vec::new();
    }
    let sigma = smoothing_sigma(w.min(h));
    let Ok(smooth) = gaussian_blur(img, sigma) else { return Vec::new() };
    let response = saddle_response(&smooth);
    let max = response.as_slice().iter().copied().fold(0.0f32, f32::max);
    if max <= 0.0 {
        return Vec::new();
    }
    let threshold = 0.01 * max;
    let radius = (3.0 * sigma).max(4.0);
    let nms = (sigma.ceil() as usize + 1).max(2);
    let border = radius.ceil() as usize + 2;
    let mut out = Vec::new();
    for y in border..h.saturating_sub(border) {
        for x in border..w.saturating_sub(border) {
            let r = response.get(x, y);
            if r < threshold || !is_local_max(&response, x, y, nms) {
                continue;
            }
            let position = peak_offset(&response, x, y);
            if looks_like_x(&smooth, &position, radius) {
                out.push(Candidate { position, strength: r as f64 });
            }
        }
    }
    out.sort_by(|a, b| b.strength.total_cmp(&a.strength));
    out
}

/// `Ixy² − Ixx·Iyy` by second differences; zero on the one-pixel border.
fn saddle_response(img: &GrayF32Image) -> GrayF32Image {
    let (w, h) = img.size();
    let mut out = GrayF32Image::filled(w, h, 0.0);
    for y in 1..h - 1 {
        let (up, row, down) = (img.row(y - 1), img.row(y), img.row(y + 1));
        let dst = out.row_mut(y);
        for x in 1..w - 1 {
            let ixx = row[x + 1] - 2.0 * row[x] + row[x - 1];
            let iyy = down[x] - 2.0 * row[x] + up[x];
            let ixy = 0.25 * (down[x + 1] - down[x - 1] - up[x + 1] + up[x - 1]);
            dst[x] = ixy * ixy - ixx * iyy;
        }
    }
    out
}

/// Whether `(x, y)` is the maximum of its (2r+1)² window (ties broken towards the first pixel
/// in row-major order, so a plateau yields one peak).
fn is_local_max(img: &GrayF32Image, x: usize, y: usize, r: usize) -> bool {
    let v = img.get(x, y);
    let (w, h) = img.size();
    for yy in y.saturating_sub(r)..=(y + r).min(h - 1) {
        for xx in x.saturating_sub(r)..=(x + r).min(w - 1) {
            let u = img.get(xx, yy);
            let before = (yy, xx) < (y, x);
            if u > v || (u == v && before) {
                return false;
            }
        }
    }
    true
}

/// Sub-pixel peak of the response by a separable parabola fit (offset clamped to ±0.5 px).
fn peak_offset(img: &GrayF32Image, x: usize, y: usize) -> Vector2<f64> {
    let fit = |a: f32, b: f32, c: f32| {
        let d = a - 2.0 * b + c;
        if d < 0.0 {
            (0.5 * (a - c) / d).clamp(-0.5, 0.5) as f64
        } else {
            0.0
        }
    };
    let dx = fit(img.get(x - 1, y), img.get(x, y), img.get(x + 1, y));
    let dy = fit(img.get(x, y - 1), img.get(x, y), img.get(x, y + 1));
    Vector2::new(x as f64 + dx, y as f64 + dy)
}

/// The X test: on a circle of `radius` pixels around `p`, the smoothed intensity thresholded at
/// its mid-range must change sign exactly four times, each of the four arcs must span at
/// least 1/16 of the circle, opposite points must mostly agree (a chessboard corner is
/// point-symmetric), and the contrast must exceed 20 grey levels.
pub fn looks_like_x(img: &GrayF32Image, p: &Vector2<f64>, radius: f32) -> bool {
    let mut samples = [0.0f32; CIRCLE_SAMPLES];
    for (i, s) in samples.iter_mut().enumerate() {
        let a = i as f32 * std::f32::consts::TAU / CIRCLE_SAMPLES as f32;
        let (x, y) = (p.x as f32 + radius * a.cos(), p.y as f32 + radius * a.sin());
        match markerless_image::sample_bilinear(img, x, y) {
            Some(v) => *s = v,
            None => return false,
        }
    }
    let (lo, hi) = samples.iter().fold((f32::MAX, f32::MIN), |(l, h), &v| (l.min(v), h.max(v)));
    if hi - lo < 20.0 {
        return false;
    }
    let mid = 0.5 * (lo + hi);
    let bright: Vec<bool> = samples.iter().map(|&v| v > mid).collect();
    let changes: Vec<usize> =
        (0..CIRCLE_SAMPLES).filter(|&i| bright[i] != bright[(i + 1) % CIRCLE_SAMPLES]).collect();
    if changes.len() != 4 {
        return false;
    }
    let min_arc = CIRCLE_SAMPLES / 16;
    let arcs_ok = (0..4).all(|k| {
        let (a, b) = (changes[k], changes[(k + 1) % 4]);
        (b + CIRCLE_SAMPLES - a) % CIRCLE_SAMPLES >= min_arc
    });
    let half = CIRCLE_SAMPLES / 2;
    let symmetric = (0..half).filter(|&i| bright[i] == bright[i + half]).count();
    arcs_ok && symmetric * 4 >= half * 3
}

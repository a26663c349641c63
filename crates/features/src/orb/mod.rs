//! ORB (Rublee et al. 2011): FAST-9 corners on a scale pyramid, ranked by the Harris measure,
//! oriented by the intensity centroid, described by 256 steered binary intensity tests.
//!
//! The pyramid is 8-bit, as OpenCV's: levels are rounded after each bilinear resampling and
//! the descriptor's smoothing is a fixed-point 7-tap Gaussian.
//!
//! The 256 tests are a pattern learned offline from training images (not among the
//! benchmark's) by the paper's greedy decorrelation ([`learn_orb_pattern`], table in
//! `pattern.rs` with the command that generated it); it is not OpenCV's table, so bit strings
//! are comparable between runs of this crate but not with OpenCV's.

mod fast;
mod learn;
mod pattern;

pub use learn::{learn_orb_pattern, LearnedPattern, PatternLearning};
pub use pattern::{LEARNED_PATCH, LEARNED_PATTERN};

use crate::blur::blur_u8;
use crate::error::{check_finite, check_param};
use crate::{FeatureError, Keypoint};
use markerless_image::{GrayF32Image, GrayImage, Image};
use rayon::prelude::*;

/// One binary test `[x1, y1, x2, y2]`: two points in patch pixels about the keypoint, before
/// steering by its orientation.
pub type BinaryTest = [i8; 4];

/// A 256-bit binary descriptor, bit `k` = test `k` (little-endian within each word).
pub type BinaryDescriptor = [u64; 4];

/// Harris measure constant.
const HARRIS_K: f32 = 0.04;
/// Harris window side, pixels.
const HARRIS_BLOCK: usize = 7;
/// σ of the smoothing before the binary tests, pixels.
const DESCRIPTOR_BLUR: f32 = 2.0;
/// Radius of that smoothing kernel (7 taps, as OpenCV's 7×7 `GaussianBlur`).
const DESCRIPTOR_BLUR_RADIUS: i32 = 3;

/// The right half `[k0 … k3]` of the normalised 7-tap Gaussian of σ = [`DESCRIPTOR_BLUR`].
fn blur_kernel() -> Vec<f32> {
    let k: Vec<f32> = (0..=DESCRIPTOR_BLUR_RADIUS)
        .map(|i| (-(i * i) as f32 / (2.0 * DESCRIPTOR_BLUR * DESCRIPTOR_BLUR)).exp())
        .collect();
    let sum = k[0] + 2.0 * k[1..].iter().sum::<f32>();
    k.into_iter().map(|v| v / sum).collect()
}
/// ORB settings (defaults are OpenCV's `ORB_create()`).
#[derive(Clone, Debug, PartialEq)]
pub struct OrbParams {
    /// Keypoints to keep over all levels.
    pub max_features: usize,
    /// Scale ratio between pyramid levels (> 1).
    pub scale_factor: f32,
    /// Pyramid levels.
    pub levels: usize,
    /// No keypoint closer than this to a level's border, pixels (≥ the rotated patch radius).
    pub edge_threshold: usize,
    /// Side of the described patch at level scale, pixels (odd).
    pub patch_size: usize,
    /// FAST threshold, intensity units 0–255.
    pub fast_threshold: f32,
}

impl Default for OrbParams {
    fn default() -> Self {
        Self {
            max_features: 500,
            scale_factor: 1.2,
            levels: 8,
            edge_threshold: 31,
            patch_size: 31,
            fast_threshold: 20.0,
        }
    }
}

/// Keypoints and their 256-bit descriptors.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OrbFeatures {
    /// Keypoints in input-image pixels (`size` = patch side at the keypoint's level).
    pub keypoints: Vec<Keypoint>,
    /// One descriptor per keypoint.
    pub descriptors: Vec<BinaryDescriptor>,
}

fn check(p: &OrbParams) -> Result<(), FeatureError> {
    check_param("scale_factor", p.scale_factor as f64, p.scale_factor > 1.0, "> 1")?;
    check_param("levels", p.levels as f64, (1..=32).contains(&p.levels), "1 to 32")?;
    check_param("patch_size", p.patch_size as f64, p.patch_size >= 5 && p.patch_size % 2 == 1, "odd, >= 5")?;
    let radius = (p.patch_size / 2) as f64 * std::f64::consts::SQRT_2;
    check_param(
        "edge_threshold",
        p.edge_threshold as f64,
        p.edge_threshold as f64 >= radius.ceil(),
        ">= patch_size/2 · √2, so rotated tests stay inside the image",
    )?;
    check_param("fast_threshold", p.fast_threshold as f64, p.fast_threshold > 0.0, "> 0")
}

/// Taps of a bilinear resampling at `i · step` for `i < n` on an axis of `len` samples, clamped
/// to the last sample: first indices and weights of the next sample (the caller pads the axis
/// with a copy of its last sample, so the next index is always the first plus one).
fn axis_taps(n: usize, step: f32, len: usize) -> (Vec<u32>, Vec<f32>) {
    (0..n)
        .map(|i| {
            let c = (i as f32 * step).clamp(0.0, len as f32 - 1.0);
            let i0 = c.floor();
            (i0 as u32, c - i0)
        })
        .unzip()
}

/// `src` resampled bilinearly to `w × h` and rounded: output pixel `(x, y)` reads
/// `(x · step, y · step)`.
/// Compiled also for AVX-512 (F, BW, VL, DQ) and for AVX2 + FMA, chosen at run time (same
/// results: no fused multiply-adds are formed implicitly, and float sums keep their order).
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+avx512dq", "x86_64+avx2+fma"))]
fn downscale(src: &GrayImage, step: f32, w: usize, h: usize) -> GrayImage {
    let (sw, sh) = src.size();
    let (x0s, axs) = axis_taps(w, step, sw);
    let (y0s, ays) = axis_taps(h, step, sh);
    let mut out = Image::filled(w, h, 0u8);
    // One padding sample (the clamped last tap reads it with weight 0), and a power-of-two
    // length so that masked indices need no bounds checks and the horizontal taps vectorise
    // as gathers.
    let mut column = vec![0.0f32; (sw + 1).next_power_of_two()];
    let mask = column.len() - 1;
    for ((dst, &y0), &ay) in out.rows_mut().zip(&y0s).zip(&ays) {
        let (y0, y1) = (y0 as usize, (y0 as usize + 1).min(sh - 1));
        // Vertical interpolation over whole rows, then horizontal taps (both vectorise).
        for ((c, &p), &q) in column.iter_mut().zip(src.row(y0)).zip(src.row(y1)) {
            let (p, q) = (f32::from(p), f32::from(q));
            *c = p + ay * (q - p);
        }
        column[sw] = column[sw - 1];
        for ((o, &x0), &ax) in dst.iter_mut().zip(&x0s).zip(&axs) {
            let (p, q) = (column[x0 as usize & mask], column[(x0 as usize + 1) & mask]);
            *o = round_u8(p + ax * (q - p));
        }
    }
    out
}

/// Scale-pyramid levels `l` ≥ 1 of the 8-bit level 0: the input resampled by
/// `1 / scale_factor^l` (bilinear from the previous level, rounded to 8 bits as OpenCV's ORB
/// does; level pixel `x` sits at input coordinate `x · scale_factor^l`).
fn pyramid(img: &GrayImage, p: &OrbParams) -> Vec<GrayImage> {
    let mut levels: Vec<GrayImage> = Vec::with_capacity(p.levels);
    for l in 1..p.levels {
        let prev = if l == 1 { img } else { &levels[l - 2] };
        let scale = p.scale_factor.powi(l as i32);
        let (w, h) =
            ((img.width() as f32 / scale).round() as usize, (img.height() as f32 / scale).round() as usize);
        if w <= 2 * p.edge_threshold || h <= 2 * p.edge_threshold {
            break;
        }
        let next = downscale(prev, p.scale_factor, w, h);
        levels.push(next);
    }
    levels
}

/// `v` in [−0.5, 255.5) rounded to the nearest integer (ties to even): adding 1.5·2²³ leaves
/// the rounded value in the low mantissa bits. Unlike a float-to-int cast, this vectorises.
#[inline(always)]
fn round_u8(v: f32) -> u8 {
    ((v + 12_582_912.0).to_bits() & 0xff) as u8
}

/// `v` (|v| < 2²²) rounded to the nearest integer (ties to even), by the same trick.
#[inline(always)]
fn round_i32(v: f32) -> i32 {
    (v + 12_582_912.0).to_bits() as i32 - 0x4b40_0000
}

/// `img` rounded to 8 bits (saturating), in a loop that vectorises.
/// Compiled also for AVX-512 (F, BW, VL, DQ) and for AVX2 + FMA, chosen at run time (same
/// results: no fused multiply-adds are formed implicitly, and float sums keep their order).
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+avx512dq", "x86_64+avx2+fma"))]
fn to_u8(img: &GrayF32Image) -> GrayImage {
    let data = img.as_slice().iter().map(|&v| round_u8(v.clamp(0.0, 255.0))).collect();
    Image::from_vec(img.width(), img.height(), data).expect("same size")
}

/// Harris measure `det − k·tr²` of the structure tensor of 3×3 Sobel gradients summed over a
/// 7×7 window around `(x, y)` (which must be 4 pixels inside the image).
/// Compiled also for AVX-512 (F, BW, VL, DQ) and for AVX2 + FMA, chosen at run time (same
/// results: no fused multiply-adds are formed implicitly, and float sums keep their order).
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+avx512dq", "x86_64+avx2+fma"))]
fn harris(img: &GrayImage, x: usize, y: usize) -> f32 {
    let r = HARRIS_BLOCK / 2;
    let (mut a, mut b, mut c) = (0.0f32, 0.0f32, 0.0f32);
    let f =
        |row: &[u8]| -> [f32; HARRIS_BLOCK + 2] { std::array::from_fn(|i| f32::from(row[x - r - 1 + i])) };
    for yy in y - r..=y + r {
        let (up, row, down) = (f(img.row(yy - 1)), f(img.row(yy)), f(img.row(yy + 1)));
        // Local column i is image column x − r − 1 + i.
        for i in 1..=2 * r + 1 {
            let gx = (up[i + 1] - up[i - 1]) + 2.0 * (row[i + 1] - row[i - 1]) + (down[i + 1] - down[i - 1]);
            let gy = (down[i - 1] - up[i - 1]) + 2.0 * (down[i] - up[i]) + (down[i + 1] - up[i + 1]);
            a += gx * gx;
            b += gy * gy;
            c += gx * gy;
        }
    }
    a * b - c * c - HARRIS_K * (a + b) * (a + b)
}

/// Half-widths of the disc of radius `r` (pixels) per row offset `0 ..= r`.
fn disc_spans(r: usize) -> Vec<usize> {
    (0..=r).map(|dy| (((r * r - dy * dy) as f32).sqrt()) as usize).collect()
}

/// Intensity-centroid orientation over the disc with row half-widths `spans` around `(x, y)`,
/// radians. Integer moments, one contiguous slice per row.
/// Compiled also for AVX-512 (F, BW, VL, DQ) and for AVX2 + FMA, chosen at run time (same
/// results: no fused multiply-adds are formed implicitly, and float sums keep their order).
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+avx512dq", "x86_64+avx2+fma"))]
fn centroid_angle(img: &GrayImage, x: usize, y: usize, spans: &[usize]) -> f32 {
    let (mut m10, mut m01) = (0i64, 0i64);
    let r = spans.len() - 1;
    for (j, yy) in (y - r..=y + r).enumerate() {
        let span = spans[j.abs_diff(r)];
        let seg = &img.row(yy)[x - span..=x + span];
        let (mut sum, mut first) = (0i32, 0i32);
        for (i, &v) in seg.iter().enumerate() {
            sum += i32::from(v);
            first += i as i32 * i32::from(v);
        }
        // Σ dx·v with dx = i − span.
        m10 += i64::from(first - span as i32 * sum);
        m01 += (j as i64 - r as i64) * i64::from(sum);
    }
    (m01 as f32).atan2(m10 as f32).rem_euclid(std::f32::consts::TAU)
}

/// Points of a test pattern, structure of arrays: test `k` compares point `2k` with `2k + 1`.
struct Points {
    /// x, patch pixels about the keypoint before steering.
    x: Vec<f32>,
    /// y, patch pixels.
    y: Vec<f32>,
}

impl Points {
    fn of_tests(tests: &[[f32; 4]]) -> Self {
        let x = tests.iter().flat_map(|t| [t[0], t[2]]).collect();
        let y = tests.iter().flat_map(|t| [t[1], t[3]]).collect();
        Self { x, y }
    }
}

/// Bilinear samples of `blurred` at `points` rotated by `angle` (radians) about `(x, y)` into
/// `out`: corner offsets and weights first (a loop that vectorises), then the lookups. The
/// rotated points must lie one pixel inside the level.
#[inline(always)]
fn steered_samples(blurred: &GrayImage, x: usize, y: usize, angle: f32, points: &Points, out: &mut [f32]) {
    let (s, c) = angle.sin_cos();
    let w = blurred.width() as i32;
    let data = blurred.as_slice();
    let centre = y * blurred.width() + x;
    const CHUNK: usize = 64;
    let mut offset = [0i32; CHUNK];
    let mut au = [0f32; CHUNK];
    let mut av = [0f32; CHUNK];
    for ((px, py), out) in points.x.chunks(CHUNK).zip(points.y.chunks(CHUNK)).zip(out.chunks_mut(CHUNK)) {
        for i in 0..px.len() {
            let (u, v) = (c * px[i] - s * py[i], s * px[i] + c * py[i]);
            let (fu, fv) = (u.floor(), v.floor());
            offset[i] = round_i32(fv) * w + round_i32(fu);
            au[i] = u - fu;
            av[i] = v - fv;
        }
        for (i, o) in out.iter_mut().enumerate() {
            let at = |d: i32| f32::from(data[centre.wrapping_add_signed((offset[i] + d) as isize)]);
            let top = at(0) + au[i] * (at(1) - at(0));
            let bottom = at(w) + au[i] * (at(w + 1) - at(w));
            *o = top + av[i] * (bottom - top);
        }
    }
}

/// Steered binary tests on the blurred level at `(x, y)` with orientation `angle`.
/// Compiled also for AVX-512 (F, BW, VL, DQ) and for AVX2 + FMA, chosen at run time (same
/// results: no fused multiply-adds are formed implicitly, and float sums keep their order).
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+avx512dq", "x86_64+avx2+fma"))]
fn describe(blurred: &GrayImage, points: &Points, x: usize, y: usize, angle: f32) -> BinaryDescriptor {
    let mut v = [0f32; 512];
    steered_samples(blurred, x, y, angle, points, &mut v);
    let mut d = [0u64; 4];
    for (word, chunk) in d.iter_mut().zip(v.chunks_exact(128)) {
        for (k, pair) in chunk.chunks_exact(2).enumerate() {
            *word |= u64::from(pair[0] < pair[1]) << k;
        }
    }
    d
}

/// Corners of one pyramid level, the best `budget` by Harris measure, with their
/// orientation: `(x, y, Harris measure, angle in radians)`.
fn oriented_corners(level: &GrayImage, budget: usize, p: &OrbParams) -> Vec<(usize, usize, f32, f32)> {
    let mut corners = fast::detect(level, p.fast_threshold, p.edge_threshold);
    if corners.is_empty() || budget == 0 {
        return Vec::new();
    }
    // Pre-select twice the budget by FAST score (ties in row-major order), then rank by Harris
    // (as OpenCV does).
    if corners.len() > 2 * budget {
        corners
            .select_nth_unstable_by(2 * budget, |a, b| b.2.total_cmp(&a.2).then((a.1, a.0).cmp(&(b.1, b.0))));
        corners.truncate(2 * budget);
    }
    let mut ranked: Vec<(usize, usize, f32)> =
        corners.iter().map(|&(x, y, _)| (x, y, harris(level, x, y))).collect();
    ranked.sort_by(|a, b| b.2.total_cmp(&a.2).then((a.1, a.0).cmp(&(b.1, b.0))));
    ranked.truncate(budget);
    let spans = disc_spans(p.patch_size / 2);
    ranked.into_iter().map(|(x, y, response)| (x, y, response, centroid_angle(level, x, y, &spans))).collect()
}

/// Features of one pyramid level, the best `budget` by Harris measure.
fn level_features(
    level: &GrayImage,
    index: usize,
    budget: usize,
    p: &OrbParams,
    points: &Points,
) -> Vec<(Keypoint, BinaryDescriptor)> {
    let corners = oriented_corners(level, budget, p);
    if corners.is_empty() {
        return Vec::new();
    }
    let blurred = blur_u8(level, &blur_kernel());
    let scale = p.scale_factor.powi(index as i32);
    corners
        .into_iter()
        .map(|(x, y, response, angle)| {
            let kp = Keypoint {
                x: x as f32 * scale,
                y: y as f32 * scale,
                size: p.patch_size as f32 * scale,
                angle,
                response,
                octave: index as i32,
            };
            (kp, describe(&blurred, points, x, y, angle))
        })
        .collect()
}

/// Per-level budgets: a geometric series of ratio `1/scale_factor` summing to `max_features`.
fn budgets(p: &OrbParams, levels: usize) -> Vec<usize> {
    let f = 1.0 / p.scale_factor as f64;
    let first = p.max_features as f64 * (1.0 - f) / (1.0 - f.powi(levels as i32));
    let mut out: Vec<usize> = (0..levels).map(|l| (first * f.powi(l as i32)).round() as usize).collect();
    let assigned: usize = out[..levels - 1].iter().sum();
    out[levels - 1] = p.max_features.saturating_sub(assigned);
    out
}

/// The 8-bit pyramid of `img`, finest level first (empty when `img` is within the border).
fn levels(img: &GrayF32Image, p: &OrbParams) -> Vec<GrayImage> {
    if img.width() <= 2 * p.edge_threshold || img.height() <= 2 * p.edge_threshold {
        return Vec::new();
    }
    let finest = to_u8(img);
    let coarser = pyramid(&finest, p);
    std::iter::once(finest).chain(coarser).collect()
}

/// Detects ORB keypoints in `img` (grey, 0–255) and describes them with the learned test
/// pattern ([`LEARNED_PATTERN`], scaled by `patch_size / 31`). Images smaller than the border
/// on the finest level give no features; non-finite pixels are an error.
pub fn orb(img: &GrayF32Image, params: &OrbParams) -> Result<OrbFeatures, FeatureError> {
    let scale = params.patch_size as f32 / LEARNED_PATCH as f32;
    let tests: Vec<[f32; 4]> = LEARNED_PATTERN.iter().map(|t| t.map(|v| f32::from(v) * scale)).collect();
    features(img, params, &tests)
}

/// [`orb`] with another set of 256 binary tests `[x1, y1, x2, y2]` (patch pixels about the
/// keypoint before steering, each within `patch_size / 2`; bit `k` is set when the blurred
/// level is darker at the first point of test `k` than at the second).
pub fn orb_with_pattern(
    img: &GrayF32Image,
    params: &OrbParams,
    tests: &[BinaryTest],
) -> Result<OrbFeatures, FeatureError> {
    let half = (params.patch_size / 2) as f64;
    check_param("tests", tests.len() as f64, tests.len() == 256, "256 tests")?;
    let reach = tests.iter().flatten().map(|&v| f64::from(v).abs()).fold(0.0, f64::max);
    check_param("tests", reach, reach <= half, "coordinates within patch_size / 2")?;
    let tests: Vec<[f32; 4]> = tests.iter().map(|t| t.map(f32::from)).collect();
    features(img, params, &tests)
}

fn features(img: &GrayF32Image, params: &OrbParams, tests: &[[f32; 4]]) -> Result<OrbFeatures, FeatureError> {
    check(params)?;
    check_finite(img)?;
    let levels = levels(img, params);
    if levels.is_empty() {
        return Ok(OrbFeatures::default());
    }
    let budget = budgets(params, levels.len());
    let points = Points::of_tests(tests);
    let found: Vec<Vec<_>> = levels
        .par_iter()
        .enumerate()
        .map(|(l, level)| level_features(level, l, budget[l], params, &points))
        .collect();
    let mut out = OrbFeatures::default();
    for (kp, d) in found.into_iter().flatten() {
        out.keypoints.push(kp);
        out.descriptors.push(d);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn learned_pattern_is_256_distinct_non_overlapping_tests_inside_the_patch() {
        let t = &LEARNED_PATTERN;
        assert!(t.iter().flatten().all(|v| v.abs() <= 13));
        // The two points' 5×5 windows are disjoint.
        assert!(t.iter().all(|t| (t[0] - t[2]).abs() >= 5 || (t[1] - t[3]).abs() >= 5));
        let mut sorted = t.to_vec();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), 256);
    }

    #[test]
    fn steered_samples_are_bilinear_at_the_rotated_points() {
        let img = Image::from_fn(40, 40, |x, y| ((x * 37 + y * 11) % 200) as u8);
        let points = Points { x: vec![0.0, 3.0, -5.5, 7.25], y: vec![0.0, -2.0, 4.0, 6.5] };
        let angle = 0.7f32;
        let mut got = [0f32; 4];
        steered_samples(&img, 20, 18, angle, &points, &mut got);
        let f = img.to_f32();
        for (i, &g) in got.iter().enumerate() {
            let (s, c) = angle.sin_cos();
            let (px, py) = (points.x[i], points.y[i]);
            let want =
                markerless_image::sample_bilinear_clamped(&f, 20.0 + c * px - s * py, 18.0 + s * px + c * py);
            assert!((g - want).abs() < 1e-3, "point {i}: {g} vs {want}");
        }
    }

    #[test]
    fn centroid_points_to_the_bright_side() {
        // Brightness grows along direction a: the centroid lies in direction a.
        let a = 2.2f32;
        // A steep ramp, so that rounding to 8 bits moves the centroid little.
        let img = Image::from_fn(50, 50, |x, y| 120.0 + 2.5 * (a.cos() * x as f32 + a.sin() * y as f32));
        let got = centroid_angle(&img.to_u8(), 25, 25, &disc_spans(15));
        assert!((got - a).abs() < 3e-3, "{got}");
    }

    #[test]
    fn downscale_matches_clamped_bilinear_sampling() {
        let img = Image::from_fn(23, 17, |x, y| ((x * 7 + y * 13) % 31) as f32 + 0.25 * x as f32);
        let out = downscale(&img.to_u8(), 1.2, 19, 14);
        for y in 0..14 {
            for x in 0..19 {
                let want = markerless_image::sample_bilinear_clamped(
                    &img.to_u8().to_f32(),
                    x as f32 * 1.2,
                    y as f32 * 1.2,
                );
                assert!((f32::from(out.get(x, y)) - want).abs() <= 0.5 + 1e-4, "({x}, {y})");
            }
        }
    }

    /// Random bytes, seeded.
    fn noise(w: usize, h: usize, seed: u64) -> GrayImage {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        Image::from_fn(w, h, |_, _| rng.gen_range(0..=255u8))
    }

    // The kernels below run their AVX2 clones on an AVX2 machine; each is compared bit for bit
    // with a scalar reference doing the same arithmetic pixel by pixel.

    #[test]
    fn downscale_and_rounding_are_the_pixelwise_reference() {
        let src = noise(203, 77, 11);
        let (w, h, step) = (169, 64, 1.2f32);
        let out = downscale(&src, step, w, h);
        let at = |x: usize, y: usize| f32::from(src.get(x.min(202), y.min(76)));
        for y in 0..h {
            let cy = (y as f32 * step).clamp(0.0, 76.0);
            let (y0, ay) = (cy.floor() as usize, cy - cy.floor());
            for x in 0..w {
                let cx = (x as f32 * step).clamp(0.0, 202.0);
                let (x0, ax) = (cx.floor() as usize, cx - cx.floor());
                let col = |x: usize| at(x, y0) + ay * (at(x, y0 + 1) - at(x, y0));
                let v = col(x0) + ax * (col(x0 + 1) - col(x0));
                assert_eq!(out.get(x, y), v.round_ties_even() as u8, "({x}, {y})");
            }
        }
        let f = Image::from_fn(67, 5, |x, y| (x as f32 - 5.0) * 4.3 + y as f32 * 0.5);
        let want: Vec<u8> =
            f.as_slice().iter().map(|v| v.clamp(0.0, 255.0).round_ties_even() as u8).collect();
        assert_eq!(to_u8(&f).as_slice(), &want[..]);
    }

    #[test]
    fn fixed_point_blur_is_the_pixelwise_reference() {
        let img = noise(101, 37, 12);
        let half = blur_kernel();
        let mut k: Vec<u32> = half.iter().map(|&v| (v * 256.0).round() as u32).collect();
        k[0] = 256 + k[0] - (k[0] + 2 * k[1..].iter().sum::<u32>());
        let reflect = |i: isize, n: usize| -> usize {
            let i = i.unsigned_abs();
            if i >= n {
                2 * (n - 1) - i
            } else {
                i
            }
        };
        let got = crate::blur::blur_u8(&img, &half);
        for y in 0..37 {
            let col = |x: usize| -> u32 {
                (-3..=3isize)
                    .map(|i| k[i.unsigned_abs()] * u32::from(img.get(x, reflect(y as isize + i, 37))))
                    .sum()
            };
            for x in 0..101 {
                let acc: u32 =
                    (-3..=3isize).map(|i| k[i.unsigned_abs()] * col(reflect(x as isize + i, 101))).sum();
                assert_eq!(u32::from(got.get(x, y)), (acc + (1 << 15)) >> 16, "({x}, {y})");
            }
        }
    }

    #[test]
    fn descriptors_are_the_pointwise_reference_tests() {
        let img = noise(80, 80, 13);
        let points = Points::of_tests(&LEARNED_PATTERN.map(|t| t.map(f32::from)));
        for angle in [0.0f32, 0.9, 2.5, 5.1] {
            let (s, c) = angle.sin_cos();
            let sample = |px: f32, py: f32| -> f32 {
                let (u, v) = (c * px - s * py, s * px + c * py);
                let (fu, fv) = (u.floor(), v.floor());
                let (x, y) = ((40 + fu as i32) as usize, (41 + fv as i32) as usize);
                let at = |dx: usize, dy: usize| f32::from(img.get(x + dx, y + dy));
                let top = at(0, 0) + (u - fu) * (at(1, 0) - at(0, 0));
                let bottom = at(0, 1) + (u - fu) * (at(1, 1) - at(0, 1));
                top + (v - fv) * (bottom - top)
            };
            let mut want = [0u64; 4];
            for k in 0..256 {
                let (a, b) = (2 * k, 2 * k + 1);
                let bit = sample(points.x[a], points.y[a]) < sample(points.x[b], points.y[b]);
                want[k / 64] |= u64::from(bit) << (k % 64);
            }
            assert_eq!(describe(&img, &points, 40, 41, angle), want, "angle {angle}");
        }
    }

    #[test]
    fn harris_and_centroid_are_the_pixelwise_reference() {
        let img = noise(60, 60, 14);
        let v = |x: usize, y: usize| f32::from(img.get(x, y));
        let (mut a, mut b, mut c) = (0.0f32, 0.0f32, 0.0f32);
        for y in 27..=33 {
            for x in 27..=33 {
                let gx = (v(x + 1, y - 1) - v(x - 1, y - 1))
                    + 2.0 * (v(x + 1, y) - v(x - 1, y))
                    + (v(x + 1, y + 1) - v(x - 1, y + 1));
                let gy = (v(x - 1, y + 1) - v(x - 1, y - 1))
                    + 2.0 * (v(x, y + 1) - v(x, y - 1))
                    + (v(x + 1, y + 1) - v(x + 1, y - 1));
                a += gx * gx;
                b += gy * gy;
                c += gx * gy;
            }
        }
        assert_eq!(harris(&img, 30, 30).to_bits(), (a * b - c * c - HARRIS_K * (a + b) * (a + b)).to_bits());
        let spans = disc_spans(15);
        let (mut m10, mut m01) = (0i64, 0i64);
        for dy in -15..=15i64 {
            let span = spans[dy.unsigned_abs() as usize] as i64;
            for dx in -span..=span {
                let p = i64::from(img.get((30 + dx) as usize, (30 + dy) as usize));
                m10 += dx * p;
                m01 += dy * p;
            }
        }
        let want = (m01 as f32).atan2(m10 as f32).rem_euclid(std::f32::consts::TAU);
        assert_eq!(centroid_angle(&img, 30, 30, &spans).to_bits(), want.to_bits());
    }

    #[test]
    fn budgets_sum_to_the_maximum() {
        let b = budgets(&OrbParams::default(), 8);
        assert_eq!(b.iter().sum::<usize>(), 500);
        assert!(b[0] > b[7]);
    }
}

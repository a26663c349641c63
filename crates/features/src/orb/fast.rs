//! FAST-9 corners (Rosten & Drummond 2006): a pixel is a corner when 9 contiguous pixels of the
//! 16 on a radius-3 Bresenham circle are all brighter than it by more than `t`, or all darker.

use markerless_image::GrayImage;

/// The circle, clockwise from the top.
const CIRCLE: [(isize, isize); 16] = [
    (0, -3),
    (1, -3),
    (2, -2),
    (3, -1),
    (3, 0),
    (3, 1),
    (2, 2),
    (1, 3),
    (0, 3),
    (-1, 3),
    (-2, 2),
    (-3, 1),
    (-3, 0),
    (-3, -1),
    (-2, -2),
    (-1, -3),
];
/// Contiguous arc length.
const ARC: usize = 9;

/// Pixels scored together by [`score_block`] (one or two SIMD registers of bytes).
const LANES: usize = 32;

/// FAST scores of the `N` pixels `x0 .. x0 + N` of row `y` (which must lie 3 pixels inside the
/// image): the largest `t'` for which the pixel is a FAST-9 corner, or 0 when that is not above
/// `t`. Over the 16 arcs of 9 circle pixels, a bright arc clears the centre `p` by its minimum
/// minus `p`, a dark one by `p` minus its maximum; so the score is
/// `max(max_arcs min(arc) − p, p − min_arcs max(arc))`, saturating at 0. Every step is a
/// lane-wise byte operation on `[u8; N]`, so that it vectorises.
#[inline(always)]
fn score_block<const N: usize>(img: &GrayImage, x0: usize, y: usize, t: u8, out: &mut [u8; N]) {
    let lanes = |dx: isize, dy: isize| -> &[u8; N] {
        let start = (x0 as isize + dx) as usize;
        img.row((y as isize + dy) as usize)[start..start + N].try_into().expect("N pixels")
    };
    let centre = lanes(0, 0);
    // A 9-arc holds two neighbouring compass pixels (of 0, 4, 8, 12): skip blocks where no
    // pixel has such a pair all brighter than centre + t or all darker than centre − t.
    let compass = [lanes(0, -3), lanes(3, 0), lanes(0, 3), lanes(-3, 0)];
    let mut any = false;
    for i in 0..N {
        let (hi, lo) = (centre[i].saturating_add(t), centre[i].saturating_sub(t));
        // Written out: `[_; 4].map` is not always inlined into the SIMD clones.
        let b = [compass[0][i] > hi, compass[1][i] > hi, compass[2][i] > hi, compass[3][i] > hi];
        let d = [compass[0][i] < lo, compass[1][i] < lo, compass[2][i] < lo, compass[3][i] < lo];
        let pair = |m: [bool; 4]| (m[0] & m[1]) | (m[1] & m[2]) | (m[2] & m[3]) | (m[3] & m[0]);
        any |= pair(b) | pair(d);
    }
    if !any {
        *out = [0; N];
        return;
    }
    let mut ring = [[0u8; N]; 16];
    for (r, &(dx, dy)) in ring.iter_mut().zip(&CIRCLE) {
        *r = *lanes(dx, dy);
    }
    let max_min = arc_extreme(&ring, u8::min, u8::max, 0);
    let min_max = arc_extreme(&ring, u8::max, u8::min, 255);
    for i in 0..N {
        let s = max_min[i].saturating_sub(centre[i]).max(centre[i].saturating_sub(min_max[i]));
        out[i] = if s > t { s } else { 0 };
    }
}

/// Lane-wise, over the 16 cyclic arcs of [`ARC`] entries of `m`: `reduce` over the arcs of
/// `combine` over each arc (min then max: the largest arc minimum; max then min: the smallest
/// arc maximum), by sliding extrema with doubling spans (2, 4, 8, then 9).
#[inline(always)]
fn arc_extreme<const N: usize>(
    m: &[[u8; N]; 16],
    combine: impl Fn(u8, u8) -> u8 + Copy,
    reduce: impl Fn(u8, u8) -> u8,
    start: u8,
) -> [u8; N] {
    let m2 = slide(m, 1, combine);
    let m4 = slide(&m2, 2, combine);
    let m8 = slide(&m4, 4, combine);
    let mut best = [start; N];
    for k in 0..16 {
        let arc = lanewise(&m8[k], &m[(k + ARC - 1) % 16], combine);
        for i in 0..N {
            best[i] = reduce(best[i], arc[i]);
        }
    }
    best
}

/// `f` of `a` and `b`, lane by lane. (Helpers are functions with `#[inline(always)]` rather than
/// closures or `std::array::from_fn`, which are not always inlined into the AVX2 clone.)
#[inline(always)]
fn lanewise<const N: usize>(a: &[u8; N], b: &[u8; N], f: impl Fn(u8, u8) -> u8) -> [u8; N] {
    let mut out = [0u8; N];
    for i in 0..N {
        out[i] = f(a[i], b[i]);
    }
    out
}

/// Entry `k` is [`lanewise`] `f` of entries `k` and `k + d` (cyclic) of `m`.
#[inline(always)]
fn slide<const N: usize>(m: &[[u8; N]; 16], d: usize, f: impl Fn(u8, u8) -> u8 + Copy) -> [[u8; N]; 16] {
    let mut out = [[0u8; N]; 16];
    for (k, o) in out.iter_mut().enumerate() {
        *o = lanewise(&m[k], &m[(k + d) % 16], f);
    }
    out
}

/// FAST scores of `n` pixels from `(x0, y)` into `out`: blocks of [`LANES`], the last one
/// shifted left to end at the row's end (overlapping), single pixels when `n < LANES`.
#[inline(always)]
fn score_row(img: &GrayImage, x0: usize, y: usize, t: u8, out: &mut [u8]) {
    let n = out.len();
    if n < LANES {
        for (i, o) in out.iter_mut().enumerate() {
            let mut one = [0u8; 1];
            score_block(img, x0 + i, y, t, &mut one);
            *o = one[0];
        }
        return;
    }
    let mut i = 0;
    while i < n {
        let start = i.min(n - LANES);
        let block: &mut [u8; LANES] = (&mut out[start..start + LANES]).try_into().expect("LANES pixels");
        score_block(img, x0 + start, y, t, block);
        i = start + LANES;
    }
}

/// FAST-9 corners of the 8-bit `img` with threshold `t` (intensity levels; a fractional part
/// changes nothing on integer differences) at least `border` pixels (≥ 3) from every edge,
/// after 3×3 non-maximum suppression of the score: `(x, y, score)` in row-major order.
/// Compiled also for AVX-512 (F, BW, VL, DQ) and for AVX2, chosen at run time (byte arithmetic:
/// same results).
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+avx512dq", "x86_64+avx2+fma"))]
pub(crate) fn detect(img: &GrayImage, t: f32, border: usize) -> Vec<(usize, usize, f32)> {
    let (w, h) = img.size();
    let border = border.max(4);
    if w <= 2 * border || h <= 2 * border {
        return Vec::new();
    }
    let t8 = t.floor().clamp(0.0, 255.0) as u8;
    // Scores of the searched area plus a one-pixel ring for the suppression, three rows at a
    // time (row j in slot j mod 3) so that they stay in the first-level cache.
    let (x0, y0, sw, sh) = (border - 1, border - 1, w - 2 * border + 2, h - 2 * border + 2);
    let mut rows = [vec![0u8; sw], vec![0u8; sw], vec![0u8; sw]];
    score_row(img, x0, y0, t8, &mut rows[0]);
    score_row(img, x0, y0 + 1, t8, &mut rows[1]);
    let mut out = Vec::new();
    let mut keep = vec![0u8; sw - 2];
    for j in 1..sh - 1 {
        score_row(img, x0, y0 + j + 1, t8, &mut rows[(j + 1) % 3]);
        let (up, mid, down) = (&rows[(j - 1) % 3], &rows[j % 3], &rows[(j + 1) % 3]);
        fn shifted(r: &[u8]) -> [&[u8]; 3] {
            [&r[..r.len() - 2], &r[1..r.len() - 1], &r[2..]]
        }
        suppress_row(shifted(up), shifted(mid), shifted(down), &mut keep);
        // Whole zero words are skipped at once.
        for (c, chunk) in keep.chunks(8).enumerate() {
            let mut word = chunk.iter().rev().fold(0u64, |acc, &f| (acc << 8) | u64::from(f));
            while word != 0 {
                let k = word.trailing_zeros() as usize / 8;
                word &= !(0xff << (8 * k));
                let i = c * 8 + k + 1;
                out.push((x0 + i, y0 + j, f32::from(mid[i])));
            }
        }
    }
    out
}

/// 3×3 non-maximum suppression of one score row: `keep[i]` is 1 when the centre `mid[1][i]` is
/// non-zero, above its earlier neighbours (`up[·][i]`, `mid[0][i]`) and not below its later ones
/// (`mid[2][i]`, `down[·][i]`), so that exactly one pixel of a tied plateau wins. The slices
/// are the rows shifted by −1, 0, +1 pixels.
#[inline(always)]
fn suppress_row(up: [&[u8]; 3], mid: [&[u8]; 3], down: [&[u8]; 3], keep: &mut [u8]) {
    let n = keep.len();
    let (u0, u1, u2) = (&up[0][..n], &up[1][..n], &up[2][..n]);
    let (m0, v, m2) = (&mid[0][..n], &mid[1][..n], &mid[2][..n]);
    let (d0, d1, d2) = (&down[0][..n], &down[1][..n], &down[2][..n]);
    for i in 0..n {
        let c = v[i];
        let earlier = (c > u0[i]) & (c > u1[i]) & (c > u2[i]) & (c > m0[i]);
        let later = (c >= m2[i]) & (c >= d0[i]) & (c >= d1[i]) & (c >= d2[i]);
        keep[i] = u8::from(earlier & later & (c > 0));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use markerless_image::Image;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn bright_square_corner_is_found_and_edges_are_not() {
        // A bright quadrant x ≥ 20, y ≥ 20: its corner (20, 20) sees 5 of 16 circle pixels
        // bright and 11 dark: a dark 9-arc, so a corner. Straight edges see at most 7 dark.
        let img = Image::from_fn(40, 40, |x, y| if x >= 20 && y >= 20 { 200u8 } else { 50 });
        let c = detect(&img, 20.0, 4);
        assert!(!c.is_empty());
        assert!(c.iter().all(|&(x, y, _)| (19..=21).contains(&x) && (19..=21).contains(&y)), "{c:?}");
        assert!(detect(&Image::filled(40, 40, 9u8), 20.0, 4).is_empty());
    }

    /// Brute-force FAST-9 score: the best arc's extreme difference, or 0 when not above `t`.
    fn reference_score(img: &GrayImage, x: usize, y: usize, t: i32) -> u8 {
        let p = i32::from(img.get(x, y));
        let d: Vec<i32> = CIRCLE
            .iter()
            .map(|&(dx, dy)| i32::from(img.get((x as isize + dx) as usize, (y as isize + dy) as usize)) - p)
            .collect();
        let best = (0..16)
            .map(|s| {
                let arc = (0..ARC).map(|k| d[(s + k) % 16]);
                arc.clone().min().unwrap().max(-arc.max().unwrap())
            })
            .max()
            .unwrap();
        if best > t {
            best as u8
        } else {
            0
        }
    }

    fn noisy_blobs(w: usize, h: usize, seed: u64) -> GrayImage {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        Image::from_fn(w, h, |x, y| {
            let blob = if (x / 7 + y / 5) % 3 == 0 { 120 } else { 0 };
            blob + rng.gen_range(0..136u8)
        })
    }

    #[test]
    fn row_scores_are_the_brute_force_scores() {
        // Wide rows (blocks, the last one overlapping) and narrow ones (single pixels).
        for (w, seed) in [(80, 3), (20, 4)] {
            let img = noisy_blobs(w, 30, seed);
            let mut row = vec![0u8; w - 6];
            let mut corners = 0;
            for y in 3..27 {
                score_row(&img, 3, y, 20, &mut row);
                for (i, &got) in row.iter().enumerate() {
                    assert_eq!(got, reference_score(&img, 3 + i, y, 20), "({}, {y})", 3 + i);
                    corners += usize::from(got > 0);
                }
            }
            assert!(corners > 20, "{corners} corners");
        }
    }

    #[test]
    fn detections_are_the_strict_local_maxima_of_the_score() {
        let img = noisy_blobs(90, 60, 7);
        let border = 5;
        let got = detect(&img, 20.0, border);
        let s = |x: usize, y: usize| reference_score(&img, x, y, 20);
        let mut want = Vec::new();
        for y in border..60 - border {
            for x in border..90 - border {
                let v = s(x, y);
                let earlier = [s(x - 1, y - 1), s(x, y - 1), s(x + 1, y - 1), s(x - 1, y)];
                let later = [s(x + 1, y), s(x - 1, y + 1), s(x, y + 1), s(x + 1, y + 1)];
                if v > 0 && earlier.iter().all(|&e| e < v) && later.iter().all(|&l| l <= v) {
                    want.push((x, y, f32::from(v)));
                }
            }
        }
        assert!(want.len() > 30, "{} corners", want.len());
        assert_eq!(got, want);
    }
}

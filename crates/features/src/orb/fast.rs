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

/// Does the 16-bit circular mask hold `ARC` consecutive set bits?
#[inline]
fn has_arc(mask: u32) -> bool {
    let mut m = mask | (mask << 16);
    // After k steps bit i is set iff bits i..i+k+1 were all set.
    for _ in 1..ARC {
        m &= m >> 1;
    }
    m & 0xffff != 0
}

/// Largest `t'` ≥ `t` for which `(x, y)` is a FAST-9 corner (the minimum difference over the
/// best 9-arc), or 0 when it is no corner at threshold `t`; `(x, y)` must be 3 pixels inside.
fn score(img: &GrayImage, x: usize, y: usize, t: i16) -> i16 {
    let w = img.width() as isize;
    let data = img.as_slice();
    let centre = (y * img.width() + x) as isize;
    let p = i16::from(data[centre as usize]);
    let ring: [i16; 16] = std::array::from_fn(|i| {
        let (dx, dy) = CIRCLE[i];
        i16::from(data[(centre + dy * w + dx) as usize]) - p
    });
    let (mut bright, mut dark) = (0u32, 0u32);
    for (i, &d) in ring.iter().enumerate() {
        bright |= u32::from(d > t) << i;
        dark |= u32::from(d < -t) << i;
    }
    if !has_arc(bright) && !has_arc(dark) {
        return 0;
    }
    best_arc(&ring)
}

/// `max` over the 16 arcs of 9 pixels of `min(arc)` and of `−max(arc)`: the largest threshold
/// at which the ring still holds a bright or a dark arc. Sliding minima by doubling (spans 2, 4,
/// 8, then 9) over the ring written out twice, in fixed-width loops that vectorise.
fn best_arc(ring: &[i16; 16]) -> i16 {
    let mut lo = [0i16; 32];
    let mut hi = [0i16; 32];
    for i in 0..32 {
        lo[i] = ring[i % 16];
        hi[i] = ring[i % 16];
    }
    let ext = lo;
    for k in [1, 2, 4] {
        for i in 0..32 - k {
            lo[i] = lo[i].min(lo[i + k]);
            hi[i] = hi[i].max(hi[i + k]);
        }
    }
    let mut best = 0i16;
    for i in 0..16 {
        best = best.max(lo[i].min(ext[i + 8])).max(-hi[i].max(ext[i + 8]));
    }
    best
}

/// Marks `flags[i]` for the pixels `x0 + i` of row `y` that pass the pre-test on every second
/// circle pixel: 9 contiguous circle pixels include 4 contiguous ones of these 8, so a corner
/// has 4 of them in a row all brighter than `p + t` or all darker than `p − t`. Branch-free so
/// that it vectorises.
fn pretest_row(img: &GrayImage, y: usize, x0: usize, t: u8, flags: &mut [u8]) {
    let n = flags.len();
    let at = |dx: isize, dy: isize| {
        let start = (x0 as isize + dx) as usize;
        &img.row((y as isize + dy) as usize)[start..start + n]
    };
    // Circle pixels 0, 2, 4, …, 14 (clockwise from the top).
    let ring = [at(0, -3), at(2, -2), at(3, 0), at(2, 2), at(0, 3), at(-2, 2), at(-3, 0), at(-2, -2)];
    let centre = at(0, 0);
    for i in 0..n {
        let p = centre[i];
        // `p + t` saturating at 255 (or `p − t` at 0) can pass no strict test: no false marks.
        let (hi, lo) = (p.saturating_add(t), p.saturating_sub(t));
        let b: [bool; 8] = std::array::from_fn(|k| ring[k][i] > hi);
        let d: [bool; 8] = std::array::from_fn(|k| ring[k][i] < lo);
        // Four cyclically contiguous true values of the 8: pairs, then pairs of pairs.
        let run4 = |m: [bool; 8]| {
            let pair: [bool; 8] = std::array::from_fn(|k| m[k] & m[(k + 1) % 8]);
            (0..8).fold(false, |any, k| any | (pair[k] & pair[(k + 2) % 8]))
        };
        flags[i] = u8::from(run4(b) | run4(d));
    }
}

/// FAST-9 corners of the 8-bit `img` with threshold `t` (intensity levels; a fractional part
/// changes nothing on integer differences) at least `border` pixels (≥ 3) from every edge,
/// after 3×3 non-maximum suppression of the score: `(x, y, score)` in row-major order.
pub(crate) fn detect(img: &GrayImage, t: f32, border: usize) -> Vec<(usize, usize, f32)> {
    let (w, h) = img.size();
    let border = border.max(4);
    if w <= 2 * border || h <= 2 * border {
        return Vec::new();
    }
    let t8 = t.floor().clamp(0.0, 255.0) as u8;
    let t16 = i16::from(t8);
    // Scores of the searched area plus a one-pixel ring for the suppression.
    let (x0, y0, sw, sh) = (border - 1, border - 1, w - 2 * border + 2, h - 2 * border + 2);
    let mut s = vec![0i16; sw * sh];
    let mut flags = vec![0u8; sw];
    let mut candidates = Vec::new();
    for j in 0..sh {
        pretest_row(img, y0 + j, x0, t8, &mut flags);
        // Whole zero words of flags are skipped at once.
        for (c, chunk) in flags.chunks(8).enumerate() {
            let word = chunk.iter().rev().fold(0u64, |acc, &f| (acc << 8) | u64::from(f));
            if word == 0 {
                continue;
            }
            for (k, &f) in chunk.iter().enumerate() {
                let i = c * 8 + k;
                if f == 0 {
                    continue;
                }
                let sc = score(img, x0 + i, y0 + j, t16);
                if sc > t16 {
                    s[j * sw + i] = sc;
                    // The outer ring only takes part in the suppression.
                    if (1..sw - 1).contains(&i) && (1..sh - 1).contains(&j) {
                        candidates.push((i, j));
                    }
                }
            }
        }
    }
    candidates
        .into_iter()
        .filter_map(|(i, j)| {
            let v = s[j * sw + i];
            // Strict against earlier neighbours, non-strict against later ones: one winner per tie.
            let earlier = [(j - 1) * sw + i - 1, (j - 1) * sw + i, (j - 1) * sw + i + 1, j * sw + i - 1];
            let later = [j * sw + i + 1, (j + 1) * sw + i - 1, (j + 1) * sw + i, (j + 1) * sw + i + 1];
            (earlier.iter().all(|&k| s[k] < v) && later.iter().all(|&k| s[k] <= v)).then_some((
                x0 + i,
                y0 + j,
                f32::from(v),
            ))
        })
        .collect()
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

    #[test]
    fn pretest_keeps_every_corner() {
        // On noise with blobs, every pixel scoring as a corner passes the pre-test.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let img = Image::from_fn(64, 48, |x, y| {
            let blob = if (x / 7 + y / 5) % 3 == 0 { 120 } else { 0 };
            blob + rng.gen_range(0..100u8)
        });
        let mut flags = vec![0u8; 64 - 6];
        let mut corners = 0;
        for y in 3..45 {
            pretest_row(&img, y, 3, 20, &mut flags);
            for x in 3..61 {
                if score(&img, x, y, 20) > 20 {
                    corners += 1;
                    assert_eq!(flags[x - 3], 1, "corner ({x}, {y}) rejected");
                }
            }
        }
        assert!(corners > 50, "{corners} corners");
    }

    #[test]
    fn best_arc_is_the_brute_force_arc_extremum() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..500 {
            let ring: [i16; 16] = std::array::from_fn(|_| rng.gen_range(-255..=255));
            let want = (0..16)
                .map(|s| {
                    let arc = (0..ARC).map(|k| ring[(s + k) % 16]);
                    arc.clone().min().unwrap().max(-arc.max().unwrap())
                })
                .max()
                .unwrap()
                .max(0);
            assert_eq!(best_arc(&ring), want, "{ring:?}");
        }
    }

    #[test]
    fn arc_test_needs_nine_contiguous_bits_around_the_circle() {
        assert!(has_arc(0b1_1111_1111));
        assert!(!has_arc(0b1111_1111));
        // Wrapping: bits 12..15 and 0..4 form a 9-arc.
        assert!(has_arc(0b1111_0000_0001_1111));
        assert!(!has_arc(0b1111_0000_0000_1111));
    }
}

//! FAST-9 corners (Rosten & Drummond 2006): a pixel is a corner when 9 contiguous pixels of the
//! 16 on a radius-3 Bresenham circle are all brighter than it by more than `t`, or all darker.

use markerless_image::GrayF32Image;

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
fn score(img: &GrayF32Image, x: usize, y: usize, t: f32) -> f32 {
    let w = img.width();
    let data = img.as_slice();
    let centre = y * w + x;
    let p = data[centre];
    let at = |i: usize| {
        let (dx, dy) = CIRCLE[i];
        data[(centre as isize + dy * w as isize + dx) as usize] - p
    };
    // Any 9-arc covers two of the four compass pixels: reject cheaply first.
    let compass = [at(0), at(4), at(8), at(12)];
    if compass.iter().filter(|&&d| d > t).count() < 2 && compass.iter().filter(|&&d| d < -t).count() < 2 {
        return 0.0;
    }
    let ring: [f32; 16] = std::array::from_fn(at);
    let (mut bright, mut dark) = (0u32, 0u32);
    for (i, &d) in ring.iter().enumerate() {
        bright |= u32::from(d > t) << i;
        dark |= u32::from(d < -t) << i;
    }
    if !has_arc(bright) && !has_arc(dark) {
        return 0.0;
    }
    let mut best = 0.0f32;
    for start in 0..16 {
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for k in 0..ARC {
            let d = ring[(start + k) % 16];
            lo = lo.min(d);
            hi = hi.max(d);
        }
        best = best.max(lo).max(-hi);
    }
    best
}

/// FAST-9 corners of `img` with threshold `t` at least `border` pixels (≥ 3) from every edge,
/// after 3×3 non-maximum suppression of the score: `(x, y, score)` in row-major order.
pub(crate) fn detect(img: &GrayF32Image, t: f32, border: usize) -> Vec<(usize, usize, f32)> {
    let (w, h) = img.size();
    let border = border.max(4);
    if w <= 2 * border || h <= 2 * border {
        return Vec::new();
    }
    // Scores of the searched area plus a one-pixel ring for the suppression.
    let (x0, y0, sw, sh) = (border - 1, border - 1, w - 2 * border + 2, h - 2 * border + 2);
    let mut s = vec![0.0f32; sw * sh];
    for (j, row) in s.chunks_exact_mut(sw).enumerate() {
        for (i, v) in row.iter_mut().enumerate() {
            let sc = score(img, x0 + i, y0 + j, t);
            *v = if sc > t { sc } else { 0.0 };
        }
    }
    let mut out = Vec::new();
    for j in 1..sh - 1 {
        for i in 1..sw - 1 {
            let v = s[j * sw + i];
            if v <= 0.0 {
                continue;
            }
            // Strict against earlier neighbours, non-strict against later ones: one winner per tie.
            let earlier = [(j - 1) * sw + i - 1, (j - 1) * sw + i, (j - 1) * sw + i + 1, j * sw + i - 1];
            let later = [j * sw + i + 1, (j + 1) * sw + i - 1, (j + 1) * sw + i, (j + 1) * sw + i + 1];
            if earlier.iter().all(|&k| s[k] < v) && later.iter().all(|&k| s[k] <= v) {
                out.push((x0 + i, y0 + j, v));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use markerless_image::Image;

    #[test]
    fn bright_square_corner_is_found_and_edges_are_not() {
        // A bright quadrant x ≥ 20, y ≥ 20: its corner (20, 20) sees 5 of 16 circle pixels
        // bright and 11 dark: a dark 9-arc, so a corner. Straight edges see at most 7 dark.
        let img = Image::from_fn(40, 40, |x, y| if x >= 20 && y >= 20 { 200.0 } else { 50.0 });
        let c = detect(&img, 20.0, 4);
        assert!(!c.is_empty());
        assert!(c.iter().all(|&(x, y, _)| (19..=21).contains(&x) && (19..=21).contains(&y)), "{c:?}");
        assert!(detect(&Image::filled(40, 40, 9.0), 20.0, 4).is_empty());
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

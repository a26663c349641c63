//! Fast scalar approximations for the per-pixel gradient loops.

use std::f32::consts::{FRAC_PI_2, PI};

/// `atan2(y, x)` in `(−π, π]` to within 2·10⁻⁵ rad (Abramowitz & Stegun 4.4.49 polynomial for
/// atan on [0, 1], extended by octant symmetry); 0 for `(0, 0)`. Written with selects only, so
/// that loops over slices vectorise.
#[inline(always)]
pub(crate) fn atan2(y: f32, x: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = (ax.min(ay), ax.max(ay));
    // lo = hi = 0 gives 0 / MIN_POSITIVE = 0.
    let a = lo / hi.max(f32::MIN_POSITIVE);
    let s = a * a;
    let r = a * (0.999_866 + s * (-0.330_299_5 + s * (0.180_141 + s * (-0.085_133 + s * 0.020_835_1))));
    let r = if ay > ax { FRAC_PI_2 - r } else { r };
    let r = if x < 0.0 { PI - r } else { r };
    if y < 0.0 {
        -r
    } else {
        r
    }
}

/// `atan2` of every pair of `ys` and `xs` into `out` (all of one length).
pub(crate) fn atan2_slice(ys: &[f32], xs: &[f32], out: &mut [f32]) {
    for ((o, &y), &x) in out.iter_mut().zip(ys).zip(xs) {
        *o = atan2(y, x);
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn atan2_matches_std_everywhere() {
        let mut worst = 0.0f32;
        for i in -200..=200 {
            for j in -200..=200 {
                let (y, x) = (i as f32 * 0.37, j as f32 * 0.53);
                if x == 0.0 && y == 0.0 {
                    continue;
                }
                let d = (super::atan2(y, x) - y.atan2(x)).abs();
                worst = worst.max(d.min(std::f32::consts::TAU - d));
            }
        }
        assert!(worst < 2e-5, "max error {worst}");
        assert_eq!(super::atan2(0.0, 0.0), 0.0);
    }
}

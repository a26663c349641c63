//! Hash-based procedural noise in 3D: smooth value noise and cellular (Worley) noise.
//!
//! Both are pure functions of the point and a `seed`, so a texture built from them is fixed to the
//! world (view-consistent) and renders bit-identically on every run.

/// Integer lattice hash (multiply–xorshift avalanche) of a cell and a seed.
#[inline]
pub(crate) fn hash(x: i32, y: i32, z: i32, seed: u32) -> u32 {
    let mut h = (x as u32).wrapping_mul(0x8da6_b343)
        ^ (y as u32).wrapping_mul(0xd816_3841)
        ^ (z as u32).wrapping_mul(0xcb1a_b31f)
        ^ seed.wrapping_mul(0x9e37_79b9);
    h ^= h >> 16;
    h = h.wrapping_mul(0x7feb_352d);
    h ^= h >> 15;
    h = h.wrapping_mul(0x846c_a68b);
    h ^ (h >> 16)
}

/// The top 24 bits of a hash as a number in [0, 1).
#[inline]
pub(crate) fn unit(h: u32) -> f32 {
    (h >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// Floor of a float as an integer (faster than `f32::floor`, which is a libm call without SSE4.1).
#[inline]
pub(crate) fn floor_i(x: f32) -> i32 {
    let i = x as i32;
    i - i32::from((i as f32) > x)
}

/// Quintic fade 6t⁵ − 15t⁴ + 10t³ (C² continuous interpolation weight).
#[inline]
fn fade(t: f32) -> f32 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

/// Smooth value noise in [0, 1] with unit lattice spacing: random values at integer points,
/// blended with quintic weights.
pub fn value_noise(p: [f32; 3], seed: u32) -> f32 {
    let i = p.map(floor_i);
    let f = i.map(|v| v as f32);
    let w = [fade(p[0] - f[0]), fade(p[1] - f[1]), fade(p[2] - f[2])];
    let v = |dx: i32, dy: i32, dz: i32| unit(hash(i[0] + dx, i[1] + dy, i[2] + dz, seed));
    let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
    let x00 = lerp(v(0, 0, 0), v(1, 0, 0), w[0]);
    let x10 = lerp(v(0, 1, 0), v(1, 1, 0), w[0]);
    let x01 = lerp(v(0, 0, 1), v(1, 0, 1), w[0]);
    let x11 = lerp(v(0, 1, 1), v(1, 1, 1), w[0]);
    lerp(lerp(x00, x10, w[1]), lerp(x01, x11, w[1]), w[2])
}

/// The nearest and second-nearest feature points of cellular noise at a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorleyCell {
    /// Distance to the nearest feature point, in lattice units.
    pub f1: f32,
    /// Distance to the second-nearest feature point, in lattice units.
    pub f2: f32,
    /// Hash identifying the nearest feature point's cell (one value per "stone").
    pub id: u32,
    /// Vector from the point to the nearest feature point, in lattice units.
    pub to_nearest: [f32; 3],
}

/// Cellular (Worley) noise with one jittered feature point per unit lattice cell.
pub fn worley(p: [f32; 3], seed: u32) -> WorleyCell {
    let i = p.map(floor_i);
    let local = [p[0] - i[0] as f32, p[1] - i[1] as f32, p[2] - i[2] as f32];
    // Lower bound of the squared distance to any point of the neighbour cell at offset -1, 0, +1,
    // per axis; cells that cannot beat the second-nearest point so far are skipped. The centre
    // cell goes first so the bounds prune early.
    let bound = local.map(|l| [0.0, l * l, (1.0 - l) * (1.0 - l)]);
    const ORDER: [i32; 3] = [0, -1, 1];
    let (mut d1, mut d2, mut id, mut near) = (f32::MAX, f32::MAX, 0, [0.0; 3]);
    for (kz, dz) in ORDER.into_iter().enumerate() {
        for (ky, dy) in ORDER.into_iter().enumerate() {
            let byz = bound[2][kz] + bound[1][ky];
            if byz >= d2 {
                continue;
            }
            for (kx, dx) in ORDER.into_iter().enumerate() {
                if byz + bound[0][kx] >= d2 {
                    continue;
                }
                let h = hash(i[0] + dx, i[1] + dy, i[2] + dz, seed);
                let jx = dx as f32 + unit(h) - local[0];
                let jy = dy as f32 + unit(h.rotate_left(11)) - local[1];
                let jz = dz as f32 + unit(h.rotate_left(22)) - local[2];
                let d = jx * jx + jy * jy + jz * jz;
                if d < d1 {
                    (d2, d1, id, near) = (d1, d, h, [jx, jy, jz]);
                } else if d < d2 {
                    d2 = d;
                }
            }
        }
    }
    WorleyCell { f1: d1.sqrt(), f2: d2.sqrt(), id, to_nearest: near }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_noise_interpolates_lattice_values_continuously() {
        for k in 0..200 {
            let p = [k as f32 * 0.173 - 7.0, k as f32 * 0.311, -(k as f32) * 0.057];
            let v = value_noise(p, 3);
            assert!((0.0..=1.0).contains(&v));
            let q = [p[0] + 1e-3, p[1], p[2]];
            assert!((value_noise(q, 3) - v).abs() < 0.01, "jump at {p:?}");
        }
        // At a lattice point the noise equals the lattice value, and seeds decorrelate.
        assert_eq!(value_noise([2.0, -1.0, 5.0], 9), unit(hash(2, -1, 5, 9)));
        assert_ne!(value_noise([0.5, 0.5, 0.5], 1), value_noise([0.5, 0.5, 0.5], 2));
    }

    #[test]
    fn worley_distances_match_brute_force_over_wider_neighbourhood() {
        for k in 0..100 {
            let p = [k as f32 * 0.37 - 11.0, (k as f32 * 0.73).sin() * 5.0, k as f32 * 0.11];
            let c = worley(p, 5);
            let mut d: Vec<f32> = Vec::new();
            let i = p.map(|v| v.floor() as i32);
            for dz in -2..=2 {
                for dy in -2..=2 {
                    for dx in -2..=2 {
                        let h = hash(i[0] + dx, i[1] + dy, i[2] + dz, 5);
                        let q = [
                            (i[0] + dx) as f32 + unit(h),
                            (i[1] + dy) as f32 + unit(h.rotate_left(11)),
                            (i[2] + dz) as f32 + unit(h.rotate_left(22)),
                        ];
                        d.push(
                            ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt(),
                        );
                    }
                }
            }
            d.sort_by(f32::total_cmp);
            assert!((c.f1 - d[0]).abs() < 1e-4, "{p:?}");
            let n = c.to_nearest;
            assert!(((n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() - c.f1).abs() < 1e-4);
            assert!(c.f1 <= c.f2);
        }
    }
}

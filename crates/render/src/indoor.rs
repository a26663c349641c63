//! Indoor procedural albedos: floor tiles, wooden planks, painted walls with posters, book
//! shelves and a checked table cloth. Like the outdoor materials they are functions of the 3D
//! world point (view-consistent), with detail faded below the pixel footprint.
//!
//! Patterns are laid out in the surface's plane coordinates (see [`plane_coords`]): the two
//! world axes most parallel to the surface, so a floor at z = 0 does not sit on a lattice line.

use nalgebra::{Point3, Vector3};

use crate::material::{lod, mix, smoothstep};
use crate::noise::{floor_i, hash, unit, value_noise};

/// Contrast of a line of relative half width `half` at distance `d` (in cell units) from it:
/// 1 on the line, 0 off it, faded to the line's mean when the cell is few pixels wide.
#[inline]
fn line(d: f32, half: f32, cell: f32, fp: f32) -> f32 {
    let w = lod(half * cell * 4.0, fp);
    let on = smoothstep(half * 1.3, half * 0.7, d.abs());
    w * on + (1.0 - w) * (2.0 * half).min(1.0)
}

/// Distance of `x` (cell units) to the nearest integer.
#[inline]
fn to_grid(x: f32) -> f32 {
    x - x.round()
}

/// A point in the coordinates of the surface it lies on (m): `a`, `b` along the two world axes
/// most parallel to the surface (horizontal first; for walls `b` is the height z) and `layer`, a
/// whole number telling parallel surfaces apart (the rounded third coordinate with its side).
#[derive(Debug, Clone, Copy)]
pub(crate) struct PlanePoint {
    a: f32,
    b: f32,
    layer: i32,
}

/// [`PlanePoint`] of world point `p` on a surface with unit `normal`.
#[inline]
pub(crate) fn plane_coords(p: &Point3<f32>, normal: &Vector3<f32>) -> PlanePoint {
    let (nx, ny, nz) = (normal.x.abs(), normal.y.abs(), normal.z.abs());
    let side = |v: f32| if v > 0.0 { 1 } else { 0 };
    if nz >= nx && nz >= ny {
        PlanePoint { a: p.x, b: p.y, layer: 2 * floor_i(p.z + 0.5) + side(normal.z) }
    } else if nx >= ny {
        PlanePoint { a: p.y, b: p.z, layer: 2 * floor_i(p.x + 0.5) + side(normal.x) + 1000 }
    } else {
        PlanePoint { a: p.x, b: p.z, layer: 2 * floor_i(p.y + 0.5) + side(normal.y) + 2000 }
    }
}

/// The 3D point a pattern's noise is evaluated at: the plane coordinates and the layer.
#[inline]
fn noise_point(q: &PlanePoint) -> Point3<f32> {
    Point3::new(q.a, q.b, q.layer as f32 * 7.31)
}

/// Low-contrast value noise of wavelength `scale` (m), faded by the footprint, centred on 1.
#[inline]
fn grain(p: &Point3<f32>, scale: f32, amount: f32, seed: u32, fp: f32) -> f32 {
    let w = lod(scale, fp);
    if w == 0.0 {
        1.0
    } else {
        1.0 + amount * w * (value_noise([p.x / scale, p.y / scale, p.z / scale], seed) - 0.5)
    }
}

/// Square tiles of `size` metres: each a shade of warm grey, dark grout between.
pub(crate) fn tiles(q: &PlanePoint, size: f32, seed: u32, fp: f32) -> [f32; 3] {
    let h = hash(floor_i(q.a / size), floor_i(q.b / size), q.layer, seed);
    let tone = 0.25 + 0.35 * unit(h);
    let warm = (unit(h.rotate_left(11)) - 0.5) * 0.25;
    let base = [tone * (1.0 + warm), tone, tone * (1.0 - warm)];
    let p = noise_point(q);
    let g = grain(&p, 0.05, 0.5, seed ^ 3, fp) * grain(&p, 0.012, 0.3, seed ^ 4, fp);
    let d = to_grid(q.a / size).abs().min(to_grid(q.b / size).abs());
    let grout = line(d, 0.03, size, fp);
    mix(base.map(|v| v * g), [0.04, 0.04, 0.045], grout)
}

/// Wooden planks `width` metres wide running along the surface's first axis, with staggered
/// butt joints, per-plank tone and stretched grain.
pub(crate) fn planks(q: &PlanePoint, width: f32, seed: u32, fp: f32) -> [f32; 3] {
    let across = q.b / width;
    let row = floor_i(across);
    let len = 1.4;
    let shift = unit(hash(row, 0, q.layer, seed)) * len;
    let along = (q.a + shift) / len;
    let h = hash(row, floor_i(along), q.layer, seed);
    let tone = 0.22 + 0.25 * unit(h);
    let streak = lod(0.004, fp) * (value_noise([q.a * 8.0, across * 40.0, unit(h) * 50.0], seed ^ 9) - 0.5)
        + 0.5 * lod(0.05, fp) * (value_noise([q.a * 1.5, across * 6.0, 0.0], seed ^ 10) - 0.5);
    let wood = [tone * 1.25, tone * 0.85, tone * 0.5].map(|v| v * (1.0 + 0.6 * streak));
    let seam = line(to_grid(across).abs(), 0.02, width, fp).max(line(to_grid(along).abs(), 0.002, len, fp));
    mix(wood, [0.03, 0.02, 0.015], seam)
}

/// A colour of a fixed bright palette picked by `h`.
fn palette(h: u32) -> [f32; 3] {
    const COLOURS: [[f32; 3]; 8] = [
        [0.7, 0.08, 0.06],
        [0.05, 0.25, 0.65],
        [0.8, 0.6, 0.05],
        [0.06, 0.45, 0.15],
        [0.85, 0.85, 0.8],
        [0.04, 0.04, 0.05],
        [0.55, 0.15, 0.5],
        [0.9, 0.35, 0.05],
    ];
    COLOURS[(h % COLOURS.len() as u32) as usize]
}

/// Painted wall with posters: matt paint with soft blotches and, in a 1.3 m × 1.1 m grid between
/// 0.9 m and 2.9 m height, framed posters (stripes, discs or blocks in palette colours).
pub(crate) fn posters(q: &PlanePoint, seed: u32, fp: f32) -> [f32; 3] {
    let p = noise_point(q);
    let paint =
        [0.55, 0.52, 0.46].map(|v| v * grain(&p, 0.6, 0.25, seed, fp) * grain(&p, 0.08, 0.12, seed ^ 1, fp));
    if !(0.9..2.9).contains(&q.b) {
        return paint;
    }
    let (cw, ch) = (1.3, 1.1);
    let (ci, cj) = (floor_i(q.a / cw), floor_i((q.b - 0.9) / ch));
    let h = hash(ci, cj, q.layer, seed);
    if unit(h) < 0.3 {
        return paint;
    }
    let (u, v) = (q.a / cw - ci as f32, (q.b - 0.9) / ch - cj as f32);
    let margin = 0.12 + 0.1 * unit(h.rotate_left(5));
    if u < margin || u > 1.0 - margin || !(0.1..=0.9).contains(&v) {
        return paint;
    }
    let (a, b) = (palette(h >> 3), palette((h >> 7).wrapping_add(1 + (h >> 11) % 7)));
    // Poster-local coordinates in metres.
    let (x, y) = (u * cw, v * ch);
    let t = match (h >> 13) % 3 {
        0 => {
            let period = 0.06 + 0.08 * unit(h.rotate_left(17));
            let w = lod(period, fp);
            w * smoothstep(-0.1, 0.1, ((x + y * 0.5) / period * std::f32::consts::TAU).sin())
                + (1.0 - w) * 0.5
        }
        1 => {
            let r = 0.18 * cw;
            let (dx, dy) = (x - 0.5 * cw, y - 0.5 * ch);
            let rings = (dx * dx + dy * dy).sqrt() / r;
            let w = lod(r * 0.3, fp);
            w * smoothstep(0.45, 0.55, (rings * 2.0).fract()) * f32::from(rings < 2.0) + (1.0 - w) * 0.4
        }
        _ => {
            let size = 0.08 + 0.1 * unit(h.rotate_left(23));
            let k = hash(floor_i(x / size), floor_i(y / size), 7, h);
            let w = lod(size, fp);
            w * f32::from(unit(k) < 0.45) + (1.0 - w) * 0.45
        }
    };
    mix(a, b, t)
}

/// Book shelves: dark boards every 0.4 m of height (the surface's second axis) and books of
/// 1–3 cm spines along its first axis, each of its own colour and height.
pub(crate) fn books(q: &PlanePoint, seed: u32, fp: f32) -> [f32; 3] {
    let board = 0.4;
    let row = floor_i(q.b / board);
    let in_row = q.b / board - row as f32;
    let wood = [0.16, 0.09, 0.05];
    if in_row < 0.08 {
        return wood;
    }
    // Variable-width spines: a fixed 4 cm lattice, each cell split by a hashed fraction.
    let s = q.a / 0.04;
    let k = floor_i(s);
    let h = hash(k, row, q.layer, seed);
    let split = 0.3 + 0.4 * unit(h);
    let part = u32::from(s - k as f32 > split);
    let hb = hash(k, row, q.layer * 4 + part as i32 + 1, seed);
    let top = 0.6 + 0.35 * unit(hb.rotate_left(9));
    if in_row > top {
        return [0.02, 0.015, 0.01];
    }
    let colour = palette(hb).map(|c| c * (0.5 + 0.5 * unit(hb.rotate_left(3))));
    // Title band across the spine.
    let band = lod(0.02, fp) * f32::from((in_row - 0.55 * top).abs() < 0.04);
    mix(colour, [0.8, 0.75, 0.5], band * 0.8)
}

/// A checked cloth: two colours crossed in stripes of `size` metres, a fine weave.
pub(crate) fn cloth(q: &PlanePoint, size: f32, seed: u32, fp: f32) -> [f32; 3] {
    let w = lod(size * 0.5, fp);
    let sx = smoothstep(-0.05, 0.05, (q.a / size * std::f32::consts::PI).sin());
    let sy = smoothstep(-0.05, 0.05, (q.b / size * std::f32::consts::PI).sin());
    let fine = lod(size * 0.25, fp)
        * f32::from(to_grid(q.a / size * 4.0).abs() < 0.12 || to_grid(q.b / size * 4.0).abs() < 0.12);
    let p = noise_point(q);
    let a = palette(hash(0, 0, 0, seed) % 4 * 2 + 1);
    let light = [0.85, 0.83, 0.78];
    let mixed = w * (0.5 * sx + 0.5 * sy) + (1.0 - w) * 0.5;
    let base = mix(light, a, mixed);
    let woven = grain(&p, 0.003, 0.3, seed, fp);
    mix(base, [0.1, 0.1, 0.1], 0.35 * fine).map(|v| v * woven)
}

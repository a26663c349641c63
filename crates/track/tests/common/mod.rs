//! Analytic test scenes: a smooth random texture whose warps have exactly known motion.

#![allow(dead_code)]

use markerless_image::{GrayF32Image, Image};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A sum of random plane waves around grey 128: wavelengths log-uniform in 10–160 px with
/// amplitude growing with wavelength (a roughly natural-image spectrum), clamped to 0–255.
pub struct Texture {
    waves: Vec<[f32; 4]>, // [kx, ky, phase, amplitude]
}

impl Texture {
    /// A texture drawn from `seed`.
    pub fn new(seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let waves = (0..40)
            .map(|_| {
                let wavelength: f32 = (rng.gen_range(10f32.ln()..160f32.ln())).exp();
                let angle: f32 = rng.gen_range(0.0..std::f32::consts::TAU);
                let k = std::f32::consts::TAU / wavelength;
                [
                    k * angle.cos(),
                    k * angle.sin(),
                    rng.gen_range(0.0..std::f32::consts::TAU),
                    rng.gen_range(0.5..1.5) * wavelength.sqrt() * 3.0,
                ]
            })
            .collect();
        Self { waves }
    }

    /// Intensity at texture coordinates `(u, v)`.
    pub fn at(&self, u: f32, v: f32) -> f32 {
        let s: f32 = self.waves.iter().map(|w| w[3] * (w[0] * u + w[1] * v + w[2]).sin()).sum();
        (128.0 + s * 0.45).clamp(0.0, 255.0)
    }
}

/// A 2-D affine motion `p ↦ A p + t` (pixels).
#[derive(Clone, Copy, Debug)]
pub struct Affine {
    pub a: [[f32; 2]; 2],
    pub t: [f32; 2],
}

impl Affine {
    pub fn translation(tx: f32, ty: f32) -> Self {
        Self { a: [[1.0, 0.0], [0.0, 1.0]], t: [tx, ty] }
    }

    /// Rotation by `angle` radians and scale `s` about `centre`, then translation `t`.
    pub fn similarity(angle: f32, s: f32, centre: [f32; 2], t: [f32; 2]) -> Self {
        let (c, sn) = (s * angle.cos(), s * angle.sin());
        let a = [[c, -sn], [sn, c]];
        let t = [
            centre[0] - a[0][0] * centre[0] - a[0][1] * centre[1] + t[0],
            centre[1] - a[1][0] * centre[0] - a[1][1] * centre[1] + t[1],
        ];
        Self { a, t }
    }

    pub fn apply(&self, p: [f32; 2]) -> [f32; 2] {
        [
            self.a[0][0] * p[0] + self.a[0][1] * p[1] + self.t[0],
            self.a[1][0] * p[0] + self.a[1][1] * p[1] + self.t[1],
        ]
    }

    pub fn inverse_apply(&self, q: [f32; 2]) -> [f32; 2] {
        let [[a, b], [c, d]] = self.a;
        let det = a * d - b * c;
        let (x, y) = (q[0] - self.t[0], q[1] - self.t[1]);
        [(d * x - b * y) / det, (-c * x + a * y) / det]
    }
}

/// The texture seen after moving by `motion`: pixel `q` shows texture point `motion⁻¹(q)`.
pub fn render(tex: &Texture, w: usize, h: usize, motion: &Affine) -> GrayF32Image {
    Image::from_fn(w, h, |x, y| {
        let p = motion.inverse_apply([x as f32, y as f32]);
        tex.at(p[0], p[1])
    })
}

/// Euclidean distance, pixels.
pub fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

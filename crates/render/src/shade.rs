//! Lighting: Lambert sun plus hemispherical ambient, sky gradient, haze, sRGB encoding.

use std::sync::{Arc, OnceLock};

use nalgebra::{Point3, Vector3};

use crate::shadow::{CubeShadowMap, ShadowMap};

/// A point light (a small lamp): irradiance `intensity / d²` on a surface facing it at distance d
/// (m), shadowed by each of its shadow layers.
#[derive(Debug, Clone, PartialEq)]
pub struct PointLight {
    /// Position (world, m).
    pub position: Point3<f32>,
    /// Linear-RGB intensity: the irradiance at 1 m.
    pub intensity: [f32; 3],
    /// Shadow layers, each an omnidirectional map of some of the scene's objects (e.g. static
    /// room, a moving figure, a virtual object); light passes only where every layer lets it.
    /// Renders report per pixel which layers darkened it.
    pub shadows: Vec<Arc<CubeShadowMap>>,
}

/// Outdoor lighting and sky, all colours linear RGB.
#[derive(Debug, Clone, PartialEq)]
pub struct Lighting {
    /// Unit vector from the scene towards the sun (world frame).
    pub sun_direction: Vector3<f32>,
    /// Irradiance of the sun on a surface facing it (multiplies albedo).
    pub sun: [f32; 3],
    /// Ambient light on a surface facing straight up (sky dome).
    pub ambient_up: [f32; 3],
    /// Ambient light on a surface facing straight down (ground bounce).
    pub ambient_down: [f32; 3],
    /// Sky colour straight up.
    pub sky_zenith: [f32; 3],
    /// Sky colour at and below the horizon; also the haze colour.
    pub sky_horizon: [f32; 3],
    /// Distance (m) over which haze covers 63 % of a surface's colour.
    pub haze_distance: f32,
    /// Sun shadows, when built for the scene (see [`ShadowMap::sun`]); `None`: nothing casts
    /// shadows.
    pub sun_shadow: Option<ShadowMap>,
    /// Point lights with their shadows (none outdoors).
    pub point_lights: Vec<PointLight>,
}

impl Default for Lighting {
    /// A sunny afternoon: sun 40° high, soft blue sky.
    fn default() -> Self {
        let (el, az) = (40f32.to_radians(), 35f32.to_radians());
        Self {
            sun_direction: Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()),
            sun: [1.45, 1.38, 1.25],
            ambient_up: [0.42, 0.46, 0.55],
            ambient_down: [0.2, 0.19, 0.17],
            sky_zenith: [0.18, 0.32, 0.7],
            sky_horizon: [0.62, 0.7, 0.8],
            haze_distance: 600.0,
            sun_shadow: None,
            point_lights: Vec::new(),
        }
    }
}

impl Lighting {
    /// Reflected linear radiance of a Lambert surface with `albedo` and unit `normal` (world),
    /// `sun_visible` (0–1) being the fraction of the sun not shadowed.
    #[inline]
    pub(crate) fn lambert(&self, albedo: [f32; 3], normal: &Vector3<f32>, sun_visible: f32) -> [f32; 3] {
        let sun = normal.dot(&self.sun_direction).max(0.0) * sun_visible;
        let up = 0.5 + 0.5 * normal.z;
        std::array::from_fn(|c| {
            albedo[c] * (self.sun[c] * sun + self.ambient_up[c] * up + self.ambient_down[c] * (1.0 - up))
        })
    }

    /// An indoor lighting with no sun or sky: uniform `ambient` irradiance from every direction
    /// plus `lights`.
    pub fn indoor(ambient: [f32; 3], lights: Vec<PointLight>) -> Self {
        Self {
            sun: [0.0; 3],
            ambient_up: ambient,
            ambient_down: ambient,
            sky_zenith: [0.0; 3],
            sky_horizon: [0.0; 3],
            haze_distance: f32::INFINITY,
            sun_shadow: None,
            point_lights: lights,
            ..Self::default()
        }
    }

    /// Linear irradiance of the point lights on world point `p` with unit `normal`, and the bit
    /// set of shadow layers (bit k = layer k of some light) that took light away from it.
    #[inline]
    pub(crate) fn point_irradiance(&self, p: &Point3<f32>, normal: &Vector3<f32>) -> ([f32; 3], u32) {
        let mut e = [0f32; 3];
        let mut darkened = 0u32;
        for light in &self.point_lights {
            let to_light = light.position - p;
            let d2 = to_light.norm_squared().max(1e-6);
            let cos = normal.dot(&to_light) / d2.sqrt();
            if cos <= 0.0 {
                continue;
            }
            let (mut visible, mut blocked, mut any_dark) = (1.0, 0, false);
            // Each layer's share of the light, kept for the darkening bits below.
            let mut shares = [1.0f32; MAX_LAYERS];
            for (k, layer) in light.shadows.iter().enumerate() {
                let v = layer.lit(p, normal);
                if k < MAX_LAYERS {
                    shares[k] = v;
                }
                any_dark |= v < 1.0;
                blocked += usize::from(v == 0.0);
                visible *= v;
            }
            if any_dark {
                // A layer counts only when the light would reach the point without it.
                for (k, layer) in light.shadows.iter().enumerate() {
                    let v = if k < MAX_LAYERS { shares[k] } else { layer.lit(p, normal) };
                    if v < 1.0 && (blocked == 0 || (blocked == 1 && v == 0.0)) {
                        darkened |= 1 << k.min(31);
                    }
                }
            }
            let w = cos * visible / d2;
            for (e, i) in e.iter_mut().zip(&light.intensity) {
                *e += i * w;
            }
        }
        (e, darkened)
    }

    /// Sky radiance along a unit world direction.
    #[inline]
    pub(crate) fn sky(&self, dir: &Vector3<f32>) -> [f32; 3] {
        let t = (dir.z / 0.6).clamp(0.0, 1.0).sqrt();
        std::array::from_fn(|c| self.sky_horizon[c] + (self.sky_zenith[c] - self.sky_horizon[c]) * t)
    }

    /// `colour` seen through `distance` metres of haze.
    #[inline]
    pub(crate) fn haze(&self, colour: [f32; 3], distance: f32) -> [f32; 3] {
        let keep = (-distance / self.haze_distance).exp();
        std::array::from_fn(|c| self.sky_horizon[c] + (colour[c] - self.sky_horizon[c]) * keep)
    }
}

/// Shadow layers per light whose shares are kept while shading (more are looked up twice).
const MAX_LAYERS: usize = 8;

/// Entries of the linear → sRGB table.
const SRGB_STEPS: usize = 4096;

/// Linear intensity in [0, 1] of an 8-bit sRGB code.
#[inline]
pub fn from_srgb8(code: u8) -> f32 {
    static TABLE: OnceLock<[f32; 256]> = OnceLock::new();
    let table = TABLE.get_or_init(|| {
        std::array::from_fn(|i| {
            let s = i as f64 / 255.0;
            (if s <= 0.04045 { s / 12.92 } else { ((s + 0.055) / 1.055).powf(2.4) }) as f32
        })
    });
    table[code as usize]
}

/// 8-bit sRGB code of a linear intensity (clamped to [0, 1]).
#[inline]
pub fn to_srgb8(linear: f32) -> u8 {
    static TABLE: OnceLock<Vec<u8>> = OnceLock::new();
    let table = TABLE.get_or_init(|| {
        (0..SRGB_STEPS)
            .map(|i| {
                let l = i as f64 / (SRGB_STEPS - 1) as f64;
                let s = if l <= 0.003_130_8 { 12.92 * l } else { 1.055 * l.powf(1.0 / 2.4) - 0.055 };
                (s * 255.0).round() as u8
            })
            .collect()
    });
    table[(linear.clamp(0.0, 1.0) * (SRGB_STEPS - 1) as f32 + 0.5) as usize]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_encoding_matches_the_standard_curve() {
        assert_eq!(to_srgb8(0.0), 0);
        assert_eq!(to_srgb8(1.0), 255);
        assert_eq!(to_srgb8(2.0), 255);
        assert_eq!(to_srgb8(0.2158), 128); // sRGB mid grey
        assert_eq!(to_srgb8(0.05), 63);
    }

    #[test]
    fn lambert_follows_the_cosine_law() {
        let l = Lighting { ambient_up: [0.0; 3], ambient_down: [0.0; 3], ..Lighting::default() };
        let facing = l.lambert([0.5; 3], &l.sun_direction, 1.0);
        let tilted_axis = l.sun_direction.cross(&Vector3::z()).normalize();
        let n = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(tilted_axis), 1.0)
            * l.sun_direction;
        let tilted = l.lambert([0.5; 3], &n, 1.0);
        assert!((tilted[0] / facing[0] - 1f32.cos()).abs() < 1e-5);
        assert_eq!(l.lambert([0.5; 3], &-l.sun_direction, 1.0), [0.0; 3]);
        assert_eq!(l.lambert([0.5; 3], &l.sun_direction, 0.0), [0.0; 3]);
    }
}

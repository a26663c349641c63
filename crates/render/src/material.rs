//! Procedural materials: linear-RGB albedo as a function of the 3D world point.
//!
//! Every octave is faded to its mean once its wavelength approaches the pixel footprint, which is
//! the texture's anti-aliasing (no mip maps exist for procedural textures).

use nalgebra::{Point3, Vector3};

use crate::indoor;
use crate::noise::{unit, value_noise, worley};

/// How a surface's albedo varies over world space.
#[derive(Debug, Clone, PartialEq)]
pub enum Material {
    /// Loose stones: cellular stones of `stone_size` metres, each with its own grey-brown tone,
    /// dark crevices filled with finer gravel (a third of the size), surface grain and patchy tone.
    Gravel {
        /// Typical stone diameter in metres.
        stone_size: f32,
        /// Decorrelates textures of different objects.
        seed: u32,
    },
    /// Bare earth with sparse grass: brown–green patches at several scales.
    Ground {
        /// Decorrelates textures.
        seed: u32,
    },
    /// Weathered concrete: mid grey with blotches and pits.
    Concrete {
        /// Decorrelates textures.
        seed: u32,
    },
    /// A measuring bar from `a` to `b` (world, m): red for `end_length` metres at each end,
    /// white between with a black tick every 0.1 m.
    Ruler {
        /// First end point (world, m).
        a: Point3<f32>,
        /// Second end point (world, m).
        b: Point3<f32>,
        /// Length of each red end in metres.
        end_length: f32,
    },
    /// One uniform linear-RGB albedo.
    Solid([f32; 3]),
    /// A light source surface: shows this linear-RGB radiance whatever the lighting (values
    /// above 1 saturate the image); it casts no shadows of the lights inside it.
    Emissive([f32; 3]),
    /// Square tiles of `size` metres with grout lines.
    Tiles {
        /// Tile side (m).
        size: f32,
        /// Brightness factor of the tiles (1: light floor tiles; lower for a dark ceiling).
        tone: f32,
        /// Decorrelates textures.
        seed: u32,
    },
    /// Wooden planks of `width` metres along world x with staggered joints.
    Planks {
        /// Plank width (m).
        width: f32,
        /// Decorrelates textures.
        seed: u32,
    },
    /// Painted wall with framed posters between 0.9 m and 2.9 m height (world z).
    Posters {
        /// Decorrelates textures.
        seed: u32,
    },
    /// Shelves of book spines, a board every 0.4 m of height (world z).
    Books {
        /// Decorrelates textures.
        seed: u32,
    },
    /// A checked cloth with stripes `size` metres wide along world x and y.
    Cloth {
        /// Stripe width (m).
        size: f32,
        /// Decorrelates textures.
        seed: u32,
    },
}

/// One value-noise octave of wavelength `scale` (m) centred on 0 (in [−0.5, 0.5]), faded by
/// [`lod`]; not evaluated when fully faded.
#[inline]
fn octave(p: &Point3<f32>, scale: f32, seed: u32, fp: f32) -> f32 {
    let w = lod(scale, fp);
    if w == 0.0 {
        0.0
    } else {
        w * (value_noise(scaled(p, 1.0 / scale), seed) - 0.5)
    }
}

/// Weight in [0, 1] of a texture octave with wavelength `scale` (m) at pixel footprint `fp` (m):
/// full contrast from three pixels per wavelength, none below one.
#[inline]
pub(crate) fn lod(scale: f32, fp: f32) -> f32 {
    let t = ((scale / fp - 1.0) / 2.0).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

#[inline]
pub(crate) fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

#[inline]
fn scaled(p: &Point3<f32>, s: f32) -> [f32; 3] {
    [p.x * s, p.y * s, p.z * s]
}

#[inline]
pub(crate) fn mix(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]
}

/// One layer of stones: (albedo, how much of the point is stone rather than crevice, the vector
/// from the stone's centre to the point in stone-size units, faded like the albedo).
fn stone_layer(p: &Point3<f32>, size: f32, seed: u32, fp: f32) -> ([f32; 3], f32, Vector3<f32>) {
    let w = lod(size, fp);
    let mean = [0.2, 0.19, 0.18];
    if w == 0.0 {
        return (mean, 1.0, Vector3::zeros());
    }
    let c = worley(scaled(p, 1.0 / size), seed);
    // Each stone: a grey level and a slight warm/cool cast from its cell hash.
    let tone = 0.16 + 0.22 * unit(c.id);
    let cast = (unit(c.id.rotate_left(13)) - 0.5) * 0.12;
    // Rounded look: brighter towards the stone centre.
    let dome = 1.0 - 0.45 * (c.f1 * c.f1).min(1.0);
    let stone = [tone * (1.0 + cast) * dome, tone * dome, tone * (1.0 - cast) * dome];
    let solid = smoothstep(0.02, 0.18, c.f2 - c.f1);
    let from_centre = -Vector3::from(c.to_nearest) * w;
    (mix(mean, stone, w), 1.0 - w * (1.0 - solid), from_centre)
}

impl Material {
    /// Linear-RGB albedo in [0, 1] at world point `p` (m), for a pixel footprint of `footprint`
    /// metres (octaves smaller than a few pixels are faded out).
    pub fn albedo(&self, p: &Point3<f32>, footprint: f32) -> [f32; 3] {
        self.surface(p, &Vector3::z(), footprint).0
    }

    /// Albedo (as [`Material::albedo`]) and shading normal at world point `p` on a surface with
    /// unit geometric `normal` (world): gravel tilts it over each rounded stone, so stones have a
    /// lit and a shaded side; other materials keep it. Indoor patterns (tiles, planks, posters,
    /// books, cloth) are laid out in the two world axes most parallel to the surface.
    pub fn surface(
        &self,
        p: &Point3<f32>,
        normal: &Vector3<f32>,
        footprint: f32,
    ) -> ([f32; 3], Vector3<f32>) {
        let fp = footprint.max(1e-5);
        let mut shading_normal = *normal;
        let albedo = match *self {
            Material::Gravel { stone_size, seed } => {
                let (big, solid, from_centre) = stone_layer(p, stone_size, seed, fp);
                let tangential = from_centre - normal * from_centre.dot(normal);
                shading_normal = (normal + tangential * (1.1 * solid)).normalize();
                // Finer gravel shows only in the crevices between big stones.
                let crevice = if solid < 1.0 {
                    let (small, small_solid, _) = stone_layer(p, stone_size / 3.0, seed ^ 0x5bd1, fp);
                    mix([0.03, 0.028, 0.025], small, 0.4 + 0.6 * small_solid)
                } else {
                    big
                };
                // Grain on the stones and patchy tone over the pile (visible from afar).
                let g = (1.0 + 0.3 * octave(p, 0.006, seed, fp))
                    * (1.0 + 0.5 * octave(p, 0.35, seed ^ 0x77, fp) + 0.35 * octave(p, 1.2, seed ^ 0x78, fp));
                mix(crevice, big, solid).map(|v| v * g)
            }
            Material::Ground { seed } => {
                let octave = |s: f32, k: u32| octave(p, s, seed.wrapping_add(k), fp);
                let patch = 0.5 + octave(1.7, 0) + 0.6 * octave(0.45, 1);
                let grass = smoothstep(0.45, 0.65, patch);
                let dirt = 1.0 + 0.9 * octave(0.12, 2) + 0.7 * octave(0.035, 3) + 0.5 * octave(0.011, 4);
                mix([0.2, 0.14, 0.08], [0.1, 0.16, 0.05], grass).map(|v| v * dirt)
            }
            Material::Concrete { seed } => {
                let octave = |s: f32, k: u32| octave(p, s, seed.wrapping_add(k), fp);
                let wp = lod(0.01, fp);
                let pits = if wp > 0.0 {
                    wp * smoothstep(0.12, 0.04, worley(scaled(p, 1.0 / 0.01), seed).f1)
                } else {
                    0.0
                };
                let v = 0.24
                    * (1.0 + 0.6 * octave(0.3, 0) + 0.5 * octave(0.06, 1) + 0.4 * octave(0.015, 2))
                    * (1.0 - 0.5 * pits);
                [v, v * 0.98, v * 0.95]
            }
            Material::Ruler { a, b, end_length } => {
                let axis: Vector3<f32> = b - a;
                let len = axis.norm();
                let s = (p - a).dot(&axis) / len.max(1e-9);
                if s < end_length || s > len - end_length {
                    [0.6, 0.02, 0.02]
                } else {
                    let tick = ((s * 10.0).fract() - 0.5).abs() < 0.05;
                    let w = lod(0.01, fp);
                    let white = [0.75, 0.75, 0.7];
                    if tick {
                        mix(white, [0.02, 0.02, 0.02], w)
                    } else {
                        white
                    }
                }
            }
            Material::Solid(c) | Material::Emissive(c) => c,
            Material::Tiles { size, tone, seed } => {
                indoor::tiles(&indoor::plane_coords(p, normal), size, seed, fp).map(|v| v * tone)
            }
            Material::Planks { width, seed } => {
                indoor::planks(&indoor::plane_coords(p, normal), width, seed, fp)
            }
            Material::Posters { seed } => indoor::posters(&indoor::plane_coords(p, normal), seed, fp),
            Material::Books { seed } => indoor::books(&indoor::plane_coords(p, normal), seed, fp),
            Material::Cloth { size, seed } => indoor::cloth(&indoor::plane_coords(p, normal), size, seed, fp),
        };
        (albedo, shading_normal)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(m: &Material, fp: f32) -> (f32, f32) {
        let v: Vec<f32> = (0..4000)
            .map(|k| {
                let p = Point3::new((k % 63) as f32 * 0.0123, (k / 63) as f32 * 0.0171, 0.3);
                m.albedo(&p, fp)[1]
            })
            .collect();
        let mean = v.iter().sum::<f32>() / v.len() as f32;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / v.len() as f32;
        (mean, var.sqrt())
    }

    #[test]
    fn gravel_is_textured_up_close_and_flat_far_away() {
        let g = Material::Gravel { stone_size: 0.06, seed: 1 };
        let (near_mean, near_sd) = stats(&g, 0.002);
        let (far_mean, far_sd) = stats(&g, 1.0);
        assert!(near_sd > 0.04, "near sd {near_sd}");
        assert!(far_sd < 0.01, "far sd {far_sd}");
        assert!((near_mean - far_mean).abs() < 0.06, "{near_mean} vs {far_mean}");
    }

    #[test]
    fn indoor_materials_are_textured_near_and_stay_in_range() {
        for m in [
            Material::Tiles { size: 0.3, tone: 1.0, seed: 2 },
            Material::Planks { width: 0.15, seed: 3 },
            Material::Books { seed: 4 },
            Material::Cloth { size: 0.08, seed: 5 },
        ] {
            let (_, near_sd) = stats(&m, 0.002);
            assert!(near_sd > 0.03, "{m:?}: sd {near_sd}");
        }
        // Posters hang between 0.9 m and 2.9 m on a wall x = const.
        let wall = Material::Posters { seed: 6 };
        let v: Vec<f32> = (0..2000)
            .map(|k| {
                let p = Point3::new(4.0, (k % 50) as f32 * 0.1, 1.0 + (k / 50) as f32 * 0.04);
                wall.surface(&p, &-Vector3::x(), 0.002).0[0]
            })
            .collect();
        let mean = v.iter().sum::<f32>() / v.len() as f32;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / v.len() as f32).sqrt();
        assert!(sd > 0.05 && v.iter().all(|x| (0.0..=1.0).contains(x)), "posters sd {sd}");
    }

    #[test]
    fn ruler_ends_are_red_and_body_is_white() {
        let r = Material::Ruler { a: Point3::origin(), b: Point3::new(1.0, 0.0, 0.0), end_length: 0.1 };
        for x in [0.01, 0.05, 0.95, 0.99] {
            let c = r.albedo(&Point3::new(x, 0.0, 0.0), 0.001);
            assert!(c[0] > 0.5 && c[1] < 0.1, "{x}: {c:?}");
        }
        let c = r.albedo(&Point3::new(0.33, 0.01, 0.0), 0.001);
        assert!(c.iter().all(|&v| v > 0.6), "{c:?}");
    }
}

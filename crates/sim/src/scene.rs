//! The site around the pile: ground, ruler, distractor objects, and the render scene.

use std::f64::consts::{PI, TAU};

use markerless_render::{Lighting, Material, Mesh, Object, Scene, ShadowMap};
use nalgebra::{Point3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::pile::Pile;

/// Ruler length between its end points (m).
pub const RULER_LENGTH: f64 = 1.0;
/// Ruler cross-section: width and height (m).
const RULER_SECTION: [f64; 2] = [0.06, 0.03];
/// Length of each red end (m).
const RULER_RED: f64 = 0.1;
/// Half side of the ground square (m).
const GROUND_HALF: f32 = 150.0;

/// The 1 m ruler lying on the ground.
#[derive(Debug, Clone, PartialEq)]
pub struct Ruler {
    /// End points on the top face's centre line (world, m), `RULER_LENGTH` apart.
    pub ends: [Point3<f64>; 2],
}

impl Ruler {
    /// The ruler's box and its material.
    fn object(&self) -> Object {
        let [a, b] = self.ends;
        let mid = Point3::from((a.coords + b.coords) / 2.0);
        let axis = b - a;
        let base = Point3::new(mid.x as f32, mid.y as f32, 0.0);
        let size = Vector3::new(RULER_LENGTH as f32, RULER_SECTION[0] as f32, RULER_SECTION[1] as f32);
        Object {
            mesh: Mesh::cuboid(base, size, axis.y.atan2(axis.x) as f32),
            material: Material::Ruler { a: a.cast(), b: b.cast(), end_length: RULER_RED as f32 },
        }
    }
}

/// Everything placed in the world: the pile, the ruler and the distractors.
#[derive(Debug, Clone)]
pub struct Site {
    /// The stockpile.
    pub pile: Pile,
    /// The scale reference.
    pub ruler: Ruler,
    /// Grey concrete blocks and drums around the pile.
    pub distractors: Vec<Object>,
}

impl Site {
    /// Places the ruler and 3–5 distractors around `pile` for a walk of radius `walk_radius` (m),
    /// keeping the walking path and the ruler's line of sight from the path clear.
    pub fn random(rng: &mut ChaCha8Rng, pile: Pile, walk_radius: f64) -> Self {
        let [cx, cy] = pile.centroid();
        let r_pile = pile.radius();
        // Ruler: tangential, between the pile toe and the path, about 3.3 m inside the path so it
        // comes into view in full when the walker passes.
        let ruler_angle = rng.gen_range(0.0..TAU);
        let d = (r_pile + 0.3).max(0.9 * walk_radius - 3.3);
        let centre = Vector3::new(cx + d * ruler_angle.cos(), cy + d * ruler_angle.sin(), RULER_SECTION[1]);
        let tangent = Vector3::new(-ruler_angle.sin(), ruler_angle.cos(), 0.0) * (RULER_LENGTH / 2.0);
        let ruler = Ruler { ends: [Point3::from(centre - tangent), Point3::from(centre + tangent)] };
        // Distractors: away from the ruler's bearing, either inside the path (if there is room)
        // or outside it.
        let count = rng.gen_range(3..=5);
        let mut distractors = Vec::with_capacity(count);
        let mut angles: Vec<f64> = vec![ruler_angle];
        for _attempt in 0..200 {
            if distractors.len() == count {
                break;
            }
            let a = rng.gen_range(0.0..TAU);
            let clear = angles.iter().all(|&b| ((a - b + PI).rem_euclid(TAU) - PI).abs() > 0.7);
            if !clear {
                continue;
            }
            angles.push(a);
            let size = rng.gen_range(0.35..0.7);
            let (inner_lo, inner_hi) = (r_pile + 0.4 + 1.5 * size, walk_radius * 0.88 - 0.8 - 1.5 * size);
            let dist = if inner_hi > inner_lo && rng.gen_bool(0.5) {
                rng.gen_range(inner_lo..inner_hi)
            } else {
                walk_radius * 1.12 + 1.0 + 1.5 * size + rng.gen_range(0.0..4.0)
            };
            let base = Point3::new((cx + dist * a.cos()) as f32, (cy + dist * a.sin()) as f32, 0.0);
            let mesh = if rng.gen_bool(0.6) {
                let dims = Vector3::new(size * 2.0, size * rng.gen_range(1.0..2.0), rng.gen_range(0.3..0.9));
                Mesh::cuboid(base, dims.cast(), rng.gen_range(0.0..PI) as f32)
            } else {
                Mesh::cylinder(base, (size * 0.6) as f32, rng.gen_range(0.5..1.0), 32)
            };
            distractors.push(Object { mesh, material: Material::Concrete { seed: rng.gen() } });
        }
        Self { pile, ruler, distractors }
    }

    /// The render scene: ground, pile, ruler, distractors, default sunlight with shadows whose
    /// map texels are about `texel` metres (clamped to 256–2048 texels a side).
    pub fn scene(&self, seed: u32, texel: f64) -> Scene {
        let mut objects = vec![
            Object {
                mesh: Mesh::ground_grid(0.0, 0.0, GROUND_HALF, 0.0, 30),
                material: Material::Ground { seed: seed.wrapping_add(1) },
            },
            Object {
                mesh: self.pile.surface_mesh().clone(),
                material: Material::Gravel { stone_size: 0.06, seed: seed.wrapping_add(2) },
            },
            self.ruler.object(),
        ];
        objects.extend(self.distractors.iter().cloned());
        let mut lighting = Lighting::default();
        // The shadow map covers every object standing on the ground.
        let [cx, cy] = self.pile.centroid();
        let centre = Point3::new(cx, cy, 0.0);
        let reach = objects[1..]
            .iter()
            .flat_map(|o| o.mesh.positions())
            .map(|p| (p.cast::<f64>() - centre).norm())
            .fold(0.0, f64::max)
            + 0.5;
        let resolution = ((2.0 * reach / texel) as usize).clamp(256, 2048);
        let sun = lighting.sun_direction.cast::<f64>();
        lighting.sun_shadow = Some(ShadowMap::sun(&objects, &sun, &centre, reach, resolution));
        Scene { objects, lighting }
    }
}

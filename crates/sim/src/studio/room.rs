//! The studio: a textured 8 × 6 × 3.5 m room, a table with a checked cloth in the middle,
//! book shelves and furniture along the walls, and 3–5 small lamps below the ceiling.

use markerless_render::{Material, Mesh, Object};
use nalgebra::{Point3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Room size along world x, y and z (m); the floor is z = 0, the room centred on x = y = 0.
pub const ROOM: [f64; 3] = [8.0, 6.0, 3.5];
/// Table top size along x and y (m).
pub const TABLE_SIZE: [f64; 2] = [1.6, 0.9];
/// Height of the table top's upper surface (m).
pub const TABLE_HEIGHT: f64 = 0.75;
/// Index in [`Room::objects`] of the table's top surface.
pub const TABLE_TOP_OBJECT: usize = 6;
/// Thickness of the table top (m).
const TABLE_TOP: f64 = 0.03;

/// One lamp: an emissive sphere with a point light at its centre.
#[derive(Debug, Clone, PartialEq)]
pub struct Lamp {
    /// Centre (world, m).
    pub centre: Point3<f64>,
    /// Sphere radius (m).
    pub radius: f64,
}

/// Lamp bulb radiance (linear): far above 1, so even a bulb covering a quarter of a pixel
/// saturates it.
pub const BULB_RADIANCE: [f32; 3] = [60.0, 58.0, 52.0];
/// Point-light intensity of each lamp (irradiance at 1 m, linear).
pub const LAMP_INTENSITY: [f32; 3] = [1.6, 1.55, 1.4];
/// Uniform ambient irradiance (linear).
pub const AMBIENT: [f32; 3] = [0.22, 0.22, 0.24];

/// The studio's fixed geometry and its seeded dressing.
#[derive(Debug, Clone)]
pub struct Room {
    /// The lamps.
    pub lamps: Vec<Lamp>,
    /// Walls, floor, ceiling, table and furniture: everything static that casts shadows.
    pub objects: Vec<Object>,
}

impl Room {
    /// Draws lamp positions and texture seeds.
    pub fn random(rng: &mut ChaCha8Rng) -> Self {
        let count = rng.gen_range(3..=5);
        let mut lamps: Vec<Lamp> = Vec::with_capacity(count);
        // Well-spread lamps: a 5.6 × 4 m area holds five 1.5 m apart with room to spare.
        while lamps.len() < count {
            let centre =
                Point3::new(rng.gen_range(-2.8..2.8), rng.gen_range(-2.0..2.0), rng.gen_range(2.35..2.8));
            let radius = rng.gen_range(0.03..0.045);
            if lamps.iter().all(|l| (l.centre - centre).xy().norm() > 1.5) {
                lamps.push(Lamp { centre, radius });
            }
        }
        let mut seed = || rng.gen::<u32>();
        let [lx, ly, lz] = ROOM.map(|v| v as f32);
        let (hx, hy) = (lx / 2.0, ly / 2.0);
        let wall = |corner: [f32; 3], u: [f32; 3], v: [f32; 3], material: Material| Object {
            mesh: Mesh::plane_grid(Point3::from(corner), Vector3::from(u), Vector3::from(v), 8, 4),
            material,
        };
        let mut objects = vec![
            wall(
                [-hx, -hy, 0.0],
                [lx, 0.0, 0.0],
                [0.0, ly, 0.0],
                Material::Tiles { size: 0.4, tone: 1.0, seed: seed() },
            ),
            wall(
                [-hx, -hy, lz],
                [0.0, ly, 0.0],
                [lx, 0.0, 0.0],
                Material::Tiles { size: 0.6, tone: 0.3, seed: seed() },
            ),
            wall([-hx, -hy, 0.0], [0.0, ly, 0.0], [0.0, 0.0, lz], Material::Posters { seed: seed() }),
            wall([hx, -hy, 0.0], [0.0, 0.0, lz], [0.0, ly, 0.0], Material::Posters { seed: seed() }),
            wall([-hx, -hy, 0.0], [0.0, 0.0, lz], [lx, 0.0, 0.0], Material::Posters { seed: seed() }),
            wall([-hx, hy, 0.0], [lx, 0.0, 0.0], [0.0, 0.0, lz], Material::Posters { seed: seed() }),
        ];
        // Table: the top surface (its own object, index TABLE_TOP_OBJECT), the slab under it
        // and four legs, all with the cloth over the top.
        let [tx, ty] = TABLE_SIZE.map(|v| v as f32);
        let cloth = Material::Cloth { size: 0.08, seed: seed() };
        objects.push(Object {
            mesh: Mesh::plane_grid(
                Point3::new(-tx / 2.0, -ty / 2.0, TABLE_HEIGHT as f32),
                Vector3::new(tx, 0.0, 0.0),
                Vector3::new(0.0, ty, 0.0),
                4,
                2,
            ),
            material: cloth.clone(),
        });
        objects.push(Object {
            mesh: Mesh::cuboid(
                Point3::new(0.0, 0.0, (TABLE_HEIGHT - TABLE_TOP) as f32),
                Vector3::new(tx, ty, TABLE_TOP as f32 - 0.001),
                0.0,
            ),
            material: cloth,
        });
        let mut legs = Mesh::new(Vec::new(), Vec::new(), Vec::new()).expect("an empty mesh is valid");
        for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
            let at = Point3::new(sx * (tx / 2.0 - 0.06), sy * (ty / 2.0 - 0.06), 0.0);
            legs.append(&Mesh::cuboid(at, Vector3::new(0.05, 0.05, (TABLE_HEIGHT - TABLE_TOP) as f32), 0.0));
        }
        objects.push(Object { mesh: legs, material: Material::Planks { width: 0.05, seed: seed() } });
        // Furniture against the walls, clear of the camera paths (|x| < 3, |y| < 2.2).
        let against = |x: f32, y: f32, size: [f32; 3], material: Material| Object {
            mesh: Mesh::cuboid(Point3::new(x, y, 0.0), Vector3::from(size), 0.0),
            material,
        };
        objects.push(against(-2.0, hy - 0.2, [1.8, 0.38, 2.0], Material::Books { seed: seed() }));
        objects.push(against(1.4, hy - 0.2, [1.2, 0.38, 1.6], Material::Books { seed: seed() }));
        objects.push(against(-hx + 0.2, -0.8, [0.38, 1.4, 2.0], Material::Books { seed: seed() }));
        objects.push(against(
            hx - 0.3,
            0.6,
            [0.55, 1.6, 0.85],
            Material::Planks { width: 0.12, seed: seed() },
        ));
        objects.push(against(
            2.2,
            -hy + 0.45,
            [1.8, 0.8, 0.45],
            Material::Cloth { size: 0.25, seed: seed() },
        ));
        objects.push(against(
            -2.6,
            -hy + 0.3,
            [0.6, 0.6, 1.1],
            Material::Planks { width: 0.1, seed: seed() },
        ));
        Self { lamps, objects }
    }

    /// The lamps' bulbs as render objects (emissive; they cast no shadows).
    pub fn bulbs(&self) -> Vec<Object> {
        self.lamps
            .iter()
            .map(|l| Object {
                mesh: Mesh::sphere(l.centre.cast(), l.radius as f32, 8),
                material: Material::Emissive(BULB_RADIANCE),
            })
            .collect()
    }

    /// Table-top corners (world, m) counter-clockwise seen from above, on z = TABLE_HEIGHT.
    pub fn table_polygon() -> [Point3<f64>; 4] {
        let [hx, hy] = TABLE_SIZE.map(|v| v / 2.0);
        [(hx, -hy), (hx, hy), (-hx, hy), (-hx, -hy)].map(|(x, y)| Point3::new(x, y, TABLE_HEIGHT))
    }
}

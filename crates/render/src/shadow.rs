//! Shadow maps: the depth pass run from a light, then a depth comparison per shaded point.
//!
//! A light is a pinhole view (`light_from_world`, x right, y down, z away from the light); a point
//! light uses it directly and the sun uses a distant, narrow one (nearly orthographic). The map
//! is built once for a static scene and looked up with 2×2 percentage-closer filtering.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rayon::prelude::*;

use crate::mesh::Mesh;
use crate::projection::Pinhole;
use crate::raster::{Raster, BAND, NONE};
use crate::render::Object;

/// Depth of the nearest surface per texel as seen from a light.
#[derive(Debug, Clone, PartialEq)]
pub struct ShadowMap {
    camera: Pinhole,
    light_from_world: Isometry3<f32>,
    /// Distance along the light's axis to the nearest surface (m); infinite where empty.
    depth: Vec<f32>,
    /// Depth tolerance against self-shadowing (m).
    bias: f32,
}

impl ShadowMap {
    /// Renders the depth of `objects` seen by a light through `camera` at `light_from_world`;
    /// `bias` (m) is how far behind the stored depth a point must lie to be in shadow.
    pub fn new(objects: &[Object], camera: Pinhole, light_from_world: &Isometry3<f64>, bias: f32) -> Self {
        let meshes: Vec<&Mesh> = objects.iter().map(|o| &o.mesh).collect();
        let raster = Raster::new(&meshes, &camera, 1, light_from_world);
        let w = camera.width;
        let mut depth = vec![f32::INFINITY; w * camera.height];
        depth.par_chunks_mut(w * BAND).enumerate().for_each(|(band, rows)| {
            let mut inv = vec![0f32; w * BAND];
            let mut ids = vec![NONE; w * BAND];
            raster.rasterize_band(band, &mut inv, &mut ids);
            for (d, &i) in rows.iter_mut().zip(&inv) {
                if i > 0.0 {
                    *d = 1.0 / i;
                }
            }
        });
        Self { camera, light_from_world: light_from_world.cast::<f32>(), depth, bias }
    }

    /// A sun shadow map covering the ball of `radius` (m) around `centre` (world), with
    /// `resolution`² texels; `towards_sun` is the unit direction to the sun (world).
    pub fn sun(
        objects: &[Object],
        towards_sun: &Vector3<f64>,
        centre: &Point3<f64>,
        radius: f64,
        resolution: usize,
    ) -> Self {
        let distance = 50.0 * radius;
        let eye = centre + towards_sun.normalize() * distance;
        // Look from the eye at the centre; any "up" not parallel to the view works.
        let up = if towards_sun.z.abs() < 0.9 { Vector3::z() } else { Vector3::x() };
        let view = UnitQuaternion::face_towards(&(centre - eye), &up);
        // face_towards maps +z to the view direction with +y = up; the camera wants y down.
        let world_from_light =
            view * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
        let light_from_world =
            Isometry3::from_parts(Translation3::from(eye.coords), world_from_light).inverse();
        let half = (resolution as f64 - 1.0) / 2.0;
        let f = half * distance / radius;
        let camera = Pinhole::new(resolution.max(2), resolution.max(2), f, f, half, half)
            .expect("focal length is positive");
        let texel = (2.0 * radius / resolution as f64) as f32;
        Self::new(objects, camera, &light_from_world, 2.0 * texel)
    }

    /// Fraction in [0, 1] of light reaching world point `p` (1 = fully lit; points outside the
    /// map are lit).
    pub fn lit(&self, p: &Point3<f32>) -> f32 {
        self.lit_with_bias(p, self.bias)
    }

    /// [`ShadowMap::lit`] with an explicit depth tolerance `bias` (m): 2×2 percentage-closer
    /// filtering, each tap's depth test weighted bilinearly.
    fn lit_with_bias(&self, p: &Point3<f32>, bias: f32) -> f32 {
        self.lit_in_light_frame(&(self.light_from_world * p), bias)
    }

    /// [`ShadowMap::lit_with_bias`] of a point already in the light's frame.
    #[inline]
    fn lit_in_light_frame(&self, q: &Point3<f32>, bias: f32) -> f32 {
        if q.z <= 0.0 {
            return 1.0;
        }
        let c = &self.camera;
        let u = c.fx as f32 * q.x / q.z + c.cx as f32;
        let v = c.fy as f32 * q.y / q.z + c.cy as f32;
        let (w, h) = (c.width as f32, c.height as f32);
        if !(u >= 0.0 && v >= 0.0 && u < w - 1.0 && v < h - 1.0) {
            return 1.0;
        }
        let (x0, y0) = (u as usize, v as usize);
        let (ax, ay) = (u - x0 as f32, v - y0 as f32);
        let at = |x: usize, y: usize| if q.z - bias > self.depth[y * c.width + x] { 0.0 } else { 1.0 };
        let taps = [at(x0, y0), at(x0 + 1, y0), at(x0, y0 + 1), at(x0 + 1, y0 + 1)];
        // All taps alike: exactly lit or exactly dark, whatever the weights round to.
        if taps.iter().all(|&t| t == taps[0]) {
            return taps[0];
        }
        let top = taps[0] * (1.0 - ax) + taps[1] * ax;
        let bottom = taps[2] * (1.0 - ax) + taps[3] * ax;
        (top * (1.0 - ay) + bottom * ay).min(1.0)
    }
}

/// An omnidirectional shadow map of a point light: six 90°+ pinhole depth maps on the faces of a
/// cube around the light, aligned with the world axes.
#[derive(Debug, Clone, PartialEq)]
pub struct CubeShadowMap {
    centre: Point3<f32>,
    /// Faces in the order +x, −x, +y, −y, +z, −z.
    faces: Vec<ShadowMap>,
    /// Focal length of every face (px).
    focal: f32,
    /// A sphere (centre, radius; world, m) holding every caster: light whose path misses it is
    /// not looked up. `None`: no casters.
    bound: Option<(Point3<f32>, f32)>,
    /// Each face's rotation as a signed permutation: light-frame axis i is `sign · d[axis]` of
    /// the offset d from the centre (cheaper than rotating every looked-up point).
    axes: [[(usize, f32); 3]; 6],
}

/// Texels a face extends past its 90° square on each side, so that lookups near a cube edge
/// have all four PCF taps inside the face.
const FACE_MARGIN: f64 = 2.0;

impl CubeShadowMap {
    /// Depth of `objects` seen from a point light at `centre` (world, m), `resolution`² texels
    /// per face. Objects that should not shadow this light (the lamp's own bulb) are left out by
    /// the caller.
    pub fn new(objects: &[Object], centre: &Point3<f64>, resolution: usize) -> Self {
        let res = resolution.max(8);
        let half = (res as f64 - 1.0) / 2.0;
        let focal = half - FACE_MARGIN;
        let camera = Pinhole::new(res, res, focal, focal, half, half).expect("face intrinsics are valid");
        let faces = (0..6)
            .into_par_iter()
            .map(|k| {
                let light_from_world = Isometry3::from_parts(Translation3::identity(), face_rotation(k))
                    * Translation3::from(-centre.coords);
                ShadowMap::new(objects, camera, &light_from_world, 0.0)
            })
            .collect();
        let points = || objects.iter().flat_map(|o| o.mesh.positions());
        let (lo, hi) = points()
            .fold((Vector3::repeat(f32::INFINITY), Vector3::repeat(f32::NEG_INFINITY)), |(lo, hi), p| {
                (lo.inf(&p.coords), hi.sup(&p.coords))
            });
        let mid = Point3::from((lo + hi) / 2.0);
        let radius = points().map(|p| (p - mid).norm()).fold(0.0, f32::max);
        let bound = (lo.x <= hi.x).then_some((mid, radius * 1.01 + 1e-3));
        let axes = std::array::from_fn(|k| {
            let m = face_rotation(k).to_rotation_matrix().into_inner();
            std::array::from_fn(|i| {
                let j = (0..3)
                    .max_by(|&a, &b| m[(i, a)].abs().total_cmp(&m[(i, b)].abs()))
                    .expect("three columns");
                (j, m[(i, j)].signum() as f32)
            })
        });
        Self { centre: centre.cast(), faces, focal: focal as f32, bound, axes }
    }

    /// The light's position (world, m).
    pub fn centre(&self) -> Point3<f32> {
        self.centre
    }

    /// A sphere (centre, radius; world, m) holding every caster, `None` without casters: a
    /// point whose light path from the centre misses it is lit.
    pub fn caster_bound(&self) -> Option<(Point3<f32>, f32)> {
        self.bound
    }

    /// How far [`CubeShadowMap::lit`] moves world point `p` off its surface towards its
    /// normal before the look-up (1.5 texels at its distance), m.
    pub fn surface_offset(&self, p: &Point3<f32>) -> f32 {
        1.5 * (p - self.centre).amax().max(1e-6) / self.focal
    }

    /// Fraction in [0, 1] of this light reaching world point `p` on a surface with unit
    /// `normal` (world), 2×2 PCF. The point is pushed off the surface ([`CubeShadowMap::surface_offset`]) and compared
    /// with a depth tolerance of two texels at its distance, against self-shadowing.
    pub fn lit(&self, p: &Point3<f32>, normal: &Vector3<f32>) -> f32 {
        let offset = self.surface_offset(p);
        let texel = offset / 1.5;
        let q = p + normal * offset;
        let d = q - self.centre;
        // The light's path from the centre to q misses every caster: lit.
        let Some((c, r)) = self.bound else { return 1.0 };
        let s = ((c - self.centre).dot(&d) / d.norm_squared().max(1e-12)).clamp(0.0, 1.0);
        if (self.centre + d * s - c).norm_squared() > r * r {
            return 1.0;
        }
        let (ax, ay, az) = (d.x.abs(), d.y.abs(), d.z.abs());
        let face = if ax >= ay && ax >= az {
            usize::from(d.x < 0.0)
        } else if ay >= az {
            2 + usize::from(d.y < 0.0)
        } else {
            4 + usize::from(d.z < 0.0)
        };
        let q_face = Point3::from(self.axes[face].map(|(j, sign)| sign * d[j]));
        self.faces[face].lit_in_light_frame(&q_face, 2.0 * texel)
    }
}

/// `face_from_world` rotation of cube face `k` (+x, −x, +y, −y, +z, −z): its z axis along that
/// direction, right-handed.
pub(crate) fn face_rotation(k: usize) -> UnitQuaternion<f64> {
    let axis = k / 2;
    let sign = if k.is_multiple_of(2) { 1.0 } else { -1.0 };
    let mut z = Vector3::zeros();
    z[axis] = sign;
    let helper = if axis == 2 { Vector3::y() } else { Vector3::z() };
    let x = helper.cross(&z).normalize();
    let y = z.cross(&x);
    let rows = nalgebra::Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
    UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(rows))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Material;

    #[test]
    fn a_box_shades_the_ground_behind_it_from_the_sun() {
        let objects = vec![
            Object { mesh: Mesh::ground_grid(0.0, 0.0, 10.0, 0.0, 2), material: Material::Solid([0.2; 3]) },
            Object {
                mesh: Mesh::cuboid(Point3::origin(), Vector3::new(1.0, 1.0, 1.0), 0.0),
                material: Material::Solid([0.2; 3]),
            },
        ];
        // Sun 45° high in the +x direction: the 1 m box's shadow covers x ∈ [-1.5, -0.5] on y ∈ [-0.5, 0.5].
        let sun = Vector3::new(1.0, 0.0, 1.0).normalize();
        let map = ShadowMap::sun(&objects, &sun, &Point3::origin(), 4.0, 512);
        assert_eq!(map.lit(&Point3::new(-1.0, 0.0, 0.0)), 0.0);
        assert_eq!(map.lit(&Point3::new(-1.4, 0.3, 0.0)), 0.0);
        assert_eq!(map.lit(&Point3::new(-1.7, 0.0, 0.0)), 1.0);
        assert_eq!(map.lit(&Point3::new(-1.0, 0.7, 0.0)), 1.0);
        assert_eq!(map.lit(&Point3::new(1.0, 0.0, 0.0)), 1.0);
        // The box's own sunlit faces are not self-shadowed; its far side face is.
        assert_eq!(map.lit(&Point3::new(0.0, 0.0, 1.0)), 1.0);
        assert_eq!(map.lit(&Point3::new(0.5, 0.0, 0.5)), 1.0);
        assert_eq!(map.lit(&Point3::new(-0.5, 0.0, 0.5)), 0.0);
        // Outside the map: lit.
        assert_eq!(map.lit(&Point3::new(-30.0, 0.0, 0.0)), 1.0);
    }

    #[test]
    fn a_point_light_shades_the_floor_under_a_box_in_every_direction() {
        // A lamp 2 m above the floor, a 0.4 m cube standing 1 m to the +x side and one to the
        // −y side: the floor straight behind each cube (as seen from the lamp) is dark, the
        // floor beside it and straight under the lamp is lit, and so are the cubes' lamp-facing
        // tops (all on the map's −z face). A box hovering at lamp height 2.5 m to the +x side
        // shades a wall at x = 5 m (the +x face).
        let objects = vec![
            Object {
                mesh: Mesh::plane_grid(
                    Point3::new(5.0, -5.0, 0.0),
                    Vector3::new(0.0, 10.0, 0.0),
                    Vector3::new(0.0, 0.0, 4.0),
                    2,
                    2,
                ),
                material: Material::Solid([0.2; 3]),
            },
            Object {
                mesh: Mesh::cuboid(Point3::new(2.5, 0.0, 1.8), Vector3::new(0.4, 0.4, 0.4), 0.0),
                material: Material::Solid([0.2; 3]),
            },
            Object { mesh: Mesh::ground_grid(0.0, 0.0, 10.0, 0.0, 4), material: Material::Solid([0.2; 3]) },
            Object {
                mesh: Mesh::cuboid(Point3::new(1.0, 0.0, 0.0), Vector3::new(0.4, 0.4, 0.4), 0.0),
                material: Material::Solid([0.2; 3]),
            },
            Object {
                mesh: Mesh::cuboid(Point3::new(0.0, -1.0, 0.0), Vector3::new(0.4, 0.4, 0.4), 0.0),
                material: Material::Solid([0.2; 3]),
            },
        ];
        let lamp = Point3::new(0.0, 0.0, 2.0);
        let map = CubeShadowMap::new(&objects, &lamp, 256);
        let up = Vector3::z();
        // The ray from the lamp over the far top edge of the +x cube (1.2, 0, 0.4) meets the
        // floor at x = 1.2 · 2 / 1.6 = 1.5; behind the near edge (0.8, 0, 0.4) at x = 1.0.
        assert_eq!(map.lit(&Point3::new(1.3, 0.0, 0.0), &up), 0.0);
        assert_eq!(map.lit(&Point3::new(1.4, 0.05, 0.0), &up), 0.0);
        assert_eq!(map.lit(&Point3::new(1.6, 0.0, 0.0), &up), 1.0);
        assert_eq!(map.lit(&Point3::new(1.3, 0.5, 0.0), &up), 1.0);
        assert_eq!(map.lit(&Point3::new(0.0, -1.3, 0.0), &up), 0.0);
        assert_eq!(map.lit(&Point3::new(0.0, 0.0, 0.0), &up), 1.0);
        assert_eq!(map.lit(&Point3::new(1.0, 0.0, 0.4), &up), 1.0);
        assert_eq!(map.lit(&Point3::new(0.0, -1.0, 0.4), &up), 1.0);
        let wall = -Vector3::x();
        assert_eq!(map.lit(&Point3::new(5.0, 0.1, 2.05), &wall), 0.0);
        assert_eq!(map.lit(&Point3::new(5.0, 1.0, 2.0), &wall), 1.0);
        assert_eq!(map.centre(), lamp.cast());
    }

    #[test]
    fn cube_faces_are_rotations_looking_along_their_axes() {
        for k in 0..6 {
            let r = face_rotation(k);
            let forward = r.inverse() * Vector3::z();
            let mut expect = Vector3::zeros();
            expect[k / 2] = if k % 2 == 0 { 1.0 } else { -1.0 };
            assert!((forward - expect).norm() < 1e-12, "face {k}: {forward:?}");
        }
    }
}

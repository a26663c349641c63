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
        let q = self.light_from_world * p;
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
        let at = |x: usize, y: usize| if q.z - self.bias > self.depth[y * c.width + x] { 0.0 } else { 1.0 };
        let top = at(x0, y0) * (1.0 - ax) + at(x0 + 1, y0) * ax;
        let bottom = at(x0, y0 + 1) * (1.0 - ax) + at(x0 + 1, y0 + 1) * ax;
        top * (1.0 - ay) + bottom * ay
    }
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
}

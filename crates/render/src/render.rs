//! Scenes and the full render: depth pass per band, then one shade per visible object per pixel.

use markerless_image::RgbImage;
use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use rayon::prelude::*;

use crate::material::Material;
use crate::mesh::Mesh;
use crate::projection::Pinhole;
use crate::raster::{Raster, BAND, NEAR, NONE};
use crate::shade::{to_srgb8, Lighting};

/// A mesh with the material painted on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// Geometry in world coordinates (m).
    pub mesh: Mesh,
    /// Surface albedo.
    pub material: Material,
}

/// Everything a render needs besides the camera.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scene {
    /// The objects; pixels that see none of them show the sky.
    pub objects: Vec<Object>,
    /// Sun, ambient, sky and sun shadows.
    pub lighting: Lighting,
}

/// Samples per pixel along each axis (2 × 2 supersampled coverage).
const SAMPLES: usize = 2;

/// Per-frame constants for turning pixels into world rays.
struct RayCamera {
    cam: Pinhole,
    world_from_cam: Matrix3<f32>,
    centre: Point3<f32>,
}

impl RayCamera {
    /// World direction (camera z component 1) of the ray through pixel coordinates `(u, v)`.
    #[inline]
    fn dir(&self, u: f32, v: f32) -> Vector3<f32> {
        let d = Vector3::new(
            (u - self.cam.cx as f32) / self.cam.fx as f32,
            (v - self.cam.cy as f32) / self.cam.fy as f32,
            1.0,
        );
        self.world_from_cam * d
    }
}

/// Shades the ray through `(u, v)` against triangle `tri` of `object`: the hit point (clamped into
/// the triangle, so samples near a silhouette stay on the surface) gives position, normal and
/// footprint. Returns linear RGB and the shadow layers of point lights that darkened the point.
fn shade(scene: &Scene, rc: &RayCamera, object: usize, tri: usize, u: f32, v: f32) -> ([f32; 3], u32) {
    let obj = &scene.objects[object];
    if let Material::Emissive(radiance) = obj.material {
        return (radiance, 0);
    }
    let [i0, i1, i2] = obj.mesh.triangles()[tri].map(|i| i as usize);
    let (pos, nrm) = (obj.mesh.positions(), obj.mesh.normals());
    let d = rc.dir(u, v);
    // Möller–Trumbore intersection, barycentrics (b1, b2).
    let (e1, e2) = (pos[i1] - pos[i0], pos[i2] - pos[i0]);
    let pv = d.cross(&e2);
    let det = e1.dot(&pv);
    let (mut b1, mut b2, mut z) = (1.0 / 3.0, 1.0 / 3.0, 0.0);
    if det.abs() > 1e-12 {
        let inv = 1.0 / det;
        let tv = rc.centre - pos[i0];
        let qv = tv.cross(&e1);
        (b1, b2, z) = (tv.dot(&pv) * inv, d.dot(&qv) * inv, e2.dot(&qv) * inv);
    }
    b1 = b1.max(0.0);
    b2 = b2.max(0.0);
    let s = b1 + b2;
    if s > 1.0 {
        (b1, b2) = (b1 / s, b2 / s);
    }
    let b0 = 1.0 - b1 - b2;
    let p = pos[i0] + e1 * b1 + e2 * b2;
    let mut n = (nrm[i0] * b0 + nrm[i1] * b1 + nrm[i2] * b2).normalize();
    let ray_len = d.norm();
    let cos = n.dot(&d) / ray_len;
    if cos > 0.0 {
        n = -n;
    }
    // Metres per pixel on the surface, widened at grazing angles.
    let z = z.max(NEAR as f32);
    let footprint = z / rc.cam.fx as f32 / cos.abs().max(0.5);
    let (albedo, shading_normal) = obj.material.surface(&p, &n, footprint);
    let sun_visible = match &scene.lighting.sun_shadow {
        Some(map) if n.dot(&scene.lighting.sun_direction) > 0.0 => map.lit(&p),
        _ => 1.0,
    };
    let mut colour = scene.lighting.lambert(albedo, &shading_normal, sun_visible);
    let mut darkened = 0;
    if !scene.lighting.point_lights.is_empty() {
        let (e, bits) = scene.lighting.point_irradiance(&p, &n);
        for c in 0..3 {
            colour[c] += albedo[c] * e[c];
        }
        darkened = bits;
    }
    (scene.lighting.haze(colour, z * ray_len), darkened)
}

/// Object index of a sample that sees no object.
pub const NO_OBJECT: u32 = u32::MAX;

/// A render with what each pixel saw.
#[derive(Debug, Clone, PartialEq)]
pub struct Rendered {
    /// The sRGB image.
    pub image: RgbImage,
    /// Object index (into [`Scene::objects`]) seen by each of the 2×2 samples per pixel,
    /// row-major over the doubled grid; [`NO_OBJECT`] for none.
    pub sample_objects: Vec<u32>,
    /// Per pixel, bit k set when point-light shadow layer k (see
    /// [`crate::PointLight::shadows`]) took light away from a point shaded in it.
    pub shadow_layers: Vec<u32>,
}

impl Rendered {
    /// True when any sample of pixel `(x, y)` sees object `object`.
    pub fn covers(&self, x: usize, y: usize, object: u32) -> bool {
        let w = 2 * self.image.width();
        let s = 2 * y * w + 2 * x;
        [s, s + 1, s + w, s + w + 1].iter().any(|&k| self.sample_objects[k] == object)
    }

    /// The object seen by most samples of pixel `(x, y)` (the first one in sample order on a
    /// tie), or [`NO_OBJECT`].
    pub fn object_at(&self, x: usize, y: usize) -> u32 {
        let w = 2 * self.image.width();
        let s = 2 * y * w + 2 * x;
        let ids = [s, s + 1, s + w, s + w + 1].map(|k| self.sample_objects[k]);
        let count = |id: u32| ids.iter().filter(|&&i| i == id).count();
        ids.iter()
            .copied()
            .max_by_key(|&id| (count(id), std::cmp::Reverse(ids.iter().position(|&i| i == id))))
            .unwrap_or(NO_OBJECT)
    }
}

/// Renders `scene` through a pinhole `camera` at pose `cam_from_world` into an sRGB image.
pub fn render(scene: &Scene, camera: &Pinhole, cam_from_world: &Isometry3<f64>) -> RgbImage {
    render_detailed(scene, camera, cam_from_world).image
}

/// [`render`] that also reports what every pixel saw: object per sample and darkening shadow
/// layers per pixel.
pub fn render_detailed(scene: &Scene, camera: &Pinhole, cam_from_world: &Isometry3<f64>) -> Rendered {
    render_with_radiance(scene, camera, cam_from_world, None).0
}

/// [`render_detailed`] that shades only the pixels `(x, y)` for which `wanted` holds; the others
/// stay black with no shadow layers (their samples' objects are still reported). For
/// re-rendering the few pixels one change to a scene can touch.
pub fn render_detailed_where(
    scene: &Scene,
    camera: &Pinhole,
    cam_from_world: &Isometry3<f64>,
    wanted: &(dyn Fn(usize, usize) -> bool + Sync),
) -> Rendered {
    render_with_radiance(scene, camera, cam_from_world, Some(wanted)).0
}

/// [`render_detailed`] that also returns the unclamped linear RGB of every pixel (row-major),
/// for resampling in linear light.
pub(crate) fn render_with_radiance(
    scene: &Scene,
    camera: &Pinhole,
    cam_from_world: &Isometry3<f64>,
    wanted: Option<&(dyn Fn(usize, usize) -> bool + Sync)>,
) -> (Rendered, Vec<[f32; 3]>) {
    let meshes: Vec<&Mesh> = scene.objects.iter().map(|o| &o.mesh).collect();
    let raster = Raster::new(&meshes, camera, SAMPLES, cam_from_world);
    let world_from_cam = cam_from_world.rotation.inverse();
    let rc = RayCamera {
        cam: *camera,
        world_from_cam: world_from_cam.to_rotation_matrix().matrix().cast::<f32>(),
        centre: Point3::from(-(world_from_cam * cam_from_world.translation.vector)).cast::<f32>(),
    };
    let (w, h) = (camera.width, camera.height);
    let mut out = RgbImage::filled(w, h, [0, 0, 0]);
    let mut sample_objects = vec![NO_OBJECT; raster.width * raster.height];
    let mut shadow_layers = vec![0u32; w * h];
    let rows_per_band = BAND / SAMPLES;
    let mut radiance = vec![[0f32; 3]; w * h];
    out.as_mut_slice()
        .par_chunks_mut(w * rows_per_band)
        .zip(sample_objects.par_chunks_mut(raster.width * BAND))
        .zip(shadow_layers.par_chunks_mut(w * rows_per_band))
        .zip(radiance.par_chunks_mut(w * rows_per_band))
        .enumerate()
        .for_each(|(band, (((pixels, band_objects), band_layers), band_radiance))| {
            let mut inv_depth = vec![0f32; raster.width * BAND];
            let mut ids = vec![NONE; raster.width * BAND];
            raster.rasterize_band(band, &mut inv_depth, &mut ids);
            let object_of = |id: u32| if id == NONE { NONE } else { raster.tris[id as usize].object };
            for (o, &id) in band_objects.iter_mut().zip(&ids) {
                *o = object_of(id);
            }
            for (ly, (row, row_layers)) in
                pixels.chunks_exact_mut(w).zip(band_layers.chunks_exact_mut(w)).enumerate()
            {
                let y = band * rows_per_band + ly;
                for (x, (px, layers)) in row.iter_mut().zip(row_layers.iter_mut()).enumerate() {
                    if wanted.is_some_and(|w| !w(x, y)) {
                        continue;
                    }
                    // The 2×2 samples of this pixel and their offsets from its centre (px).
                    let s0 = 2 * ly * raster.width + 2 * x;
                    let sid = [ids[s0], ids[s0 + 1], ids[s0 + raster.width], ids[s0 + raster.width + 1]];
                    const OFF: [(f32, f32); 4] = [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)];
                    let mut colour = [0f32; 3];
                    let mut done = [false; 4];
                    for k in 0..4 {
                        if done[k] {
                            continue;
                        }
                        // Group the samples that see the same object; shade once at their centroid.
                        let obj = object_of(sid[k]);
                        let (mut n, mut du, mut dv) = (0, 0.0, 0.0);
                        for j in k..4 {
                            if !done[j] && object_of(sid[j]) == obj {
                                done[j] = true;
                                n += 1;
                                du += OFF[j].0;
                                dv += OFF[j].1;
                            }
                        }
                        let (u, v) = (x as f32 + du / n as f32, y as f32 + dv / n as f32);
                        let (c, bits) = if obj == NONE {
                            (scene.lighting.sky(&rc.dir(u, v).normalize()), 0)
                        } else {
                            shade(
                                scene,
                                &rc,
                                obj as usize,
                                raster.tris[sid[k] as usize].triangle as usize,
                                u,
                                v,
                            )
                        };
                        *layers |= bits;
                        for ch in 0..3 {
                            colour[ch] += c[ch] * n as f32 * 0.25;
                        }
                    }
                    *px = colour.map(to_srgb8);
                    band_radiance[ly * w + x] = colour;
                }
            }
        });
    (Rendered { image: out, sample_objects, shadow_layers }, radiance)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn look_down(height: f64) -> Isometry3<f64> {
        let r = UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
        Isometry3::from_parts(Translation3::from(-(r * Vector3::new(0.0, 0.0, height))), r)
    }

    #[test]
    fn box_on_grey_floor_occludes_and_is_lit_by_the_sun() {
        // A red box 1 m tall on a grey floor, seen from 3 m straight above: the box's top face
        // (2 m from the camera) covers the image centre, the floor shows around it, and the
        // sunlit top is as bright as Lambert predicts for its albedo.
        let lighting = Lighting { haze_distance: f32::INFINITY, ..Lighting::default() };
        let scene = Scene {
            objects: vec![
                Object {
                    mesh: Mesh::ground_grid(0.0, 0.0, 10.0, 0.0, 4),
                    material: Material::Solid([0.2; 3]),
                },
                Object {
                    mesh: Mesh::cuboid(Point3::origin(), Vector3::new(1.0, 1.0, 1.0), 0.0),
                    material: Material::Solid([0.5, 0.0, 0.0]),
                },
            ],
            lighting: lighting.clone(),
        };
        let k = Pinhole::new(80, 60, 60.0, 60.0, 40.0, 29.5).unwrap();
        let img = render(&scene, &k, &look_down(3.0));
        let expect = lighting.lambert([0.5, 0.0, 0.0], &Vector3::z(), 1.0).map(to_srgb8);
        assert_eq!(img.get(40, 30), expect);
        // Box top spans ±0.5 m at 2 m: ±15 px around the centre; the floor beyond ±10 px at 3 m.
        let floor = lighting.lambert([0.2; 3], &Vector3::z(), 1.0).map(to_srgb8);
        assert_eq!(img.get(40 + 20, 30), floor);
        assert_eq!(img.get(40 + 13, 30), expect);
        // The edge at x = 40 + 15 cuts pixel 55 in half: its red lies between box and floor.
        let edge = img.get(40 + 15, 30);
        assert!(edge[0] < expect[0] && edge[0] > floor[0], "{edge:?}");
    }

    #[test]
    fn texture_positions_are_perspective_correct_on_an_oblique_plane() {
        // A 10 m bar painted on the ground (red for its first and last metre) seen obliquely
        // from 1.5 m up: the red/white boundary at x = 1 m and x = 9 m must fall on the pixel
        // rows where those ground points project (screen-affine interpolation would misplace
        // them by many rows).
        let ruler = Material::Ruler {
            a: Point3::new(0.0, 0.0, 0.0),
            b: Point3::new(10.0, 0.0, 0.0),
            end_length: 1.0,
        };
        let scene = Scene {
            objects: vec![Object { mesh: Mesh::ground_grid(5.0, 0.0, 6.0, 0.0, 1), material: ruler }],
            lighting: Lighting::default(),
        };
        let k = Pinhole::new(40, 120, 100.0, 100.0, 19.5, 59.5).unwrap();
        // Camera at (-1, 0, 1.5) looking along +x, pitched down 20°.
        let pitch = 20f64.to_radians();
        let look = nalgebra::Matrix3::new(0., -1., 0., 0., 0., -1., 1., 0., 0.);
        let tilt = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), pitch);
        let r = UnitQuaternion::from_matrix(&(tilt.matrix() * look));
        let centre = Vector3::new(-1.0, 0.0, 1.5);
        let pose = Isometry3::from_parts(Translation3::from(-(r * centre)), r);
        let img = render(&scene, &k, &pose);
        let row_of = |x: f64| (pose * Point3::new(x, 0.0, 0.0)).coords;
        let red = |y: usize| {
            let p = img.get(20, y).map(u32::from);
            p[0] > 2 * p[1].max(10)
        };
        for boundary in [1.0, 9.0] {
            let q = row_of(boundary);
            let v = k.fy * q.y / q.z + k.cy;
            let (near, far) = (v.ceil() as usize + 1, v.floor() as usize - 1);
            // Rows below the boundary are nearer (smaller x), above are farther.
            let (red_near, red_far) = (red(near), red(far));
            assert_ne!(red_near, red_far, "no colour change across row {v:.2} for x = {boundary}");
            assert_eq!(red_near, boundary < 5.0, "wrong side red at x = {boundary}");
        }
    }

    #[test]
    fn looking_up_shows_sky() {
        let scene = Scene::default();
        let k = Pinhole::new(8, 6, 5.0, 5.0, 3.5, 2.5).unwrap();
        let r = UnitQuaternion::identity(); // camera z forward = world +z: straight up
        let img = render(&scene, &k, &Isometry3::from_parts(Translation3::identity(), r));
        assert_eq!(img.get(4, 3), scene.lighting.sky_zenith.map(to_srgb8));
    }
}

//! The virtual object over a live TV image: the OBJ rendered in the map frame, lit by the
//! learned lamps plus ambient light and shadowed by itself, and the learned plane region as a
//! shadow catcher that darkens the live image where the object takes a lamp's light away.
//!
//! Light model (linear light): every lamp gives the object's origin the same irradiance, and
//! all lamps together `1 − ambient_share` of it; the catcher keeps the share of its irradiance
//! that still arrives, `(ambient + Σ visible lamps) / (ambient + Σ lamps)`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use markerless_geom::{Camera, Se3};
use markerless_image::RgbImage;
use markerless_render::{
    from_srgb8, parse_obj, render_detailed, to_srgb8, CubeShadowMap, Lighting, Mesh, Object, Pinhole,
    PointLight, Scene, NO_OBJECT,
};
use nalgebra::{Isometry3, Point3, Vector3};
use rayon::prelude::*;

use crate::error::StudioError;
use crate::map::StudioMap;
use crate::place::PlacedPlane;

/// Mask value of a pixel showing the virtual object.
pub const MASK_OBJECT: u8 = 255;
/// Mask value of a pixel of the scene darkened by the object's shadow.
pub const MASK_SHADOW: u8 = 128;

/// Settings of the compositing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompositeOptions {
    /// Share of the light at the object that is ambient (not from the lamps), 0–1.
    pub ambient_share: f32,
    /// Texels per face of each lamp's shadow map.
    pub shadow_resolution: usize,
    /// A catcher pixel keeping less than this share of its light counts as shadow in the mask.
    pub shadow_mask_below: f32,
}

impl Default for CompositeOptions {
    fn default() -> Self {
        Self { ambient_share: 0.35, shadow_resolution: 512, shadow_mask_below: 0.995 }
    }
}

/// The OBJ file's parts in its own frame (metres), materials from the MTL files beside it.
pub fn load_object(path: &Path) -> Result<Vec<Object>, StudioError> {
    let bad = |reason: String| StudioError::Object { path: path.to_owned(), reason };
    let text = std::fs::read_to_string(path).map_err(|e| bad(format!("{e}; pass an OBJ file")))?;
    let dir = path.parent().map_or_else(PathBuf::new, Path::to_owned);
    let name = path.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let parts = parse_obj(&name, &text, &|library| std::fs::read_to_string(dir.join(library)).ok())
        .map_err(|e| bad(e.to_string()))?;
    if parts.iter().all(|p| p.mesh.triangles().is_empty()) {
        return Err(bad("it has no faces".into()));
    }
    Ok(parts)
}

/// The object and the lamps' shadows of it, ready to draw over frames of the TV camera.
pub struct Compositor {
    scene: Scene,
    lamps: Vec<(Point3<f32>, f32, Arc<CubeShadowMap>)>,
    ambient: f32,
    catcher: Option<Catcher>,
    options: CompositeOptions,
}

/// The plane region in its own 2D frame, for telling which rays land on it.
struct Catcher {
    plane: PlacedPlane,
    origin: Vector3<f64>,
    u: Vector3<f64>,
    v: Vector3<f64>,
    outline: Vec<[f64; 2]>,
}

impl Catcher {
    fn new(plane: &PlacedPlane) -> Self {
        let n = plane.plane.normal;
        let helper = if n.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        let u = n.cross(&helper).normalize();
        let v = n.cross(&u);
        let origin = plane.polygon[0];
        let outline = plane.polygon.iter().map(|p| [(p - origin).dot(&u), (p - origin).dot(&v)]).collect();
        Self { plane: plane.clone(), origin, u, v, outline }
    }

    /// Inclusive pixel bounds `[x0, y0, x1, y1]` of the outline's projection (the whole picture
    /// when a vertex is behind the camera).
    fn image_box(&self, camera: &Camera, cam_from_world: &Se3, w: usize, h: usize) -> [usize; 4] {
        let all = [0, 0, w - 1, h - 1];
        let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
        for p in &self.plane.polygon {
            let q = cam_from_world.act(p);
            if q.z <= 1e-9 {
                return all;
            }
            let ((fx, fy), (cx, cy)) = (camera.focal(), camera.principal_point());
            let (u, v) = (fx * q.x / q.z + cx, fy * q.y / q.z + cy);
            b = [b[0].min(u), b[1].min(v), b[2].max(u), b[3].max(v)];
        }
        let clamp = |v: f64, hi: usize| v.clamp(0.0, hi as f64) as usize;
        [
            clamp(b[0].floor(), w - 1),
            clamp(b[1].floor(), h - 1),
            clamp(b[2].ceil(), w - 1),
            clamp(b[3].ceil(), h - 1),
        ]
    }

    /// Where the ray hits the region, `None` off it.
    fn hit(&self, centre: &Point3<f64>, direction: &Vector3<f64>) -> Option<Point3<f64>> {
        let p = self.plane.plane.intersect(centre, direction)?;
        let (x, y) = ((p.coords - self.origin).dot(&self.u), (p.coords - self.origin).dot(&self.v));
        let mut inside = false;
        let o = &self.outline;
        for i in 0..o.len() {
            let (a, b) = (o[i], o[(i + 1) % o.len()]);
            if (a[1] > y) != (b[1] > y) && x < a[0] + (y - a[1]) / (b[1] - a[1]) * (b[0] - a[0]) {
                inside = !inside;
            }
        }
        inside.then_some(p)
    }
}

/// A composited frame and its mask ([`MASK_OBJECT`], [`MASK_SHADOW`], 0 elsewhere).
pub struct Composite {
    /// The live frame with the object and its shadow.
    pub image: RgbImage,
    /// One value per pixel, row-major.
    pub mask: Vec<u8>,
    /// Milliseconds spent rendering the object and compositing it with its shadow.
    pub ms: [f64; 2],
}

impl Compositor {
    /// The placed object of `map` (parts from [`load_object`]) lit by the map's lamps.
    pub fn new(map: &StudioMap, parts: &[Object], options: &CompositeOptions) -> Result<Self, StudioError> {
        let object = map.object.as_ref().ok_or_else(|| {
            StudioError::Options("the map has no placed object; run `markerless place` first".into())
        })?;
        let pose = &object.world_from_object;
        let scale = object.scale as f32;
        let rotation = pose.rotation.cast::<f32>();
        let translation = pose.translation.cast::<f32>();
        let objects: Vec<Object> = parts
            .iter()
            .map(|o| {
                let positions = o
                    .mesh
                    .positions()
                    .iter()
                    .map(|p| Point3::from(rotation * (p.coords * scale) + translation))
                    .collect();
                let normals = o.mesh.normals().iter().map(|n| rotation * n).collect();
                let mesh = Mesh::new(positions, normals, o.mesh.triangles().to_vec())
                    .expect("a rigid motion keeps a valid mesh valid");
                Object { mesh, material: o.material.clone() }
            })
            .collect();
        let origin = Point3::from(translation);
        let up = map.plane.as_ref().map_or(Vector3::z(), |p| p.plane.normal.cast::<f32>());
        let ambient = options.ambient_share.clamp(0.0, 1.0);
        let usable: Vec<Point3<f32>> =
            map.lamps.iter().map(|l| Point3::from(Vector3::from(l.position).cast::<f32>())).collect();
        let n = usable.len().max(1) as f32;
        let lamps: Vec<(Point3<f32>, f32, Arc<CubeShadowMap>)> = usable
            .iter()
            .map(|p| {
                let to = p - origin;
                let cos = (up.dot(&to) / to.norm()).max(0.05);
                // Irradiance (1 − ambient)/n at the origin from each lamp.
                let intensity = (1.0 - ambient) / n * to.norm_squared() / cos;
                let shadows = Arc::new(CubeShadowMap::new(&objects, &p.cast(), options.shadow_resolution));
                (*p, intensity, shadows)
            })
            .collect();
        let lights = lamps
            .iter()
            .map(|(p, i, s)| PointLight { position: *p, intensity: [*i; 3], shadows: vec![s.clone()] })
            .collect();
        Ok(Self {
            scene: Scene { objects, lighting: Lighting::indoor([ambient; 3], lights) },
            lamps,
            ambient,
            catcher: map.plane.as_ref().map(Catcher::new),
            options: *options,
        })
    }

    /// `frame` seen by `camera` at `cam_from_world` (map frame) with the object and its shadow.
    /// Lens distortion is ignored (the object is drawn through the pinhole part).
    pub fn composite(&self, frame: &RgbImage, camera: &Camera, cam_from_world: &Se3) -> Composite {
        let (w, h) = frame.size();
        let ((fx, fy), (cx, cy)) = (camera.focal(), camera.principal_point());
        let pinhole = Pinhole::new(w, h, fx, fy, cx, cy).expect("a valid camera gives a valid pinhole");
        let iso = Isometry3::from_parts(cam_from_world.translation.into(), cam_from_world.rotation);
        let clock = std::time::Instant::now();
        let rendered = render_detailed(&self.scene, &pinhole, &iso);
        let render_ms = clock.elapsed().as_secs_f64() * 1e3;
        let centre = Point3::from(cam_from_world.centre());
        let world_from_cam = cam_from_world.rotation.inverse();
        // The catcher is looked at only inside the bounding box of its outline's projection.
        let catcher = self.catcher.as_ref().map(|c| (c, c.image_box(camera, cam_from_world, w, h)));
        let mut image = frame.clone();
        let mut mask = vec![0u8; w * h];
        image.as_mut_slice().par_chunks_mut(w).zip(mask.par_chunks_mut(w)).enumerate().for_each(
            |(y, (row, row_mask))| {
                for (x, (px, m)) in row.iter_mut().zip(row_mask.iter_mut()).enumerate() {
                    let mut keep = 1.0;
                    if let Some((catcher, [x0, y0, x1, y1])) = &catcher {
                        if x >= *x0 && x <= *x1 && y >= *y0 && y <= *y1 {
                            let ray = world_from_cam
                                * Vector3::new((x as f64 - cx) / fx, (y as f64 - cy) / fy, 1.0);
                            if let Some(p) = catcher.hit(&centre, &ray) {
                                keep = self.light_kept(&p.cast(), &catcher.plane.plane.normal.cast());
                            }
                        }
                    }
                    let covered = (0..4)
                        .filter(|&k| {
                            rendered.sample_objects[(2 * y + k / 2) * 2 * w + 2 * x + k % 2] != NO_OBJECT
                        })
                        .count();
                    if covered == 0 && keep >= 1.0 {
                        continue; // unchanged, bit for bit
                    }
                    if keep < self.options.shadow_mask_below {
                        *m = MASK_SHADOW;
                    }
                    let mut out = px.map(|c| from_srgb8(c) * keep);
                    if covered > 0 {
                        let alpha = covered as f32 / 4.0;
                        let object = rendered.image.get(x, y).map(from_srgb8);
                        out = std::array::from_fn(|c| alpha * object[c] + (1.0 - alpha) * out[c]);
                        if covered >= 2 {
                            *m = MASK_OBJECT;
                        }
                    }
                    *px = out.map(to_srgb8);
                }
            },
        );
        Composite { image, mask, ms: [render_ms, clock.elapsed().as_secs_f64() * 1e3 - render_ms] }
    }

    /// Share of the light at catcher point `p` (normal `n`) that the object leaves.
    fn light_kept(&self, p: &Point3<f32>, n: &Vector3<f32>) -> f32 {
        let (mut all, mut lit) = (self.ambient, self.ambient);
        for (position, intensity, shadows) in &self.lamps {
            let to = position - p;
            let cos = n.dot(&to) / to.norm();
            if cos <= 0.0 {
                continue;
            }
            let e = intensity * cos / to.norm_squared();
            all += e;
            lit += e * shadows.lit(p, n);
        }
        if all > 0.0 {
            lit / all
        } else {
            1.0
        }
    }
}

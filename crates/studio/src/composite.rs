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
use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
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
    /// Corners of the object's bounding box, map frame.
    bounds: [Vector3<f64>; 8],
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
    outline: Outline,
    /// Per lamp, the rectangle `[u0, v0, u1, v1]` (the plane's 2D frame) outside which the
    /// object takes none of its light; `None` when that lamp's shadow is not bounded.
    shadowed: Vec<Option<[f64; 4]>>,
    /// The share of light kept where shadows can fall.
    keep: KeepTexture,
}

/// The share of its light a plane point keeps, sampled on a square grid of the plane's 2D frame
/// (texel centres at `corner + (i + ½) · texel`) and read bilinearly; 1 off the grid.
struct KeepTexture {
    corner: [f64; 2],
    texel: f64,
    size: (usize, usize),
    keep: Vec<f32>,
}

impl KeepTexture {
    /// The share at plane point `(u, v)`.
    #[inline]
    fn at(&self, [u, v]: [f64; 2]) -> f32 {
        let x = (u - self.corner[0]) / self.texel - 0.5;
        let y = (v - self.corner[1]) / self.texel - 0.5;
        let (w, h) = self.size;
        if !(x >= 0.0 && y >= 0.0 && x < (w - 1) as f64 && y < (h - 1) as f64) {
            return 1.0;
        }
        let (i, j) = (x as usize, y as usize);
        let k = j * w + i;
        let t = &self.keep;
        if t[k] == 1.0 && t[k + 1] == 1.0 && t[k + w] == 1.0 && t[k + w + 1] == 1.0 {
            return 1.0;
        }
        let (ax, ay) = ((x - i as f64) as f32, (y - j as f64) as f32);
        let top = t[k] * (1.0 - ax) + t[k + 1] * ax;
        let bottom = t[k + w] * (1.0 - ax) + t[k + w + 1] * ax;
        top * (1.0 - ay) + bottom * ay
    }

    /// The map-frame corners of the grid on `catcher`'s plane.
    fn corners(&self, catcher: &Catcher) -> [Vector3<f64>; 4] {
        let [u0, v0] = self.corner;
        let (u1, v1) = (u0 + self.texel * self.size.0 as f64, v0 + self.texel * self.size.1 as f64);
        [[u0, v0], [u1, v0], [u1, v1], [u0, v1]].map(|[u, v]| catcher.origin + catcher.u * u + catcher.v * v)
    }
}

impl Catcher {
    /// The region of `plane` as shadow catcher of the lamps' shadow maps `lamps`, its texture
    /// of kept light from `light_kept` (plane point, lamps to look up) at texels of `texel`
    /// (map units; grown so that at most [`MAX_TEXELS`] are needed).
    fn new(
        plane: &PlacedPlane,
        lamps: &[Arc<CubeShadowMap>],
        texel: f64,
        light_kept: impl Fn(&Point3<f64>, &dyn Fn(usize) -> bool) -> f32 + Sync,
    ) -> Self {
        let n = plane.plane.normal;
        let helper = if n.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        let u = n.cross(&helper).normalize();
        let v = n.cross(&u);
        let origin = plane.polygon[0];
        let outline = Outline::new(
            plane.polygon.iter().map(|p| [(p - origin).dot(&u), (p - origin).dot(&v)]).collect(),
        );
        let empty = KeepTexture { corner: [0.0; 2], texel: 1.0, size: (0, 0), keep: Vec::new() };
        let mut catcher =
            Self { plane: plane.clone(), origin, u, v, outline, shadowed: Vec::new(), keep: empty };
        catcher.shadowed = lamps.iter().map(|lamp| catcher.shadow_rectangle(lamp)).collect();
        // The grid covers the outline where some shadow can fall.
        let outline = catcher.outline.bounds();
        let any = catcher.shadowed.iter().fold(NO_RECT, |any, r| union(any, r.unwrap_or(outline)));
        let b = meet(outline, any);
        if b[0] < b[2] && b[1] < b[3] {
            let texel = texel.max(((b[2] - b[0]) * (b[3] - b[1]) / MAX_TEXELS as f64).sqrt());
            let size =
                (((b[2] - b[0]) / texel).ceil() as usize + 2, ((b[3] - b[1]) / texel).ceil() as usize + 2);
            let corner = [b[0] - texel, b[1] - texel];
            let c = &catcher;
            let mut keep = vec![1.0f32; size.0 * size.1];
            keep.par_chunks_mut(size.0).enumerate().for_each(|(j, row)| {
                for (i, k) in row.iter_mut().enumerate() {
                    let uv = [corner[0] + (i as f64 + 0.5) * texel, corner[1] + (j as f64 + 0.5) * texel];
                    let near = |l: usize| {
                        c.shadowed[l]
                            .is_none_or(|r| uv[0] >= r[0] && uv[0] <= r[2] && uv[1] >= r[1] && uv[1] <= r[3])
                    };
                    if (0..c.shadowed.len()).any(near) && c.outline.contains(uv) {
                        *k = light_kept(&Point3::from(c.origin + c.u * uv[0] + c.v * uv[1]), &near);
                    }
                }
            });
            catcher.keep = KeepTexture { corner, texel, size, keep };
        }
        catcher
    }

    /// The rectangle (the plane's u, v) holding every point whose light path from `lamp`
    /// passes its casters' bounding sphere ([`CubeShadowMap::caster_bound`]) — the only points
    /// it can be shadowed at: the central projection of the sphere's bounding cube from the
    /// lamp onto the plane, and onto the plane moved by the look-up's largest surface offset
    /// (the projection moves linearly in between). Empty without casters.
    fn shadow_rectangle(&self, lamp: &CubeShadowMap) -> Option<[f64; 4]> {
        let n = self.plane.plane.normal;
        let Some((c, r)) = lamp.caster_bound() else { return Some([1.0, 1.0, 0.0, 0.0]) };
        let l = lamp.centre().coords.cast::<f64>();
        let offset = self
            .plane
            .polygon
            .iter()
            .map(|p| f64::from(lamp.surface_offset(&Point3::from(p.cast()))))
            .fold(0.0, f64::max);
        let mut b = NO_RECT;
        for corner in 0..8 {
            let k = Vector3::new(corner & 1, (corner >> 1) & 1, corner >> 2).cast::<f64>() * 2.0;
            let x = c.coords.cast::<f64>() + (k - Vector3::repeat(1.0)) * f64::from(r);
            let towards = n.dot(&(x - l));
            for shift in [0.0, offset] {
                let t = (self.plane.plane.d + shift - n.dot(&l)) / towards;
                // A corner level with or above the lamp: its shadow is not bounded.
                if !(towards.abs() > 1e-12 && t > 0.0 && t.is_finite()) {
                    return None;
                }
                let [pu, pv] = self.plane_coordinates(&(l + (x - l) * t));
                b = grow(b, pu, pv);
            }
        }
        Some(b)
    }

    /// `p` (map frame, on the plane) in the plane's 2D frame.
    fn plane_coordinates(&self, p: &Vector3<f64>) -> [f64; 2] {
        [(p - self.origin).dot(&self.u), (p - self.origin).dot(&self.v)]
    }
}

/// Most texels of a catcher's texture of kept light.
const MAX_TEXELS: usize = 8 << 20;

/// Texels of the catcher's texture across the finest footprint of a TV pixel on the plane.
const TEXELS_PER_PIXEL: f64 = 2.0;

/// A polygon (2D) with its edges binned by height, for inside tests that look only at the
/// edges crossing the query's height.
struct Outline {
    vertices: Vec<[f64; 2]>,
    /// Lowest y and the height of a band.
    y0: f64,
    band: f64,
    /// Per band, the edges (index of their first vertex) whose y range meets it.
    edges: Vec<Vec<usize>>,
}

impl Outline {
    fn new(vertices: Vec<[f64; 2]>) -> Self {
        let n = vertices.len();
        let (lo, hi) = vertices
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v[1]), hi.max(v[1])));
        let bands = n.clamp(1, 256);
        let band = ((hi - lo) / bands as f64).max(f64::MIN_POSITIVE);
        let mut edges = vec![Vec::new(); bands];
        for i in 0..n {
            let (a, b) = (vertices[i][1], vertices[(i + 1) % n][1]);
            let at = |y: f64| (((y - lo) / band) as usize).min(bands - 1);
            for list in &mut edges[at(a.min(b))..=at(a.max(b))] {
                list.push(i);
            }
        }
        Self { vertices, y0: lo, band, edges }
    }

    /// `[x0, y0, x1, y1]` around the vertices.
    fn bounds(&self) -> [f64; 4] {
        self.vertices.iter().fold(NO_RECT, |b, p| grow(b, p[0], p[1]))
    }

    /// Whether `(x, y)` lies inside (even–odd rule).
    fn contains(&self, [x, y]: [f64; 2]) -> bool {
        let k = (y - self.y0) / self.band;
        if !(k >= 0.0 && k < self.edges.len() as f64 + 1.0) {
            return false;
        }
        let o = &self.vertices;
        let mut inside = false;
        for &i in &self.edges[(k as usize).min(self.edges.len() - 1)] {
            let (a, b) = (o[i], o[(i + 1) % o.len()]);
            if (a[1] > y) != (b[1] > y) && x < a[0] + (y - a[1]) / (b[1] - a[1]) * (b[0] - a[0]) {
                inside = !inside;
            }
        }
        inside
    }
}

/// Inclusive pixel bounds `[x0, y0, x1, y1]` of the projection of `points` (map frame) into a
/// `w` × `h` picture, grown by `margin` pixels; the whole picture when a point is behind the
/// camera, `None` when the projection misses the picture.
fn pixel_box(
    points: impl IntoIterator<Item = Vector3<f64>>,
    camera: &Camera,
    cam_from_world: &Se3,
    (w, h): (usize, usize),
    margin: f64,
) -> Option<[usize; 4]> {
    let ((fx, fy), (cx, cy)) = (camera.focal(), camera.principal_point());
    let mut b = NO_RECT;
    for p in points {
        let q = cam_from_world.act(&p);
        if q.z <= 1e-9 {
            return Some([0, 0, w - 1, h - 1]);
        }
        b = grow(b, fx * q.x / q.z + cx, fy * q.y / q.z + cy);
    }
    let b =
        [(b[0] - margin).floor(), (b[1] - margin).floor(), (b[2] + margin).ceil(), (b[3] + margin).ceil()];
    if !(b[2] >= 0.0 && b[3] >= 0.0 && b[0] <= (w - 1) as f64 && b[1] <= (h - 1) as f64) {
        return None;
    }
    let clamp = |v: f64, hi: usize| v.clamp(0.0, hi as f64) as usize;
    Some([clamp(b[0], w - 1), clamp(b[1], h - 1), clamp(b[2], w - 1), clamp(b[3], h - 1)])
}

/// The eight corners of the axis-aligned box around every vertex of `objects`.
fn box_corners(objects: &[Object]) -> [Vector3<f64>; 8] {
    let (lo, hi) = objects
        .iter()
        .flat_map(|o| o.mesh.positions())
        .fold((Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY)), |(lo, hi), p| {
            (lo.inf(&p.coords.cast()), hi.sup(&p.coords.cast()))
        });
    std::array::from_fn(|k| {
        Vector3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        )
    })
}

/// The rectangle `[x0, y0, x1, y1]` that holds nothing.
const NO_RECT: [f64; 4] = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];

/// Rectangle `r` grown to hold `(x, y)`.
fn grow(r: [f64; 4], x: f64, y: f64) -> [f64; 4] {
    union(r, [x, y, x, y])
}

/// The smallest rectangle `[x0, y0, x1, y1]` holding rectangles `a` and `b`.
fn union<T: PartialOrd + Copy>(a: [T; 4], b: [T; 4]) -> [T; 4] {
    [lesser(a[0], b[0]), lesser(a[1], b[1]), greater(a[2], b[2]), greater(a[3], b[3])]
}

/// The overlap of rectangles `a` and `b` (`x0 > x1` or `y0 > y1` when they miss).
fn meet<T: PartialOrd + Copy>(a: [T; 4], b: [T; 4]) -> [T; 4] {
    [greater(a[0], b[0]), greater(a[1], b[1]), lesser(a[2], b[2]), lesser(a[3], b[3])]
}

/// The smaller of `p` and `q` (`p` on a tie).
fn lesser<T: PartialOrd>(p: T, q: T) -> T {
    if q < p {
        q
    } else {
        p
    }
}

/// The larger of `p` and `q` (`p` on a tie).
fn greater<T: PartialOrd>(p: T, q: T) -> T {
    if q > p {
        q
    } else {
        p
    }
}

/// Whether pixel `(x, y)` lies in the inclusive box `b`.
fn in_box(b: &Option<[usize; 4]>, x: usize, y: usize) -> bool {
    b.is_some_and(|[x0, y0, x1, y1]| x >= x0 && x <= x1 && y >= y0 && y <= y1)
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
        // Each lamp white, with one shadow map (of the object).
        let lights: Vec<PointLight> = usable
            .iter()
            .map(|p| {
                let to = p - origin;
                let cos = (up.dot(&to) / to.norm()).max(0.05);
                // Irradiance (1 − ambient)/n at the origin from each lamp.
                let intensity = (1.0 - ambient) / n * to.norm_squared() / cos;
                let shadows = Arc::new(CubeShadowMap::new(&objects, &p.cast(), options.shadow_resolution));
                PointLight { position: *p, intensity: [intensity; 3], shadows: vec![shadows] }
            })
            .collect();
        let maps: Vec<Arc<CubeShadowMap>> = lights.iter().map(|l| l.shadows[0].clone()).collect();
        let mut compositor = Self {
            bounds: box_corners(&objects),
            scene: Scene { objects, lighting: Lighting::indoor([ambient; 3], lights) },
            ambient,
            catcher: None,
            options: *options,
        };
        if let Some(plane) = &map.plane {
            // The finest footprint of a TV pixel on the region: its nearest view.
            let centroid = plane.polygon.iter().sum::<Vector3<f64>>() / plane.polygon.len().max(1) as f64;
            let nearest = map
                .tv_trajectory
                .frames()
                .iter()
                .map(|f| (f.cam_from_world.centre() - centroid).norm())
                .fold(f64::INFINITY, f64::min);
            let fx = map.tv_camera()?.focal().0;
            let texel = (nearest / fx / TEXELS_PER_PIXEL).max(1e-9);
            let normal = plane.plane.normal.cast::<f32>();
            let c = &compositor;
            let catcher = Catcher::new(plane, &maps, texel, |p, near| c.light_kept(&p.cast(), &normal, near));
            compositor.catcher = Some(catcher);
        }
        Ok(compositor)
    }

    /// `frame` seen by `camera` at `cam_from_world` (map frame) with the object and its shadow.
    /// Lens distortion is ignored (the object is drawn through the pinhole part). Only the
    /// object's bounding box is rendered and only where the object or its shadow can fall is
    /// a pixel looked at; the rest of the frame is passed through.
    pub fn composite(&self, frame: RgbImage, camera: &Camera, cam_from_world: &Se3) -> Composite {
        let (w, h) = frame.size();
        let ((fx, fy), (cx, cy)) = (camera.focal(), camera.principal_point());
        let clock = std::time::Instant::now();
        let object_box = pixel_box(self.bounds, camera, cam_from_world, (w, h), 2.0);
        let rendered = object_box.map(|[x0, y0, x1, y1]| {
            let window = Pinhole::new(x1 - x0 + 1, y1 - y0 + 1, fx, fy, cx - x0 as f64, cy - y0 as f64)
                .expect("a valid camera gives a valid pinhole");
            let iso = Isometry3::from_parts(cam_from_world.translation.into(), cam_from_world.rotation);
            render_detailed(&self.scene, &window, &iso)
        });
        let render_ms = clock.elapsed().as_secs_f64() * 1e3;
        // Pixel (x, y, 1) to the plane's 2D frame: a homography, (U / W, V / W), in front of
        // the camera where depth / W > 0.
        let plane_of = self.catcher.as_ref().map(|c| {
            let centre = cam_from_world.centre();
            let k_inv = Matrix3::new(1.0 / fx, 0.0, -cx / fx, 0.0, 1.0 / fy, -cy / fy, 0.0, 0.0, 1.0);
            let m = cam_from_world.rotation.inverse().to_rotation_matrix().into_inner() * k_inv;
            let n = c.plane.plane.normal;
            let depth = c.plane.plane.d - n.dot(&centre);
            let offset = centre - c.origin;
            let row = |a: &Vector3<f64>| a.transpose() * m;
            let w_row = row(&n);
            (
                Matrix3::from_rows(&[
                    w_row * offset.dot(&c.u) + row(&c.u) * depth,
                    w_row * offset.dot(&c.v) + row(&c.v) * depth,
                    w_row,
                ]),
                depth,
            )
        });
        let shadow_box = self.catcher.as_ref().filter(|c| !c.keep.keep.is_empty()).and_then(|c| {
            let outline = pixel_box(c.plane.polygon.iter().copied(), camera, cam_from_world, (w, h), 1.0)?;
            let grid = pixel_box(c.keep.corners(c), camera, cam_from_world, (w, h), 1.0)?;
            let b = meet(outline, grid);
            (b[0] <= b[2] && b[1] <= b[3]).then_some(b)
        });
        let mut image = frame;
        let mut mask = vec![0u8; w * h];
        let Some([x0, y0, x1, y1]) = [object_box, shadow_box].into_iter().flatten().reduce(union) else {
            return Composite {
                image,
                mask,
                ms: [render_ms, clock.elapsed().as_secs_f64() * 1e3 - render_ms],
            };
        };
        let rows = image.as_mut_slice().par_chunks_mut(w).zip(mask.par_chunks_mut(w)).enumerate();
        rows.skip(y0).take(y1 - y0 + 1).for_each(|(y, (row, row_mask))| {
            for x in x0..=x1 {
                let mut keep = 1.0;
                if let (true, Some(c), Some((homography, depth))) =
                    (in_box(&shadow_box, x, y), &self.catcher, &plane_of)
                {
                    let q = homography * Vector3::new(x as f64, y as f64, 1.0);
                    if depth / q.z > 0.0 {
                        keep = c.keep.at([q.x / q.z, q.y / q.z]);
                    }
                }
                let (mut covered, mut object) = (0, [0.0; 3]);
                if let (Some(r), Some([ox, oy, _, _])) = (&rendered, object_box) {
                    if in_box(&object_box, x, y) {
                        let (lx, ly, rw) = (x - ox, y - oy, 2 * r.image.width());
                        covered = (0..4)
                            .filter(|&k| {
                                r.sample_objects[(2 * ly + k / 2) * rw + 2 * lx + k % 2] != NO_OBJECT
                            })
                            .count();
                        object = r.image.get(lx, ly).map(from_srgb8);
                    }
                }
                if covered == 0 && keep >= 1.0 {
                    continue; // unchanged, bit for bit
                }
                if keep < self.options.shadow_mask_below {
                    row_mask[x] = MASK_SHADOW;
                }
                let mut out = row[x].map(|c| from_srgb8(c) * keep);
                if covered > 0 {
                    let alpha = covered as f32 / 4.0;
                    out = std::array::from_fn(|c| alpha * object[c] + (1.0 - alpha) * out[c]);
                    if covered >= 2 {
                        row_mask[x] = MASK_OBJECT;
                    }
                }
                row[x] = out.map(to_srgb8);
            }
        });
        Composite { image, mask, ms: [render_ms, clock.elapsed().as_secs_f64() * 1e3 - render_ms] }
    }

    /// Share of the light at catcher point `p` (normal `n`) that the object leaves, looking
    /// up the shadows only of the lamps `may_shadow` holds for.
    fn light_kept(&self, p: &Point3<f32>, n: &Vector3<f32>, may_shadow: impl Fn(usize) -> bool) -> f32 {
        let (mut all, mut lit) = (self.ambient, self.ambient);
        for (k, lamp) in self.scene.lighting.point_lights.iter().enumerate() {
            let (intensity, shadows) = (lamp.intensity[0], &lamp.shadows[0]);
            let to = lamp.position - p;
            let cos = n.dot(&to) / to.norm();
            if cos <= 0.0 {
                continue;
            }
            let e = intensity * cos / to.norm_squared();
            all += e;
            lit += if may_shadow(k) { e * shadows.lit(p, n) } else { e };
        }
        if all > 0.0 {
            lit / all
        } else {
            1.0
        }
    }
}

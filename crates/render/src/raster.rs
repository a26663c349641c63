//! Depth pass: triangles → per-sample nearest triangle, in horizontal bands for parallelism.
//!
//! Vertices are moved to the camera frame, clipped against the near plane, projected to the
//! sample grid and snapped to 1/16 sample. Coverage uses exact integer edge functions with an
//! antisymmetric tie rule, so two triangles sharing an edge never both cover, nor both miss, a
//! sample on it (no cracks in meshes). Depth is 1/z, which is affine in screen space.

use nalgebra::{Isometry3, Vector3};
use rayon::prelude::*;

use crate::mesh::Mesh;
use crate::projection::Pinhole;

/// Fixed-point subdivisions per sample.
const SUB: i64 = 16;
/// Near clipping distance along the optical axis (m).
pub(crate) const NEAR: f64 = 0.05;
/// Sample rows per band (an even number: bands hold whole pixel rows).
pub(crate) const BAND: usize = 16;
/// Triangle id of a sample that no triangle covers.
pub(crate) const NONE: u32 = u32::MAX;
/// Largest fixed-point coordinate accepted; keeps every edge-function product inside i64.
const COORD_LIMIT: i64 = 1 << 30;

/// A triangle ready for scan conversion.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SetupTri {
    /// Edge functions `A·x + B·y + C` (fixed point, tie bias folded into C), inside when all ≥ 0.
    edges: [[i64; 3]; 3],
    /// 1/z as `a·x + b·y + c` over sample coordinates.
    inv_z: [f64; 3],
    /// Inclusive sample bounding box `[x0, x1, y0, y1]`, clamped to the image.
    bbox: [usize; 4],
    /// Object index in the scene.
    pub object: u32,
    /// Triangle index in the object's mesh.
    pub triangle: u32,
}

/// All triangles of one view set up and binned by band.
pub(crate) struct Raster {
    /// Set-up triangles; sample ids index this.
    pub tris: Vec<SetupTri>,
    bins: Vec<Vec<u32>>,
    /// Samples per row.
    pub width: usize,
    /// Sample rows.
    pub height: usize,
}

/// Clips a camera-frame triangle to z ≥ NEAR (Sutherland–Hodgman against one plane); returns the
/// polygon's vertex count (0, 3 or 4).
fn clip_near(v: [Vector3<f64>; 3], out: &mut [Vector3<f64>; 4]) -> usize {
    let mut n = 0;
    for i in 0..3 {
        let (a, b) = (v[i], v[(i + 1) % 3]);
        let (ina, inb) = (a.z >= NEAR, b.z >= NEAR);
        if ina {
            out[n] = a;
            n += 1;
        }
        if ina != inb {
            let s = (NEAR - a.z) / (b.z - a.z);
            out[n] = a + (b - a) * s;
            out[n].z = NEAR;
            n += 1;
        }
    }
    n
}

impl SetupTri {
    /// Sets up a projected triangle given in sample coordinates with its 1/z values; `None` when
    /// degenerate, outside the image or too large for fixed point.
    fn new(p: [[f64; 2]; 3], w: [f64; 3], size: (usize, usize), object: u32, triangle: u32) -> Option<Self> {
        let mut q = p.map(|[x, y]| [(x * SUB as f64).round() as i64, (y * SUB as f64).round() as i64]);
        if q.iter().flatten().any(|c| c.abs() > COORD_LIMIT) {
            return None;
        }
        let mut w = w;
        let area = (q[1][0] - q[0][0]) * (q[2][1] - q[0][1]) - (q[1][1] - q[0][1]) * (q[2][0] - q[0][0]);
        if area == 0 {
            return None;
        }
        if area < 0 {
            q.swap(1, 2);
            w.swap(1, 2);
        }
        let lo = |k: usize| q.iter().map(|v| v[k]).min().unwrap_or(0);
        let hi = |k: usize| q.iter().map(|v| v[k]).max().unwrap_or(0);
        let x0 = (lo(0) + SUB - 1).div_euclid(SUB).max(0);
        let y0 = (lo(1) + SUB - 1).div_euclid(SUB).max(0);
        let x1 = hi(0).div_euclid(SUB).min(size.0 as i64 - 1);
        let y1 = hi(1).div_euclid(SUB).min(size.1 as i64 - 1);
        if x0 > x1 || y0 > y1 {
            return None;
        }
        let edges = std::array::from_fn(|i| {
            let (a, b) = (q[i], q[(i + 1) % 3]);
            let (ea, eb) = (a[1] - b[1], b[0] - a[0]);
            let tie_inside = ea > 0 || (ea == 0 && eb > 0);
            [ea, eb, -(ea * a[0] + eb * a[1]) - i64::from(!tie_inside)]
        });
        let f = q.map(|v| [v[0] as f64 / SUB as f64, v[1] as f64 / SUB as f64]);
        let (d1, d2) = ([f[1][0] - f[0][0], f[1][1] - f[0][1]], [f[2][0] - f[0][0], f[2][1] - f[0][1]]);
        let det = d1[0] * d2[1] - d2[0] * d1[1];
        let a = ((w[1] - w[0]) * d2[1] - (w[2] - w[0]) * d1[1]) / det;
        let b = ((w[2] - w[0]) * d1[0] - (w[1] - w[0]) * d2[0]) / det;
        let inv_z = [a, b, w[0] - a * f[0][0] - b * f[0][1]];
        let bbox = [x0 as usize, x1 as usize, y0 as usize, y1 as usize];
        Some(Self { edges, inv_z, bbox, object, triangle })
    }
}

impl Raster {
    /// Sets up every triangle of `meshes` seen by a pinhole camera with `samples` × `samples`
    /// samples per pixel, at pose `cam_from_world`.
    pub fn new(meshes: &[&Mesh], camera: &Pinhole, samples: usize, cam_from_world: &Isometry3<f64>) -> Self {
        let s = samples as f64;
        // Sample (i, j) sits at pixel coordinate ((i + 0.5) / s - 0.5, …).
        let (fx, fy) = (camera.fx * s, camera.fy * s);
        let (cx, cy) = (camera.cx * s + (s - 1.0) / 2.0, camera.cy * s + (s - 1.0) / 2.0);
        let size = (camera.width * samples, camera.height * samples);
        let tris: Vec<SetupTri> = meshes
            .iter()
            .enumerate()
            .flat_map(|(object, mesh)| {
                let cam: Vec<Vector3<f64>> = mesh
                    .positions()
                    .par_iter()
                    .map(|p| cam_from_world.transform_point(&p.cast::<f64>()).coords)
                    .collect();
                let tris: Vec<SetupTri> = mesh
                    .triangles()
                    .par_iter()
                    .enumerate()
                    .flat_map_iter(|(t, &[i, j, k])| {
                        let mut poly = [Vector3::zeros(); 4];
                        let n = clip_near([cam[i as usize], cam[j as usize], cam[k as usize]], &mut poly);
                        let project = |v: &Vector3<f64>| [fx * v.x / v.z + cx, fy * v.y / v.z + cy];
                        (1..n.saturating_sub(1)).filter_map(move |m| {
                            let (a, b, c) = (poly[0], poly[m], poly[m + 1]);
                            let p = [project(&a), project(&b), project(&c)];
                            SetupTri::new(p, [1.0 / a.z, 1.0 / b.z, 1.0 / c.z], size, object as u32, t as u32)
                        })
                    })
                    .collect();
                tris
            })
            .collect();
        let mut bins = vec![Vec::new(); size.1.div_ceil(BAND)];
        for (id, t) in tris.iter().enumerate() {
            for bin in &mut bins[t.bbox[2] / BAND..=t.bbox[3] / BAND] {
                bin.push(id as u32);
            }
        }
        Self { tris, bins, width: size.0, height: size.1 }
    }

    /// Number of bands of [`BAND`] sample rows.
    #[cfg(test)]
    pub fn bands(&self) -> usize {
        self.bins.len()
    }

    /// Fills the nearest 1/z and triangle id of every sample of `band` (row-major, `width`
    /// samples per row); uncovered samples get 1/z = 0 and id [`NONE`].
    pub fn rasterize_band(&self, band: usize, inv_depth: &mut [f32], ids: &mut [u32]) {
        inv_depth.fill(0.0);
        ids.fill(NONE);
        let (row0, row1) = (band * BAND, ((band + 1) * BAND).min(self.height) - 1);
        for &id in &self.bins[band] {
            let t = &self.tris[id as usize];
            let [x0, x1, y0, y1] = t.bbox;
            let (px0, ax) =
                (x0 as i64 * SUB, [t.edges[0][0] * SUB, t.edges[1][0] * SUB, t.edges[2][0] * SUB]);
            for y in y0.max(row0)..=y1.min(row1) {
                let py = y as i64 * SUB;
                let mut e = t.edges.map(|[a, b, c]| a * px0 + b * py + c);
                let mut z = t.inv_z[0] * x0 as f64 + t.inv_z[1] * y as f64 + t.inv_z[2];
                let row = (y - row0) * self.width;
                for x in x0..=x1 {
                    if (e[0] | e[1] | e[2]) >= 0 {
                        let zf = z as f32;
                        let k = row + x;
                        if zf > inv_depth[k] {
                            inv_depth[k] = zf;
                            ids[k] = id;
                        }
                    }
                    e[0] += ax[0];
                    e[1] += ax[1];
                    e[2] += ax[2];
                    z += t.inv_z[0];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn coverage(mesh: &Mesh, pose: &Isometry3<f64>) -> (Vec<u32>, Vec<f32>, Raster) {
        let k = Pinhole::new(64, 48, 60.0, 60.0, 31.5, 23.5).unwrap();
        let r = Raster::new(&[mesh], &k, 2, pose);
        let (mut ids, mut depth) = (Vec::new(), Vec::new());
        for b in 0..r.bands() {
            let mut d = vec![0.0; r.width * BAND];
            let mut i = vec![NONE; r.width * BAND];
            r.rasterize_band(b, &mut d, &mut i);
            let rows = (r.height - b * BAND).min(BAND);
            ids.extend_from_slice(&i[..rows * r.width]);
            depth.extend_from_slice(&d[..rows * r.width]);
        }
        (ids, depth, r)
    }

    #[test]
    fn shared_edges_cover_every_sample_exactly_once() {
        // A 2 m ground grid filling the view from 1 m above, seen straight down: every sample is
        // covered and exactly one triangle wins it; a triangle fan counts hits per sample.
        let mesh = Mesh::ground_grid(0.0, 0.0, 3.0, 0.0, 7);
        let pose = Isometry3::from_parts(
            Translation3::new(0.013, -0.021, 1.0),
            UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.1),
        );
        let (ids, depth, r) = coverage(&mesh, &pose);
        assert!(ids.iter().all(|&i| i != NONE), "cracks: {}", ids.iter().filter(|&&i| i == NONE).count());
        // Count coverage per sample over all triangles by brute force: exactly one each.
        let mut hits = vec![0u8; r.width * r.height];
        for t in &r.tris {
            for y in t.bbox[2]..=t.bbox[3] {
                for x in t.bbox[0]..=t.bbox[1] {
                    let inside =
                        t.edges.iter().all(|[a, b, c]| a * x as i64 * SUB + b * y as i64 * SUB + c >= 0);
                    hits[y * r.width + x] += inside as u8;
                }
            }
        }
        assert!(hits.iter().all(|&h| h == 1));
        // The plane is 1 m away along the optical axis everywhere: 1/z = 1.
        assert!(depth.iter().all(|&d| (d - 1.0).abs() < 1e-5));
    }

    #[test]
    fn near_plane_clipping_keeps_the_visible_part_with_correct_depth() {
        // A floor 0.5 m below a horizontal camera (camera y down = world -z here: camera looks
        // along world +x). Depth of a floor sample at row v is z = 0.5 * f / (v - cy).
        let mesh = Mesh::ground_grid(0.0, 0.0, 20.0, -0.5, 4);
        let look_x =
            UnitQuaternion::from_matrix(&nalgebra::Matrix3::new(0., -1., 0., 0., 0., -1., 1., 0., 0.));
        let pose = Isometry3::from_parts(Translation3::identity(), look_x);
        let (ids, depth, r) = coverage(&mesh, &pose);
        let (f, cy) = (120.0, 23.5 * 2.0 + 0.5);
        for y in 0..r.height {
            let v = y as f64 - cy;
            let covered = ids[y * r.width + 10] != NONE;
            let expected_z = 0.5 * f / v;
            if v > 0.0 && expected_z < 19.0 && expected_z > NEAR {
                assert!(covered, "row {y} uncovered");
                let z = 1.0 / depth[y * r.width + 10] as f64;
                assert!((z - expected_z).abs() < 1e-3 * expected_z, "row {y}: {z} vs {expected_z}");
            } else if v < 0.0 {
                assert!(!covered, "row {y} above horizon covered");
            }
        }
    }
}

//! Indexed triangle meshes in world coordinates (metres), with primitive builders.

use std::collections::HashMap;
use std::f32::consts::TAU;

use nalgebra::{Isometry3, Point3, Rotation3, Vector3};

/// A mesh could not be built from the given arrays.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// Positions and normals differ in count.
    #[error("mesh has {positions} positions but {normals} normals; give one normal per vertex")]
    NormalCount {
        /// Number of positions.
        positions: usize,
        /// Number of normals.
        normals: usize,
    },
    /// A triangle refers to a vertex that does not exist.
    #[error("triangle {triangle} refers to vertex {index} but the mesh has {vertices} vertices")]
    IndexOutOfRange {
        /// Triangle number.
        triangle: usize,
        /// The bad vertex index.
        index: u32,
        /// Number of vertices.
        vertices: usize,
    },
    /// A position or normal is NaN or infinite.
    #[error("vertex {vertex} has a non-finite position or normal")]
    NonFinite {
        /// Vertex number.
        vertex: usize,
    },
}

/// Unit-box corner signs of one face, counter-clockwise from outside.
type Corners = [(f32, f32, f32); 4];

/// An indexed triangle mesh: world positions (m), unit vertex normals, and counter-clockwise
/// triangles seen from the side the normals point to (outside, for closed meshes).
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    positions: Vec<Point3<f32>>,
    normals: Vec<Vector3<f32>>,
    triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Builds a mesh, checking that every index is in range and every value is finite.
    pub fn new(
        positions: Vec<Point3<f32>>,
        normals: Vec<Vector3<f32>>,
        triangles: Vec<[u32; 3]>,
    ) -> Result<Self, MeshError> {
        if positions.len() != normals.len() {
            return Err(MeshError::NormalCount { positions: positions.len(), normals: normals.len() });
        }
        if let Some(vertex) = positions
            .iter()
            .zip(&normals)
            .position(|(p, n)| !p.coords.iter().chain(n.iter()).all(|v| v.is_finite()))
        {
            return Err(MeshError::NonFinite { vertex });
        }
        for (triangle, tri) in triangles.iter().enumerate() {
            if let Some(&index) = tri.iter().find(|&&i| i as usize >= positions.len()) {
                return Err(MeshError::IndexOutOfRange { triangle, index, vertices: positions.len() });
            }
        }
        Ok(Self { positions, normals, triangles })
    }

    /// Vertex positions, world frame, metres.
    pub fn positions(&self) -> &[Point3<f32>] {
        &self.positions
    }

    /// Unit vertex normals, world frame.
    pub fn normals(&self) -> &[Vector3<f32>] {
        &self.normals
    }

    /// Triangles as vertex index triples.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Enclosed volume in m³ by the divergence theorem (sum of signed tetrahedra against the
    /// origin), accumulated in f64. Exact for a closed, outward-oriented mesh.
    pub fn signed_volume(&self) -> f64 {
        let p = |i: u32| self.positions[i as usize].coords.cast::<f64>();
        self.triangles.iter().map(|&[a, b, c]| p(a).dot(&p(b).cross(&p(c)))).sum::<f64>() / 6.0
    }

    /// True when every edge is shared by exactly two triangles that traverse it in opposite
    /// directions (a closed, consistently oriented surface). Vertices are matched by position.
    pub fn is_closed(&self) -> bool {
        let key = |i: u32| self.positions[i as usize].coords.map(f32::to_bits);
        let mut directed: HashMap<_, u32> = HashMap::new();
        for &[a, b, c] in &self.triangles {
            for (u, v) in [(a, b), (b, c), (c, a)] {
                *directed.entry((key(u), key(v))).or_default() += 1;
            }
        }
        directed.iter().all(|(&(u, v), &n)| n == 1 && directed.get(&(v, u)) == Some(&1))
    }

    /// The mesh moved rigidly by `world_from_local` (positions and normals).
    pub fn transformed(&self, world_from_local: &Isometry3<f32>) -> Self {
        Self {
            positions: self.positions.iter().map(|p| world_from_local * p).collect(),
            normals: self.normals.iter().map(|n| world_from_local.rotation * n).collect(),
            triangles: self.triangles.clone(),
        }
    }

    /// Appends `other`'s vertices and triangles to this mesh.
    pub fn append(&mut self, other: &Mesh) {
        let base = self.positions.len() as u32;
        self.positions.extend_from_slice(&other.positions);
        self.normals.extend_from_slice(&other.normals);
        self.triangles.extend(other.triangles.iter().map(|t| t.map(|i| i + base)));
    }

    /// A flat parallelogram from `corner` spanned by `edge_u` and `edge_v` (m), split into
    /// `tiles_u × tiles_v` quads, facing `edge_u × edge_v`.
    pub fn plane_grid(
        corner: Point3<f32>,
        edge_u: Vector3<f32>,
        edge_v: Vector3<f32>,
        tiles_u: usize,
        tiles_v: usize,
    ) -> Self {
        let (nu, nv) = (tiles_u.max(1), tiles_v.max(1));
        let normal = edge_u.cross(&edge_v).normalize();
        let (du, dv) = (edge_u / nu as f32, edge_v / nv as f32);
        let quads: Vec<_> = (0..nu * nv)
            .map(|k| {
                let o = corner + du * (k % nu) as f32 + dv * (k / nu) as f32;
                ([o, o + du, o + du + dv, o + dv], normal)
            })
            .collect();
        Self::from_quads(&quads)
    }

    /// A closed UV sphere of `radius` (m) around `centre` with `rings` latitude bands (at least
    /// 3) and twice as many longitude segments, smooth-shaded (radial normals).
    pub fn sphere(centre: Point3<f32>, radius: f32, rings: usize) -> Self {
        let rings = rings.max(3);
        let segments = 2 * rings;
        let mut mesh = Self { positions: Vec::new(), normals: Vec::new(), triangles: Vec::new() };
        for i in 0..=rings {
            let polar = std::f32::consts::PI * i as f32 / rings as f32;
            for j in 0..=segments {
                let a = TAU * (j % segments) as f32 / segments as f32;
                let d = match i {
                    0 => Vector3::z(),
                    _ if i == rings => -Vector3::z(),
                    _ => Vector3::new(polar.sin() * a.cos(), polar.sin() * a.sin(), polar.cos()),
                };
                mesh.positions.push(centre + d * radius);
                mesh.normals.push(d);
            }
        }
        let row = segments as u32 + 1;
        for i in 0..rings as u32 {
            for j in 0..segments as u32 {
                let (a, b, c, d) = (i * row + j, i * row + j + 1, (i + 1) * row + j + 1, (i + 1) * row + j);
                if i > 0 {
                    mesh.triangles.push([a, d, b]);
                }
                if i + 1 < rings as u32 {
                    mesh.triangles.push([b, d, c]);
                }
            }
        }
        mesh
    }

    /// Appends flat quads given as corner loops (counter-clockwise from outside) with their normal.
    fn from_quads(quads: &[([Point3<f32>; 4], Vector3<f32>)]) -> Self {
        let mut mesh = Self { positions: Vec::new(), normals: Vec::new(), triangles: Vec::new() };
        for (corners, normal) in quads {
            let base = mesh.positions.len() as u32;
            mesh.positions.extend_from_slice(corners);
            mesh.normals.extend(std::iter::repeat_n(*normal, 4));
            mesh.triangles.push([base, base + 1, base + 2]);
            mesh.triangles.push([base, base + 2, base + 3]);
        }
        mesh
    }

    /// A closed box standing on its bottom face: `base` is the bottom-face centre, `size` the
    /// (length, width, height) in metres along its own axes, `yaw` the rotation about world +z (rad).
    pub fn cuboid(base: Point3<f32>, size: Vector3<f32>, yaw: f32) -> Self {
        let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
        let h = size / 2.0;
        let corner =
            |sx: f32, sy: f32, sz: f32| base + rot * Vector3::new(sx * h.x, sy * h.y, (sz + 1.0) * h.z);
        let faces: [(Corners, Vector3<f32>); 6] = [
            ([(-1., -1., 1.), (1., -1., 1.), (1., 1., 1.), (-1., 1., 1.)], Vector3::z()),
            ([(-1., -1., -1.), (-1., 1., -1.), (1., 1., -1.), (1., -1., -1.)], -Vector3::z()),
            ([(1., -1., -1.), (1., 1., -1.), (1., 1., 1.), (1., -1., 1.)], Vector3::x()),
            ([(-1., -1., -1.), (-1., -1., 1.), (-1., 1., 1.), (-1., 1., -1.)], -Vector3::x()),
            ([(-1., 1., -1.), (-1., 1., 1.), (1., 1., 1.), (1., 1., -1.)], Vector3::y()),
            ([(-1., -1., -1.), (1., -1., -1.), (1., -1., 1.), (-1., -1., 1.)], -Vector3::y()),
        ];
        let quads: Vec<_> =
            faces.iter().map(|(c, n)| (c.map(|(x, y, z)| corner(x, y, z)), rot * n)).collect();
        Self::from_quads(&quads)
    }

    /// A closed upright cylinder: `base` is the bottom-disc centre, sizes in metres, the side made
    /// of `segments` smooth-shaded facets (radial normals).
    pub fn cylinder(base: Point3<f32>, radius: f32, height: f32, segments: usize) -> Self {
        let n = segments.max(3);
        let mut mesh = Self { positions: Vec::new(), normals: Vec::new(), triangles: Vec::new() };
        let ring = |k: usize| {
            let a = TAU * (k % n) as f32 / n as f32;
            Vector3::new(a.cos(), a.sin(), 0.0)
        };
        let up = Vector3::new(0.0, 0.0, height);
        // Side: two vertices per ring point, radial normals.
        for k in 0..n {
            let d = ring(k);
            mesh.positions.push(base + d * radius);
            mesh.positions.push(base + d * radius + up);
            mesh.normals.extend([d, d]);
        }
        for k in 0..n as u32 {
            let (a0, a1) = (2 * k, 2 * k + 1);
            let (b0, b1) = (2 * ((k + 1) % n as u32), 2 * ((k + 1) % n as u32) + 1);
            mesh.triangles.push([a0, b0, b1]);
            mesh.triangles.push([a0, b1, a1]);
        }
        // Caps: a centre vertex and a ring with the cap normal.
        for (offset, normal) in [(up, Vector3::z()), (Vector3::zeros(), -Vector3::z())] {
            let centre = mesh.positions.len() as u32;
            mesh.positions.push(base + offset);
            mesh.normals.push(normal);
            for k in 0..n {
                mesh.positions.push(base + ring(k) * radius + offset);
                mesh.normals.push(normal);
            }
            for k in 0..n as u32 {
                let (a, b) = (centre + 1 + k, centre + 1 + (k + 1) % n as u32);
                mesh.triangles.push(if normal.z > 0.0 { [centre, a, b] } else { [centre, b, a] });
            }
        }
        mesh
    }

    /// A horizontal square at height `z` (m), centred on `(cx, cy)` with half side `half` (m),
    /// split into `tiles × tiles` quads (keeps projected coordinates small near the camera),
    /// normal +z.
    pub fn ground_grid(cx: f32, cy: f32, half: f32, z: f32, tiles: usize) -> Self {
        let n = tiles.max(1);
        let step = 2.0 * half / n as f32;
        let quads: Vec<_> = (0..n * n)
            .map(|k| {
                let (x0, y0) = (cx - half + (k % n) as f32 * step, cy - half + (k / n) as f32 * step);
                let c = [(0., 0.), (1., 0.), (1., 1.), (0., 1.)]
                    .map(|(i, j)| Point3::new(x0 + i * step, y0 + j * step, z));
                (c, Vector3::z())
            })
            .collect();
        Self::from_quads(&quads)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cuboid_is_closed_with_its_volume() {
        let m = Mesh::cuboid(Point3::new(1.0, 2.0, 0.0), Vector3::new(2.0, 3.0, 0.5), 0.7);
        assert!(m.is_closed());
        assert!((m.signed_volume() - 3.0).abs() < 1e-5, "{}", m.signed_volume());
    }

    #[test]
    fn cylinder_volume_matches_its_polygon_prism() {
        let (r, h, n) = (0.5f64, 1.2f64, 48);
        let m = Mesh::cylinder(Point3::new(-3.0, 1.0, 0.0), r as f32, h as f32, n);
        assert!(m.is_closed());
        let polygon_area = 0.5 * n as f64 * r * r * (std::f64::consts::TAU / n as f64).sin();
        assert!((m.signed_volume() - polygon_area * h).abs() < 1e-5);
    }

    #[test]
    fn sphere_is_closed_and_close_to_its_volume() {
        let m = Mesh::sphere(Point3::new(0.5, -1.0, 2.0), 0.3, 24);
        assert!(m.is_closed());
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.027;
        assert!((m.signed_volume() / exact - 1.0).abs() < 0.02, "{}", m.signed_volume());
        let moved = m.transformed(&Isometry3::translation(1.0, 0.0, 0.0));
        assert!((moved.signed_volume() - m.signed_volume()).abs() < 1e-5);
    }

    #[test]
    fn open_grid_is_not_closed_and_bad_indices_are_rejected() {
        assert!(!Mesh::ground_grid(0.0, 0.0, 1.0, 0.0, 2).is_closed());
        let err = Mesh::new(vec![Point3::origin()], vec![Vector3::z()], vec![[0, 0, 3]]).unwrap_err();
        assert!(matches!(err, MeshError::IndexOutOfRange { triangle: 0, index: 3, .. }));
        let err = Mesh::new(vec![Point3::new(f32::NAN, 0., 0.)], vec![Vector3::z()], vec![]);
        assert!(matches!(err, Err(MeshError::NonFinite { vertex: 0 })));
    }
}

//! PLY writers (binary little-endian): the dense points and the pile surface mesh.

use std::io::Write;
use std::path::Path;

use crate::error::VolumeError;
use crate::stereo::DensePoint;
use crate::volume::VolumeEstimate;

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), VolumeError> {
    std::fs::File::create(path)
        .and_then(|mut f| f.write_all(bytes))
        .map_err(|source| VolumeError::Write { path: path.display().to_string(), source })
}

fn push_xyz(out: &mut Vec<u8>, p: [f64; 3]) {
    for v in p {
        out.extend_from_slice(&(v as f32).to_le_bytes());
    }
}

/// Writes coloured world points (m) as a binary PLY.
pub fn write_points_ply(path: &Path, points: &[DensePoint]) -> Result<(), VolumeError> {
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\ncomment markerless dense points, world frame, metres\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
        points.len()
    )
    .into_bytes();
    for p in points {
        push_xyz(&mut out, [p.position.x, p.position.y, p.position.z]);
        out.extend_from_slice(&p.colour);
    }
    write_file(path, &out)
}

/// Writes the pile's surface over its footprint (world frame, m) as a binary PLY triangle mesh:
/// one vertex per footprint cell at its (interpolated where unseen) surface height, two
/// triangles per square of four footprint cells.
pub fn write_surface_ply(path: &Path, est: &VolumeEstimate) -> Result<(), VolumeError> {
    let f = &est.field;
    let mut index = vec![u32::MAX; f.height.len()];
    let mut verts = Vec::new();
    for (k, idx) in index.iter_mut().enumerate() {
        if est.region.mask[k] && est.surface[k].is_finite() {
            *idx = verts.len() as u32;
            let [a, b] = f.centre(k);
            let p = est.frame.to_world(a, b, est.surface[k]);
            verts.push([p.x, p.y, p.z]);
        }
    }
    let mut faces = Vec::new();
    for j in 0..f.ny.saturating_sub(1) {
        for i in 0..f.nx.saturating_sub(1) {
            let q = [j * f.nx + i, j * f.nx + i + 1, (j + 1) * f.nx + i + 1, (j + 1) * f.nx + i]
                .map(|k| index[k]);
            if q.iter().all(|&v| v != u32::MAX) {
                faces.push([q[0], q[1], q[2]]);
                faces.push([q[0], q[2], q[3]]);
            }
        }
    }
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\ncomment markerless pile surface, world frame, metres\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        verts.len(),
        faces.len()
    )
    .into_bytes();
    for v in verts {
        push_xyz(&mut out, v);
    }
    for t in faces {
        out.push(3);
        for v in t {
            out.extend_from_slice(&(v as i32).to_le_bytes());
        }
    }
    write_file(path, &out)
}

//! PLY export (ASCII) of a scene's points with colours and, optionally, each registered camera
//! as a wireframe frustum (apex at the centre, image corners at a chosen depth).

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{Vector2, Vector3};

use crate::io::ModelFileError;
use crate::scene::Scene;

/// Frustum colour, RGB.
const FRUSTUM_RGB: [u8; 3] = [255, 40, 40];

/// The PLY text of `scene`: its points, plus, when `frustum_depth` is given (model units),
/// five vertices and eight edges per registered frame.
pub fn to_ply_string(scene: &Scene, frustum_depth: Option<f64>) -> String {
    let mut vertices: Vec<(Vector3<f64>, [u8; 3])> = scene.points.iter().map(|p| (p.xyz, p.colour)).collect();
    let mut edges: Vec<(usize, usize)> = Vec::new();
    if let Some(depth) = frustum_depth {
        for frame in scene.frames.iter().filter(|f| f.registered) {
            let cam = &scene.cameras[frame.camera as usize];
            let world_from_cam = frame.cam_from_world.inverse();
            let (w, h) = (cam.width() as f64 - 0.5, cam.height() as f64 - 0.5);
            let apex = vertices.len();
            vertices.push((world_from_cam.translation, FRUSTUM_RGB));
            for corner in [(-0.5, -0.5), (w, -0.5), (w, h), (-0.5, h)] {
                // Fisheye corners may not unproject; fall back to the optical axis.
                let ray = cam.unproject(&Vector2::new(corner.0, corner.1)).unwrap_or(Vector3::z());
                let point = ray * (depth / ray.z.abs().max(0.1));
                vertices.push((world_from_cam.act(&point), FRUSTUM_RGB));
            }
            for k in 1..=4 {
                edges.push((apex, apex + k));
                edges.push((apex + k, apex + k % 4 + 1));
            }
        }
    }
    let mut s = String::from("ply\nformat ascii 1.0\ncomment markerless sparse model\n");
    let _ = writeln!(s, "element vertex {}", vertices.len());
    s.push_str("property double x\nproperty double y\nproperty double z\n");
    s.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
    if !edges.is_empty() {
        let _ = writeln!(s, "element edge {}", edges.len());
        s.push_str("property int vertex1\nproperty int vertex2\n");
    }
    s.push_str("end_header\n");
    for (v, c) in &vertices {
        let _ = writeln!(s, "{} {} {} {} {} {}", v.x, v.y, v.z, c[0], c[1], c[2]);
    }
    for (a, b) in &edges {
        let _ = writeln!(s, "{a} {b}");
    }
    s
}

/// Writes [`to_ply_string`] to `path`.
pub fn export(scene: &Scene, path: &Path, frustum_depth: Option<f64>) -> Result<(), ModelFileError> {
    crate::io::write(path, to_ply_string(scene, frustum_depth).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::tests::sample_scene;

    #[test]
    fn points_and_frusta_are_written() {
        let scene = sample_scene();
        let text = to_ply_string(&scene, Some(0.5));
        let n_cams = scene.num_registered();
        assert!(text.contains(&format!("element vertex {}", scene.points.len() + 5 * n_cams)));
        assert!(text.contains(&format!("element edge {}", 8 * n_cams)));
        let body: Vec<&str> = text.split("end_header\n").nth(1).unwrap().lines().collect();
        let first: Vec<f64> = body[0].split(' ').map(|t| t.parse().unwrap()).collect();
        assert!(
            (first[2] - scene.points[0].xyz.z).abs() < 1e-12 && first[3] == scene.points[0].colour[0] as f64
        );
        // Frustum apex of the second registered frame is its camera centre.
        let apex: Vec<f64> = body[scene.points.len() + 5].split(' ').map(|t| t.parse().unwrap()).collect();
        let c = scene.frames[1].cam_from_world.centre();
        assert!((Vector3::new(apex[0], apex[1], apex[2]) - c).norm() < 1e-12);
        // Corners lie at the requested depth in the camera frame.
        let corner: Vec<f64> = body[scene.points.len() + 1].split(' ').map(|t| t.parse().unwrap()).collect();
        let depth = scene.frames[0].cam_from_world.act(&Vector3::new(corner[0], corner[1], corner[2])).z;
        assert!((depth - 0.5).abs() < 1e-9);
        assert!(!to_ply_string(&scene, None).contains("element edge"));
    }
}

//! The TV map's landmarks with ORB descriptors for relocalisation: ORB keypoints are detected
//! in every TV keyframe, and each one within a pixel and a half of a keypoint that observes a
//! point gives that point a descriptor.

use markerless_features::{orb, BinaryDescriptor, OrbParams};
use markerless_image::GrayImage;
use markerless_sfm::Scene;

/// A map point and the ORB descriptors of its images.
#[derive(Clone, Debug, PartialEq)]
pub struct Landmark {
    /// Index into the TV model's points (`MAP/tv/points3D.txt`, in order).
    pub point: u32,
    /// Position, map frame and units.
    pub xyz: [f64; 3],
    /// One descriptor per keyframe that described it.
    pub descriptors: Vec<BinaryDescriptor>,
}

/// Largest distance between an ORB keypoint and a tracked keypoint it describes, pixels.
const MATCH_RADIUS_PX: f32 = 1.5;

/// The described landmarks of `scene` (the TV keyframe model) from its keyframes' pictures,
/// keyed by frame index.
pub fn describe_landmarks(scene: &Scene, keyframes: &[(u32, GrayImage)]) -> Vec<Landmark> {
    let params = OrbParams { max_features: 2000, ..OrbParams::default() };
    let mut descriptors: Vec<Vec<BinaryDescriptor>> = vec![Vec::new(); scene.points.len()];
    for frame in &scene.frames {
        let Some((_, img)) = keyframes.iter().find(|(k, _)| *k == frame.index) else { continue };
        let Ok(features) = orb(&img.to_f32(), &params) else { continue };
        let observed: Vec<(f32, f32, u32)> =
            frame.keypoints.iter().filter_map(|k| Some((k.xy.x as f32, k.xy.y as f32, k.point?))).collect();
        for (kp, d) in features.keypoints.iter().zip(&features.descriptors) {
            let nearest = observed
                .iter()
                .map(|&(x, y, p)| ((x - kp.x).hypot(y - kp.y), p))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((_, p)) = nearest.filter(|(dist, _)| *dist <= MATCH_RADIUS_PX) {
                descriptors[p as usize].push(*d);
            }
        }
    }
    descriptors
        .into_iter()
        .enumerate()
        .filter(|(_, d)| !d.is_empty())
        .map(|(i, d)| {
            let x = scene.points[i].xyz;
            Landmark { point: i as u32, xyz: [x.x, x.y, x.z], descriptors: d }
        })
        .collect()
}

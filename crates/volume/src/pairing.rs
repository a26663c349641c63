//! Which keyframes get a depth map (references spread along the walk) and which keyframes each
//! reference is matched against (stereo partners at a useful triangulation angle).

use markerless_geom::Se3;
use nalgebra::{Point3, Vector3};

/// Where a keyframe is and what it looks at, in the world frame (m).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Viewpoint {
    /// Camera centre.
    pub centre: Point3<f64>,
    /// Optical axis (unit).
    pub axis: Vector3<f64>,
    /// Camera x axis (unit), to tell left from right.
    pub right: Vector3<f64>,
    /// A point the keyframe sees: along the axis at the median range of its sparse points,
    /// `None` when it sees too few.
    pub look_at: Option<Point3<f64>>,
}

impl Viewpoint {
    /// The viewpoint of a pose with median scene range `range` (m).
    pub fn new(cam_from_world: &Se3, range: Option<f64>) -> Self {
        let world_from_cam = cam_from_world.inverse();
        let centre = world_from_cam * Point3::origin();
        let axis = world_from_cam.rotation * Vector3::z();
        let right = world_from_cam.rotation * Vector3::x();
        Self { centre, axis, right, look_at: range.map(|r| centre + axis * r) }
    }
}

/// `count` keyframe indices spread evenly over `0..n` (all of them when `n <= count`).
pub(crate) fn spread_indices(n: usize, count: usize) -> Vec<usize> {
    if n <= count {
        return (0..n).collect();
    }
    let mut idx: Vec<usize> = (0..count).map(|k| (k * n + n / (2 * count)) / count).collect();
    idx.dedup();
    idx
}

/// Up to `k` stereo partners of reference `r` among `views`: keyframes seeing the reference's
/// look-at point at a triangulation angle near `target_rad` (within `[0.35, 3]·target`), with
/// optical axes within 45° of the reference's; the best one on each side (left/right of the
/// reference camera) first, then the next best overall.
pub(crate) fn stereo_partners(views: &[Viewpoint], r: usize, k: usize, target_rad: f64) -> Vec<usize> {
    let rv = &views[r];
    let Some(p) = rv.look_at else { return Vec::new() };
    let to_ref = (rv.centre - p).normalize();
    let mut cands: Vec<(f64, bool, usize)> = views
        .iter()
        .enumerate()
        .filter(|&(j, v)| j != r && v.axis.dot(&rv.axis) > 45f64.to_radians().cos())
        .filter_map(|(j, v)| {
            let to_j = v.centre - p;
            let angle = to_ref.dot(&to_j.normalize()).clamp(-1.0, 1.0).acos();
            let ok = angle > 0.35 * target_rad && angle < 3.0 * target_rad;
            ok.then(|| ((angle / target_rad).ln().abs(), (v.centre - rv.centre).dot(&rv.right) > 0.0, j))
        })
        .collect();
    cands.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out = Vec::with_capacity(k);
    for side in [true, false] {
        if let Some(c) = cands.iter().find(|c| c.1 == side) {
            if out.len() < k {
                out.push(c.2);
            }
        }
    }
    for c in &cands {
        if out.len() >= k {
            break;
        }
        if !out.contains(&c.2) {
            out.push(c.2);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    /// Keyframes on a circle of radius 6 m at 1.6 m height, looking at the origin.
    fn circle(n: usize) -> Vec<Viewpoint> {
        (0..n)
            .map(|i| {
                let t = i as f64 * std::f64::consts::TAU / n as f64;
                let c = Point3::new(6.0 * t.cos(), 6.0 * t.sin(), 1.6);
                let fwd = (Point3::origin() - c).normalize();
                let rot = UnitQuaternion::face_towards(&fwd, &Vector3::z());
                // face_towards gives world_from_cam with camera +z along fwd.
                let world_from_cam = Se3::new(rot, c.coords);
                Viewpoint::new(&world_from_cam.inverse(), Some((Point3::origin() - c).norm()))
            })
            .collect()
    }

    #[test]
    fn spread_indices_cover_the_walk_evenly() {
        assert_eq!(spread_indices(5, 8), vec![0, 1, 2, 3, 4]);
        let idx = spread_indices(200, 32);
        assert_eq!(idx.len(), 32);
        let gaps: Vec<usize> = idx.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(gaps.iter().all(|&g| g == 6 || g == 7), "{gaps:?}");
        assert!(idx[0] <= 3 && idx[31] >= 193, "{idx:?}");
    }

    #[test]
    fn partners_sit_on_both_sides_at_the_target_angle() {
        let views = circle(180);
        let target = 10f64.to_radians();
        let p = stereo_partners(&views, 50, 2, target);
        // Seen from the origin, keyframes are 2° apart, so the best partners are 5 steps away.
        let mut d: Vec<i64> = p.iter().map(|&j| j as i64 - 50).collect();
        d.sort();
        assert_eq!(d, vec![-5, 5]);
        assert!(stereo_partners(&views, 50, 3, target).len() == 3);
    }
}

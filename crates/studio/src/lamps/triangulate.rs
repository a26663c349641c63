//! Lamps from rays: in turn, the point that the most rays of different frames pass close to
//! (RANSAC over ray pairs), refined on the angular errors of its rays, until no further point
//! is seen from enough frames. A reflection or a bright poster does not stay at one point as
//! the camera moves, so it gathers no consensus.

use std::collections::HashMap;

use markerless_geom::robust::{ransac, Estimator, RansacOptions};
use markerless_geom::triangulate::{angular_error, triangulate_midpoint, triangulate_multiview};
use markerless_geom::Se3;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// A ray towards a bright spot, in the map frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// The frame it was seen in.
    pub frame: u32,
    /// The camera's `cam_from_world` (map frame).
    pub cam_from_world: Se3,
    /// Unit bearing of the spot, camera frame.
    pub bearing: Vector3<f64>,
}

/// A triangulated lamp.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lamp {
    /// Position, map frame and units.
    pub position: [f64; 3],
    /// Frames whose spot agrees with it.
    pub observations: usize,
    /// Standard deviation of the position (root of the covariance's largest eigenvalue), map
    /// units.
    pub std: f64,
    /// RMS angular error of its rays, degrees.
    pub rms_deg: f64,
    /// Share of the frames looking towards it (see [`LampOptions::min_seen_share`]) that saw it.
    pub seen_share: f64,
}

/// Settings of the lamp triangulation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LampOptions {
    /// A ray agrees with a point within this angle, degrees.
    pub threshold_deg: f64,
    /// Fewest frames that must see a lamp.
    pub min_views: usize,
    /// Smallest angle between the farthest-apart rays of a lamp, degrees.
    pub min_parallax_deg: f64,
    /// Fewest of the frames that look towards a lamp (within `field_deg` of the optical axis)
    /// that must see it: a lamp shines in nearly every frame it is in, a glint or a poster's
    /// corner in few.
    pub min_seen_share: f64,
    /// Half field of view counted for `min_seen_share`, degrees from the optical axis.
    pub field_deg: f64,
    /// A lamp hangs in front of the surfaces behind it: the reconstructed points seen around
    /// its direction must lie at least this share farther than the lamp, or it is a bright spot
    /// on a surface (a lit patch of wall, a white poster).
    pub min_depth_gap: f64,
    /// Seed of the RANSAC.
    pub seed: u64,
}

impl Default for LampOptions {
    fn default() -> Self {
        Self {
            threshold_deg: 0.5,
            min_views: 8,
            min_parallax_deg: 3.0,
            min_seen_share: 0.5,
            field_deg: 89.0,
            min_depth_gap: 0.1,
            seed: 0,
        }
    }
}

/// Point from two rays (their midpoint); residual: the angle between a ray and the point,
/// radians.
struct RaysEstimator<'a> {
    rays: &'a [Ray],
}

impl Estimator for RaysEstimator<'_> {
    type Model = Vector3<f64>;

    fn sample_size(&self) -> usize {
        2
    }

    fn num_data(&self) -> usize {
        self.rays.len()
    }

    fn solve_minimal(&self, sample: &[usize], models: &mut Vec<Self::Model>) {
        let (a, b) = (&self.rays[sample[0]], &self.rays[sample[1]]);
        if a.frame != b.frame {
            models.extend(
                triangulate_midpoint(&a.cam_from_world, &a.bearing, &b.cam_from_world, &b.bearing).ok(),
            );
        }
    }

    fn residual(&self, x: &Self::Model, i: usize) -> f64 {
        let r = &self.rays[i];
        if r.cam_from_world.act(x).dot(&r.bearing) <= 0.0 {
            return f64::INFINITY;
        }
        angular_error(&r.cam_from_world, &r.bearing, x).powi(2)
    }

    fn refine(&self, _: &Self::Model, inliers: &[usize]) -> Option<Self::Model> {
        let (poses, bearings): (Vec<Se3>, Vec<Vector3<f64>>) =
            inliers.iter().map(|&i| (self.rays[i].cam_from_world, self.rays[i].bearing)).unzip();
        triangulate_multiview(&poses, &bearings).ok()
    }
}

/// The lamps the `rays` agree on, most observed first; `views` are the `cam_from_world` poses
/// of every frame searched for spots and `surface` the reconstructed points those frames see
/// (all in the map frame).
pub fn triangulate_lamps(
    rays: &[Ray],
    views: &[Se3],
    surface: &[Vector3<f64>],
    options: &LampOptions,
) -> Vec<Lamp> {
    let cos_field = options.field_deg.to_radians().cos();
    let facing = |x: &Vector3<f64>| views.iter().filter(|v| v.act(x).normalize().z >= cos_field).count();
    let mut left: Vec<Ray> = rays.to_vec();
    let mut lamps = Vec::new();
    let threshold = options.threshold_deg.to_radians();
    while left.len() >= options.min_views {
        let estimator = RaysEstimator { rays: &left };
        let ransac_options = RansacOptions {
            threshold,
            seed: options.seed ^ lamps.len() as u64,
            min_inliers: options.min_views,
            ..RansacOptions::default()
        };
        let Ok(found) = ransac(&estimator, &ransac_options) else { break };
        let inliers = one_per_frame(&estimator, &found.model, &found.inliers);
        if inliers.len() < options.min_views {
            break;
        }
        let used: Vec<Ray> = inliers.iter().map(|&i| left[i]).collect();
        let x = found.model;
        let seen_share = used.len() as f64 / facing(&x).max(1) as f64;
        tracing::debug!(?x, views = used.len(), seen_share, "lamp candidate");
        let on_surface = depth_gap(&used, surface, &x).is_some_and(|gap| gap < options.min_depth_gap);
        if parallax(&used, &x) >= options.min_parallax_deg.to_radians()
            && seen_share >= options.min_seen_share
            && !on_surface
        {
            lamps.push(Lamp { seen_share, ..lamp(&used, &x) });
        }
        let mut taken = vec![false; left.len()];
        for &i in &found.inliers {
            taken[i] = true;
        }
        let mut flags = taken.iter();
        left.retain(|_| !*flags.next().expect("one flag per ray"));
    }
    lamps
}

/// Of the inliers, the one closest to the point in each frame.
fn one_per_frame(estimator: &RaysEstimator, x: &Vector3<f64>, inliers: &[usize]) -> Vec<usize> {
    let mut best: HashMap<u32, (usize, f64)> = HashMap::new();
    for &i in inliers {
        let r = estimator.residual(x, i);
        let e = best.entry(estimator.rays[i].frame).or_insert((i, r));
        if r < e.1 {
            *e = (i, r);
        }
    }
    let mut kept: Vec<usize> = best.into_values().map(|(i, _)| i).collect();
    kept.sort_unstable();
    kept
}

/// How much farther than `x` the surfaces around it lie, as a share of its distance: per ray
/// (up to 12 of them), the median over the surface points seen between 4° and 10° from its
/// direction (outside a bulb's own outline, inside the patch of wall a lit spot would lie on),
/// then the median over the rays; `None` when no surface point lies in those directions.
fn depth_gap(rays: &[Ray], surface: &[Vector3<f64>], x: &Vector3<f64>) -> Option<f64> {
    let (cos_inner, cos_outer) = (4f64.to_radians().cos(), 10f64.to_radians().cos());
    let step = rays.len().div_ceil(12).max(1);
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied()
    };
    let gaps: Vec<f64> = rays
        .iter()
        .step_by(step)
        .filter_map(|r| {
            let c = r.cam_from_world.centre();
            let (dir, range) = ((x - c).normalize(), (x - c).norm());
            median(
                surface
                    .iter()
                    .map(|p| p - c)
                    .filter(|v| {
                        let cos = v.dot(&dir) / v.norm();
                        cos <= cos_inner && cos >= cos_outer
                    })
                    .map(|v| v.norm() / range - 1.0)
                    .collect(),
            )
        })
        .collect();
    median(gaps)
}

/// Largest angle at `x` between two of the rays' camera centres, radians.
fn parallax(rays: &[Ray], x: &Vector3<f64>) -> f64 {
    let dirs: Vec<Vector3<f64>> = rays.iter().map(|r| (r.cam_from_world.centre() - x).normalize()).collect();
    let mut widest: f64 = 0.0;
    for (i, a) in dirs.iter().enumerate() {
        for b in &dirs[i + 1..] {
            widest = widest.max(a.dot(b).clamp(-1.0, 1.0).acos());
        }
    }
    widest
}

/// A lamp at `x` with the statistics of its `rays`: the position covariance is
/// `σ² (Σ (I − d dᵀ) / ρ²)⁻¹` with `d` the ray direction, `ρ` the range and `σ` the RMS angular
/// error.
fn lamp(rays: &[Ray], x: &Vector3<f64>) -> Lamp {
    let errors: Vec<f64> = rays.iter().map(|r| angular_error(&r.cam_from_world, &r.bearing, x)).collect();
    let n = errors.len() as f64;
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
    let sigma2 = errors.iter().map(|e| e * e).sum::<f64>() / (2.0 * n - 3.0).max(1.0);
    let mut info = Matrix3::zeros();
    for r in rays {
        let v = x - r.cam_from_world.centre();
        let rho2 = v.norm_squared();
        let d = v / rho2.sqrt();
        info += (Matrix3::identity() - d * d.transpose()) / rho2;
    }
    let std = info
        .try_inverse()
        .map(|c| (sigma2 * c.symmetric_eigenvalues().max()).sqrt())
        .unwrap_or(f64::INFINITY);
    Lamp {
        position: [x.x, x.y, x.z],
        observations: rays.len(),
        std,
        rms_deg: rms.to_degrees(),
        seen_share: 1.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn two_lamps_among_glints_and_a_lit_wall_are_found_to_a_millimetre() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let lamps = [Vector3::new(1.0, 0.5, 2.5), Vector3::new(-1.5, 1.0, 2.7)];
        let noise = 0.05f64.to_radians();
        let mut rays = Vec::new();
        for frame in 0..60u32 {
            let t = frame as f64 * 0.1;
            let r = UnitQuaternion::from_euler_angles(3.1 + 0.1 * t.sin(), 0.05 * t, 0.3 * t);
            let c = Vector3::new(1.5 * (0.4 * t).cos(), 1.0 * (0.4 * t).sin(), 1.2);
            let pose = Se3::new(r, -(r * c));
            let mut see = |x: Vector3<f64>| {
                let b = pose.act(&x).normalize();
                let jitter = Vector3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                );
                rays.push(Ray { frame, cam_from_world: pose, bearing: (b + jitter * noise).normalize() });
            };
            lamps.iter().for_each(|&l| see(l));
            // A glint on a curved shiny surface above: it slides as the camera moves.
            see(Vector3::new(0.3 * c.y, -0.4 * c.x, 2.0));
            // A saturated patch of the wall x = 3: a fixed point, but on a surface.
            see(Vector3::new(3.0, 0.5, 2.0));
        }
        // The reconstructed ceiling (z = 3.5) and wall (x = 3) on a 10-cm grid.
        let grid =
            || (0..60).flat_map(|i| (0..60).map(move |j| (-3.0 + 0.1 * i as f64, -3.0 + 0.1 * j as f64)));
        let surface: Vec<Vector3<f64>> = grid()
            .map(|(a, b)| Vector3::new(a, b, 3.5))
            .chain(grid().map(|(a, b)| Vector3::new(3.0, a, b + 3.0)))
            .collect();
        let views: Vec<Se3> = rays.iter().step_by(4).map(|r| r.cam_from_world).collect();
        let found = triangulate_lamps(&rays, &views, &surface, &LampOptions::default());
        assert_eq!(found.len(), 2, "{found:?}");
        for l in &found {
            let p = Vector3::from(l.position);
            let err = lamps.iter().map(|t| (t - p).norm()).fold(f64::INFINITY, f64::min);
            assert!(err < 0.003 && l.std < 0.003 && l.observations == 60, "{l:?}: {err}");
        }
    }
}

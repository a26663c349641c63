//! The offset between the TV and fisheye clocks from the rotation angles of consecutive frames
//! (which a rigid rig shares whatever its mounting): the mean absolute difference between each
//! fisheye frame pair's angle and the TV camera's angle over the same interval (TV poses
//! interpolated at the shifted times) is minimised over every offset of the overlap, then
//! refined below a frame.

use markerless_geom::{golden_section, rotation_distance};
use serde::Serialize;

use crate::error::StudioError;
use crate::trajectory::Trajectory;

/// Found `t_tv = t_fisheye + offset_s` and how well it fits.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TimeAlignment {
    /// Offset, seconds: `t_tv = t_fisheye + offset_s`.
    pub offset_s: f64,
    /// Mean absolute difference of the paired rotation angles at the offset, degrees.
    pub residual_deg: f64,
    /// Fisheye frame pairs compared.
    pub pairs: usize,
    /// Mean rotation angle of a fisheye frame pair, degrees (how much the rig turned).
    pub mean_rotation_deg: f64,
    /// Cost at the best offset over the cost at the best offset more than two fisheye frames
    /// away (below 0.5: a distinct minimum).
    pub ambiguity: f64,
}

impl TimeAlignment {
    /// Why the offset may be wrong, if it may be.
    pub fn warning(&self) -> Option<String> {
        if self.ambiguity > 0.5 {
            Some(format!(
                "the time offset {:.3} s is not distinct (cost {:.0} % of the next candidate): the cameras turned too little or too evenly; film the learn sequence with more varied rotation",
                self.offset_s,
                100.0 * self.ambiguity
            ))
        } else {
            None
        }
    }
}

/// Settings of the search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeAlignOptions {
    /// Fewest fisheye frame pairs an offset must compare.
    pub min_pairs: usize,
    /// Fewest shared seconds of the two streams for an offset to be considered.
    pub min_overlap_s: f64,
}

impl Default for TimeAlignOptions {
    fn default() -> Self {
        Self { min_pairs: 10, min_overlap_s: 3.0 }
    }
}

/// One fisheye frame pair: its times (fisheye clock) and rotation angle (radians).
struct Pair {
    t0: f64,
    t1: f64,
    angle: f64,
}

/// The rotation angle of each pair of consecutive fisheye frames (at most `1.5 period` apart).
fn angle_pairs(fisheye: &Trajectory, period: f64) -> Vec<Pair> {
    fisheye
        .frames()
        .windows(2)
        .filter(|w| w[1].t - w[0].t <= 1.5 * period)
        .map(|w| Pair {
            t0: w[0].t,
            t1: w[1].t,
            angle: rotation_distance(&w[0].cam_from_world.rotation, &w[1].cam_from_world.rotation),
        })
        .collect()
}

/// Mean |angle difference| between the fisheye `pairs` and the TV camera over the same
/// intervals shifted by `offset` (TV poses interpolated across gaps up to `tv_gap`), and the
/// number of pairs compared.
fn mean_difference(tv: &Trajectory, pairs: &[Pair], offset: f64, tv_gap: f64) -> (f64, usize) {
    let (mut sum, mut n) = (0.0, 0);
    for p in pairs {
        if let (Some(a), Some(b)) = (tv.at(p.t0 + offset, tv_gap), tv.at(p.t1 + offset, tv_gap)) {
            sum += (rotation_distance(&a.rotation, &b.rotation) - p.angle).abs();
            n += 1;
        }
    }
    (if n > 0 { sum / n as f64 } else { f64::INFINITY }, n)
}

impl TimeAlignment {
    /// The same alignment moved to `offset_s` (refined by other means), with its residual
    /// there.
    pub fn moved_to(&self, offset_s: f64, tv: &Trajectory, fisheye: &Trajectory) -> TimeAlignment {
        let (Some(tv_dt), Some(fish_dt)) = (tv.median_period(), fisheye.median_period()) else {
            return *self;
        };
        let (residual, pairs) = mean_difference(tv, &angle_pairs(fisheye, fish_dt), offset_s, 2.5 * tv_dt);
        TimeAlignment { offset_s, residual_deg: residual.to_degrees(), pairs, ..*self }
    }
}

/// Finds `t_tv = t_fisheye + offset` from the two trajectories (each on its own clock).
pub fn align_time(
    tv: &Trajectory,
    fisheye: &Trajectory,
    options: &TimeAlignOptions,
) -> Result<TimeAlignment, StudioError> {
    let fail = |s: String| Err(StudioError::TimeAlignment(s));
    let (Some(tv_dt), Some(fish_dt)) = (tv.median_period(), fisheye.median_period()) else {
        return fail("a stream has fewer than two posed frames".into());
    };
    let pairs = angle_pairs(fisheye, fish_dt);
    let cost = |offset: f64| mean_difference(tv, &pairs, offset, 2.5 * tv_dt);
    let (Some((tv0, tv1)), Some((f0, f1))) = (tv.span(), fisheye.span()) else {
        return fail("a stream has no posed frame".into());
    };
    let min_pairs = options.min_pairs.max(2);
    let step = 0.5 * tv_dt.min(fish_dt);
    let (lo, hi) = (tv0 - f1 + options.min_overlap_s, tv1 - f0 - options.min_overlap_s);
    if lo > hi {
        return fail(format!(
            "the streams span {:.1} s (TV) and {:.1} s (fisheye): less than {:.1} s can overlap",
            tv1 - tv0,
            f1 - f0,
            options.min_overlap_s
        ));
    }
    let samples: Vec<(f64, f64)> = (0..=((hi - lo) / step).ceil() as usize)
        .map(|i| lo + i as f64 * step)
        .filter_map(|o| {
            let (c, n) = cost(o);
            (n >= min_pairs).then_some((o, c))
        })
        .collect();
    let Some(&(coarse, _)) = samples.iter().min_by(|a, b| a.1.total_cmp(&b.1)) else {
        return fail(format!("no offset pairs {min_pairs} posed fisheye frame pairs with posed TV frames"));
    };
    let offset = golden_section(|o| cost(o).0, coarse - step, coarse + step, 1e-5);
    let (residual, n) = cost(offset);
    let runner_up = samples
        .iter()
        .filter(|(o, _)| (o - offset).abs() > 2.0 * fish_dt)
        .map(|&(_, c)| c)
        .fold(f64::INFINITY, f64::min);
    let mean_rotation = pairs.iter().map(|p| p.angle).sum::<f64>() / pairs.len().max(1) as f64;
    let alignment = TimeAlignment {
        offset_s: offset,
        residual_deg: residual.to_degrees(),
        pairs: n,
        mean_rotation_deg: mean_rotation.to_degrees(),
        ambiguity: if runner_up.is_finite() { residual / runner_up } else { 0.0 },
    };
    tracing::info!(
        offset_s = alignment.offset_s,
        residual_deg = alignment.residual_deg,
        pairs = n,
        ambiguity = alignment.ambiguity,
        "fisheye time offset"
    );
    Ok(alignment)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::PosedFrame;
    use markerless_geom::Se3;
    use nalgebra::{UnitQuaternion, Vector3};

    /// A rig turning irregularly: the TV camera's orientation at time `t` (s, TV clock).
    fn orientation(t: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_euler_angles(
            0.3 * (1.3 * t).sin(),
            0.5 * (0.7 * t).sin() + 0.1 * t,
            0.2 * (2.1 * t).cos(),
        )
    }

    fn trajectory(rate: f64, seconds: f64, start: f64, mount: UnitQuaternion<f64>) -> Trajectory {
        Trajectory::new(
            (0..(rate * seconds) as u32)
                .map(|i| {
                    let t = i as f64 / rate;
                    let r = mount * orientation(t + start);
                    PosedFrame { frame: i, t, cam_from_world: Se3::new(r, Vector3::zeros()) }
                })
                .collect(),
        )
    }

    #[test]
    fn finds_the_offset_between_25_and_10_hz_streams_below_a_millisecond() {
        let tv = trajectory(25.0, 15.0, 0.0, UnitQuaternion::identity());
        // The fisheye starts 1.37 s after the TV, mounted turned by 90° and 2°.
        let mount = UnitQuaternion::from_euler_angles(1.57, 0.03, 0.01);
        let fisheye = trajectory(10.0, 12.0, 1.37, mount);
        let found = align_time(&tv, &fisheye, &TimeAlignOptions::default()).unwrap();
        assert!((found.offset_s - 1.37).abs() < 1e-3, "{found:?}");
        assert!(found.residual_deg < 0.01 && found.ambiguity < 0.5, "{found:?}");
        assert!(found.warning().is_none());
    }

    #[test]
    fn a_rig_turning_at_a_constant_rate_is_ambiguous() {
        let spin = |rate: f64, seconds: f64, start: f64| {
            Trajectory::new(
                (0..(rate * seconds) as u32)
                    .map(|i| {
                        let t = i as f64 / rate + start;
                        let r = UnitQuaternion::from_euler_angles(0.0, 0.2 * t, 0.0);
                        PosedFrame {
                            frame: i,
                            t: i as f64 / rate,
                            cam_from_world: Se3::new(r, Vector3::zeros()),
                        }
                    })
                    .collect(),
            )
        };
        let found = align_time(&spin(25.0, 15.0, 0.0), &spin(10.0, 12.0, 1.0), &TimeAlignOptions::default());
        assert!(found.unwrap().warning().is_some());
    }
}

//! `map.bin`: the bulk of a map in the project's binary container (magic `MLSTUDIO`,
//! version 1): the TV and fisheye trajectories (`u32` count, then per frame `u32` index, `f64`
//! time, `f64 × 4` cam_from_world quaternion `w, x, y, z`, `f64 × 3` translation) and the
//! landmarks (`u32` count, then per landmark `u32` point index, `f64 × 3` position, `u32`
//! descriptor count, 32 bytes per descriptor).

use std::path::Path;

use markerless_container::{ContainerError, Format, Reader, Writer};
use markerless_geom::Se3;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::{Landmark, StudioMap};
use crate::error::StudioError;
use crate::trajectory::{PosedFrame, Trajectory};

/// The `map.bin` format.
pub const FORMAT: Format =
    Format { name: "map.bin", magic: b"MLSTUDIO", version: 1, remedy: "re-run `markerless learn`" };

/// Bytes of one trajectory frame.
const FRAME_BYTES: usize = 4 + 8 + 8 * 7;
/// Fewest bytes of one landmark.
const LANDMARK_BYTES: usize = 4 + 8 * 3 + 4;

/// The parts of a map that `map.bin` holds.
pub struct Body {
    /// Every posed TV frame.
    pub tv_trajectory: Trajectory,
    /// Every posed fisheye frame.
    pub fisheye_trajectory: Trajectory,
    /// The TV landmarks with descriptors.
    pub landmarks: Vec<Landmark>,
}

/// The `map.bin` bytes of `map`.
pub fn encode(map: &StudioMap) -> Vec<u8> {
    let mut w = FORMAT.writer(1 << 16);
    for trajectory in [&map.tv_trajectory, &map.fisheye_trajectory] {
        write_trajectory(&mut w, trajectory);
    }
    w.u32(map.landmarks.len() as u32);
    for l in &map.landmarks {
        w.u32(l.point);
        l.xyz.iter().for_each(|&v| w.f64(v));
        w.u32(l.descriptors.len() as u32);
        for d in &l.descriptors {
            d.iter().for_each(|&word| w.u64(word));
        }
    }
    w.finish()
}

fn write_trajectory(w: &mut Writer, trajectory: &Trajectory) {
    w.u32(trajectory.frames().len() as u32);
    for f in trajectory.frames() {
        w.u32(f.frame);
        w.f64(f.t);
        let q = f.cam_from_world.rotation.into_inner();
        [q.w, q.i, q.j, q.k].iter().for_each(|&v| w.f64(v));
        f.cam_from_world.translation.iter().for_each(|&v| w.f64(v));
    }
}

/// Decodes `map.bin` bytes read from `path`.
pub fn decode(bytes: &[u8], path: &Path) -> Result<Body, StudioError> {
    let body =
        decode_body(bytes).map_err(|source| StudioError::MapContainer { path: path.to_owned(), source })?;
    let bad_pose =
        [&body.tv_trajectory, &body.fisheye_trajectory].into_iter().flat_map(|t| t.frames()).find(|f| {
            let q = f.cam_from_world.rotation.into_inner();
            !((q.norm() - 1.0).abs() < 1e-9 && f.cam_from_world.translation.iter().all(|v| v.is_finite()))
        });
    let bad_point = body.landmarks.iter().find(|l| !l.xyz.iter().all(|v| v.is_finite()));
    let reason = match (bad_pose, bad_point) {
        (Some(f), _) => {
            format!("frame {} has an invalid pose (not a unit quaternion or not finite)", f.frame)
        }
        (_, Some(l)) => format!("landmark of point {} is not finite", l.point),
        _ => return Ok(body),
    };
    Err(StudioError::MapFile {
        path: path.to_owned(),
        reason: format!("{reason}; re-run `markerless learn`"),
    })
}

fn decode_body(bytes: &[u8]) -> Result<Body, ContainerError> {
    let mut r = FORMAT.open(bytes)?;
    let tv_trajectory = read_trajectory(&mut r)?;
    let fisheye_trajectory = read_trajectory(&mut r)?;
    let n = r.count_u32(LANDMARK_BYTES, "landmark count")?;
    let mut landmarks = Vec::with_capacity(n);
    for _ in 0..n {
        let point = r.u32("landmark point")?;
        let xyz = [r.f64("landmark x")?, r.f64("landmark y")?, r.f64("landmark z")?];
        let count = r.count_u32(32, "descriptor count")?;
        let descriptors = (0..count)
            .map(|_| {
                Ok([r.u64("descriptor")?, r.u64("descriptor")?, r.u64("descriptor")?, r.u64("descriptor")?])
            })
            .collect::<Result<Vec<_>, ContainerError>>()?;
        landmarks.push(Landmark { point, xyz, descriptors });
    }
    r.finish("landmarks")?;
    Ok(Body { tv_trajectory, fisheye_trajectory, landmarks })
}

fn read_trajectory(r: &mut Reader) -> Result<Trajectory, ContainerError> {
    let n = r.count_u32(FRAME_BYTES, "frame count")?;
    let mut frames = Vec::with_capacity(n);
    for _ in 0..n {
        let frame = r.u32("frame index")?;
        let t = r.f64("frame time")?;
        let q = [r.f64("qw")?, r.f64("qx")?, r.f64("qy")?, r.f64("qz")?];
        let translation = Vector3::new(r.f64("tx")?, r.f64("ty")?, r.f64("tz")?);
        let rotation = UnitQuaternion::new_unchecked(Quaternion::new(q[0], q[1], q[2], q[3]));
        frames.push(PosedFrame { frame, t, cam_from_world: Se3::new(rotation, translation) });
    }
    Ok(Trajectory::new(frames))
}

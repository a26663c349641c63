//! FreeD camera tracking out: each pose as a D1 packet over UDP, in the studio frame of the
//! placed object, as virtual-studio renderers and tracking receivers expect it.
//!
//! The D1 message (29 bytes, big-endian 24-bit two's complement fields): `0xD1`, camera id,
//! pan, tilt, roll (degrees × 32768), X, Y, height Z (millimetres × 64), zoom, focus (unsigned
//! 24-bit lens encoder values), 16 spare bits, and a checksum making the sum of all 29 bytes
//! 0x40 modulo 256.
//!
//! Studio frame: the object's frame (origin at its bottom centre, x its forward direction, z up
//! along the plane normal), in metres (one map unit is a metre when the map is not metric).
//! Angles of the camera's optical axis `d` and right axis `r` in that frame: pan is the angle
//! from +Y to `d`'s horizontal part, positive turning towards +X (clockwise seen from above);
//! tilt is `d`'s elevation, positive up; roll turns `r` about `d`, positive clockwise seen from
//! behind the camera.

use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};

use markerless_geom::Se3;
use nalgebra::{UnitQuaternion, Vector3};

use crate::error::StudioError;
use crate::map::StudioMap;

/// Bytes of a D1 message.
pub const D1_LEN: usize = 29;
/// Units of a FreeD angle per degree.
const ANGLE_UNITS: f64 = 32768.0;
/// Units of a FreeD position per millimetre.
const POSITION_UNITS: f64 = 64.0;

/// A camera pose as FreeD carries it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FreedPose {
    /// Pan, tilt and roll, degrees.
    pub pan_tilt_roll_deg: [f64; 3],
    /// Camera centre X, Y, Z in the studio frame, millimetres.
    pub position_mm: [f64; 3],
}

impl FreedPose {
    /// The pose of a camera with `studio_from_cam` rotation (camera axes x right, y down, z
    /// forward) centred at `centre_m` (studio frame, metres).
    pub fn new(studio_from_cam: &UnitQuaternion<f64>, centre_m: &Vector3<f64>) -> Self {
        let d = studio_from_cam * Vector3::z();
        let r = studio_from_cam * Vector3::x();
        let pan = d.x.atan2(d.y);
        let tilt = d.z.clamp(-1.0, 1.0).asin();
        // The right axis of the same camera unrolled: horizontal, perpendicular to d.
        let level = Vector3::new(d.y, -d.x, 0.0);
        let roll = if level.norm() < 1e-12 {
            0.0 // looking straight up or down: the roll is the pan's, report it there
        } else {
            let level = level.normalize();
            d.dot(&level.cross(&r)).atan2(level.dot(&r))
        };
        Self {
            pan_tilt_roll_deg: [pan, tilt, roll].map(f64::to_degrees),
            position_mm: [centre_m.x, centre_m.y, centre_m.z].map(|v| v * 1e3),
        }
    }

    /// The D1 message of this pose from camera `camera_id`, with lens values `zoom`, `focus`
    /// and 16 `spare` bits; `None` when a position is beyond FreeD's ±131 km.
    pub fn d1(&self, camera_id: u8, zoom: u32, focus: u32, spare: u16) -> Option<[u8; D1_LEN]> {
        let mut m = [0u8; D1_LEN];
        m[0] = 0xD1;
        m[1] = camera_id;
        let angles = self.pan_tilt_roll_deg.map(|a| a * ANGLE_UNITS);
        let positions = self.position_mm.map(|p| p * POSITION_UNITS);
        for (k, v) in angles.iter().chain(&positions).enumerate() {
            m[2 + 3 * k..5 + 3 * k].copy_from_slice(&signed24(*v)?);
        }
        m[20..23].copy_from_slice(&zoom.min(0xFF_FFFF).to_be_bytes()[1..]);
        m[23..26].copy_from_slice(&focus.min(0xFF_FFFF).to_be_bytes()[1..]);
        m[26..28].copy_from_slice(&spare.to_be_bytes());
        let sum = m[..28].iter().fold(0u8, |s, b| s.wrapping_add(*b));
        m[28] = 0x40u8.wrapping_sub(sum);
        Some(m)
    }
}

/// `v` rounded to a big-endian 24-bit two's complement number, `None` out of range.
fn signed24(v: f64) -> Option<[u8; 3]> {
    let n = v.round();
    if !(-8_388_608.0..=8_388_607.0).contains(&n) {
        return None;
    }
    let b = (n as i32).to_be_bytes();
    Some([b[1], b[2], b[3]])
}

/// Sends the TV camera's poses as FreeD D1 packets to one UDP address.
pub struct FreedSender {
    socket: UdpSocket,
    to: SocketAddr,
    /// Object frame to map frame, and metres per map unit.
    studio: (Se3, f64),
}

impl FreedSender {
    /// A sender to `address` (`HOST:PORT`) in the studio frame of `map`'s placed object.
    pub fn new(address: &str, map: &StudioMap) -> Result<Self, StudioError> {
        let bad = |reason: String| StudioError::Options(format!("--freed {address}: {reason}"));
        let object = map.object.as_ref().ok_or_else(|| {
            bad("the map has no placed object to give the studio frame; run `markerless place`".into())
        })?;
        let to = address
            .to_socket_addrs()
            .map_err(|e| bad(format!("{e}; give HOST:PORT, e.g. 127.0.0.1:40000")))?
            .next()
            .ok_or_else(|| bad("the host has no address; give HOST:PORT, e.g. 127.0.0.1:40000".into()))?;
        let local = if to.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" };
        let socket = UdpSocket::bind(local).map_err(|e| bad(format!("cannot open a UDP socket: {e}")))?;
        Ok(Self { socket, to, studio: (object.world_from_object, map.metres_per_unit.unwrap_or(1.0)) })
    }

    /// The FreeD pose of a TV camera at `cam_from_world` (map frame).
    pub fn pose(&self, cam_from_world: &Se3) -> FreedPose {
        let (world_from_object, metres) = &self.studio;
        let object_from_world = world_from_object.inverse();
        let centre = object_from_world.act(&cam_from_world.centre()) * *metres;
        FreedPose::new(&(object_from_world.rotation * cam_from_world.rotation.inverse()), &centre)
    }

    /// Sends the pose of TV frame `frame` (its index's low 16 bits go in the spare field).
    pub fn send(&self, frame: usize, cam_from_world: &Se3) -> Result<(), StudioError> {
        let packet = self.pose(cam_from_world).d1(1, 0, 0, frame as u16).ok_or_else(|| {
            StudioError::Options(format!(
                "--freed: frame {frame}: the camera is beyond FreeD's ±131 km of the object"
            ))
        })?;
        self.socket
            .send_to(&packet, self.to)
            .map(|_| ())
            .map_err(|e| StudioError::Options(format!("--freed {}: frame {frame}: {e}", self.to)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    /// Camera looking along +Y, level: x right = +X, y down = −Z, z forward = +Y.
    fn level_north() -> UnitQuaternion<f64> {
        UnitQuaternion::from_basis_unchecked(&[Vector3::x(), -Vector3::z(), Vector3::y()])
    }

    fn angles(q: &UnitQuaternion<f64>) -> [f64; 3] {
        FreedPose::new(q, &Vector3::zeros()).pan_tilt_roll_deg
    }

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn angles_follow_the_freed_conventions() {
        assert!(close(angles(&level_north()), [0.0, 0.0, 0.0]));
        // Panning right (clockwise from above, about −Z) turns the view towards +X.
        let pan = UnitQuaternion::from_axis_angle(&-Vector3::z_axis(), 0.5);
        assert!(close(angles(&(pan * level_north())), [0.5f64.to_degrees(), 0.0, 0.0]));
        // Tilting up turns the view about the camera's right axis (+X) towards +Z.
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.2);
        assert!(close(angles(&(tilt * level_north())), [0.0, 0.2f64.to_degrees(), 0.0]));
        // Rolling clockwise seen from behind turns the right axis down: about +d (right hand).
        let roll = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.1);
        assert!(close(angles(&(roll * level_north())), [0.0, 0.0, 0.1f64.to_degrees()]));
        // All three: roll in the camera, then tilt, then pan.
        let q = pan * tilt * roll * level_north();
        assert!(close(angles(&q), [0.5, 0.2, 0.1].map(f64::to_degrees)));
        let behind = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), FRAC_PI_2) * level_north();
        assert!(close(angles(&behind), [-90.0, 0.0, 0.0]));
    }

    #[test]
    fn d1_fields_and_checksum() {
        let pose =
            FreedPose { pan_tilt_roll_deg: [-90.5, 12.25, 0.0], position_mm: [1500.0, -2.5, 1.0 / 64.0] };
        let m = pose.d1(7, 0x12_3456, 0xAB_CDEF, 0xBEEF).expect("in range");
        assert_eq!(m.iter().fold(0u8, |s, b| s.wrapping_add(*b)), 0x40);
        let field = |k: usize| {
            let v = i32::from_be_bytes([0, m[k], m[k + 1], m[k + 2]]);
            if v >= 1 << 23 {
                v - (1 << 24)
            } else {
                v
            }
        };
        assert_eq!((m[0], m[1]), (0xD1, 7));
        assert_eq!([field(2), field(5), field(8)], [-90 * 32768 - 16384, 12 * 32768 + 8192, 0]);
        assert_eq!([field(11), field(14), field(17)], [1500 * 64, -160, 1]);
        assert_eq!(&m[20..28], &[0x12, 0x34, 0x56, 0xAB, 0xCD, 0xEF, 0xBE, 0xEF]);
        let far = FreedPose { position_mm: [2e8, 0.0, 0.0], ..pose };
        assert!(far.d1(1, 0, 0, 0).is_none());
    }
}

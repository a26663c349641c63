//! `gt.json` of a studio recording: everything the recording hides, in the world frame
//! (metres, +z up, floor z = 0, table centre above the origin).

use serde::{Deserialize, Serialize};

/// A plane `normal · X = d` (world, m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlaneTruth {
    /// Unit normal (world), pointing up.
    pub normal: [f64; 3],
    /// Offset (m).
    pub d: f64,
}

/// One exposed frame of one camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseTruth {
    /// Frame index in its stream, from 0.
    pub frame: usize,
    /// Master-clock tick (100 Hz) of the exposure.
    pub tick: u64,
    /// Time on the stream's own clock (s): the `t` of its frames CSV.
    pub t: f64,
    /// world_from_camera rotation, Hamilton `[w, x, y, z]` (camera x right, y down, z forward).
    pub q_world_from_camera: [f64; 4],
    /// world_from_camera translation = the camera centre (world, m).
    pub t_world_from_camera: [f64; 3],
}

/// One stream's clock and image size.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StreamTruth {
    /// Frames per second.
    pub fps: f64,
    /// Master ticks between frames.
    pub ticks_per_frame: u64,
    /// Image width (px).
    pub width: usize,
    /// Image height (px).
    pub height: usize,
    /// The camera.json file of this stream, relative to the recording folder.
    pub camera: String,
}

/// The fisheye's mount on the TV camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RigTruth {
    /// Rotation taking fisheye-camera vectors to TV-camera vectors, `[w, x, y, z]`.
    pub q_tv_fish: [f64; 4],
    /// Fisheye centre in TV-camera coordinates (m): x_tv = R·x_fish + t.
    pub t_tv_fish: [f64; 3],
    /// Angle of the rotation away from the nominal mount (fisheye axis = TV up), degrees.
    pub misalignment_deg: f64,
}

/// One lamp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LampTruth {
    /// Bulb centre = point-light position (world, m).
    pub position: [f64; 3],
    /// Bulb radius (m).
    pub radius: f64,
}

/// The table top.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableTruth {
    /// Plane of the top surface.
    pub plane: PlaneTruth,
    /// Top-surface corners (world, m), counter-clockwise seen from above.
    pub polygon: Vec<[f64; 3]>,
    /// Top size along world x and y (m).
    pub size: [f64; 2],
}

/// The virtual object placed on the table in `show/tv_augmented.mp4`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectTruth {
    /// The OBJ file, relative to the repository root.
    pub path: String,
    /// world_from_object rotation `[w, x, y, z]` (object x forward, z up).
    pub q_world_object: [f64; 4],
    /// world_from_object translation: the object's origin (bottom centre) on the table (m).
    pub t_world_object: [f64; 3],
    /// Object metres per world metre (1).
    pub scale: f64,
}

/// The walking figure at one TV frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FigureSample {
    /// Master tick.
    pub tick: u64,
    /// Floor point under the figure (world, m).
    pub position: [f64; 3],
    /// Walking direction: angle about +z from +x (rad).
    pub heading: f64,
}

/// The walking figure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FigureTruth {
    /// Height (m).
    pub height_m: f64,
    /// Its floor position at every TV frame's tick.
    pub path: Vec<FigureSample>,
}

/// One sequence (`learn` or `show`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SequenceTruth {
    /// Folder name of the sequence.
    pub name: String,
    /// Offset (s) with t_tv = t_fisheye + offset.
    pub fisheye_time_offset_s: f64,
    /// Master tick where the TV clock reads 0 (always 0).
    pub tv_start_tick: u64,
    /// Master tick where the fisheye clock reads 0.
    pub fisheye_start_tick: u64,
    /// Every TV frame.
    pub tv_frames: Vec<PoseTruth>,
    /// Every fisheye frame.
    pub fisheye_frames: Vec<PoseTruth>,
    /// The walking figure (show only).
    pub figure: Option<FigureTruth>,
}

/// Everything a studio recording hides (`gt.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudioTruth {
    /// Format version (1).
    pub version: u32,
    /// The seed.
    pub seed: u64,
    /// Master clock rate (Hz).
    pub master_clock_hz: f64,
    /// TV stream.
    pub tv: StreamTruth,
    /// Fisheye stream.
    pub fisheye: StreamTruth,
    /// Fisheye mount.
    pub rig: RigTruth,
    /// The lamps.
    pub lamps: Vec<LampTruth>,
    /// The table top.
    pub table: TableTruth,
    /// The floor plane (z = 0).
    pub floor: PlaneTruth,
    /// Inner room size along x, y, z (m), centred on x = y = 0 above the floor.
    pub room_size: [f64; 3],
    /// The virtual object.
    pub object: ObjectTruth,
    /// The learning sequence.
    pub learn: SequenceTruth,
    /// The show sequence.
    pub show: SequenceTruth,
}

//! The studio's lamps from the fisheye frames: bright spots found in each frame (`detect`),
//! their rays put in the TV map through the rig, and lamps triangulated where many views agree
//! (`triangulate`).

mod detect;
mod triangulate;

pub use detect::{detect_spots, DetectOptions, Spot};
pub use triangulate::{triangulate_lamps, Lamp, LampOptions, Ray};

//! The stages of learning a studio, named for progress reports ([`markerless_video::Progress`]).

/// The stages of learning a studio, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Tracking and mapping the TV camera's video.
    Tv,
    /// Tracking and mapping the fisheye's video.
    Fisheye,
    /// Time offset, rig and lamps.
    Align,
}

impl Stage {
    /// A short name for people.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Tv => "TV camera",
            Stage::Fisheye => "fisheye",
            Stage::Align => "aligning",
        }
    }
}

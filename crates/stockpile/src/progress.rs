//! The stages of measuring a pile, named for progress reports ([`markerless_video::Progress`]).

/// The stages of measuring a pile, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// KLT tracking of every frame.
    Track,
    /// Incremental mapping of the keyframes.
    Map,
    /// Metric scale and gravity from the IMU and/or the ruler.
    Scale,
    /// Ground, pile, dense surface and volume.
    Volume,
}

impl Stage {
    /// A short name for people ("tracking", …).
    pub fn name(self) -> &'static str {
        match self {
            Stage::Track => "tracking",
            Stage::Map => "mapping",
            Stage::Scale => "scaling",
            Stage::Volume => "measuring",
        }
    }
}

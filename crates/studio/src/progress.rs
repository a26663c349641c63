//! How `learn` reports how far it is: the CLI draws progress bars, a library user may log or
//! ignore it ([`Silent`]).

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

/// Receives progress while a stage runs. Calls come from the thread that runs the stage.
pub trait Progress {
    /// A stage starts; `steps` is its length when known (frames for tracking).
    fn begin(&self, stage: Stage, steps: Option<u64>);
    /// One more step of the running stage is done; `status` says how it goes.
    fn step(&self, status: &str);
    /// The running stage is done.
    fn end(&self);
}

/// Progress that goes nowhere.
#[derive(Clone, Copy, Debug, Default)]
pub struct Silent;

impl Progress for Silent {
    fn begin(&self, _: Stage, _: Option<u64>) {}
    fn step(&self, _: &str) {}
    fn end(&self) {}
}

//! How a long run over a recording reports how far it is: the CLI draws progress bars, a library
//! user may log or ignore it ([`Silent`]).

/// Receives progress while a stage runs. Calls come from the thread that runs the stage.
pub trait Progress {
    /// A stage starts: `stage` names it for people ("tracking"), `steps` is its length when
    /// known (frames for tracking).
    fn begin(&self, stage: &str, steps: Option<u64>);
    /// One more step of the running stage is done; `status` says how it goes.
    fn step(&self, status: &str);
    /// The running stage is done.
    fn end(&self);
}

/// Progress that goes nowhere.
#[derive(Clone, Copy, Debug, Default)]
pub struct Silent;

impl Progress for Silent {
    fn begin(&self, _: &str, _: Option<u64>) {}
    fn step(&self, _: &str) {}
    fn end(&self) {}
}

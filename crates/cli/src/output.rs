//! Where command results go: JSON on stdout under `--json`, human text and progress on stderr.

use std::cell::RefCell;
use std::io::Write;

use indicatif::{ProgressBar, ProgressStyle};
use markerless_video::Progress;
use serde::Serialize;

/// How a command reports its result and progress.
pub struct Output {
    json: bool,
}

impl Output {
    /// Reporting in JSON (`--json`) or for a person.
    pub fn new(json: bool) -> Self {
        Self { json }
    }

    /// Prints the result: `value` as one JSON object on stdout under `--json`, else `human` on stderr.
    pub fn emit<T: Serialize>(&self, value: &T, human: &str) -> anyhow::Result<()> {
        if self.json {
            let text = serde_json::to_string_pretty(value)?;
            // A reader that closed the pipe early (`| head`) is not an error of the command.
            match writeln!(std::io::stdout().lock(), "{text}") {
                Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => return Err(e.into()),
                _ => {}
            }
        } else {
            eprintln!("{human}");
        }
        Ok(())
    }

    /// A progress bar of `len` steps on stderr, hidden under `--json` or when stderr is not a terminal.
    pub fn progress(&self, len: u64, message: &str) -> ProgressBar {
        if self.json {
            return ProgressBar::hidden();
        }
        let bar = ProgressBar::new(len).with_message(message.to_owned());
        bar.set_style(
            ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} {per_sec} eta {eta}")
                .expect("static template")
                .progress_chars("=> "),
        );
        bar
    }

    /// Progress bars for the library's stages, one at a time.
    pub fn bars(&self) -> Bars<'_> {
        Bars { out: self, bar: RefCell::new(None) }
    }
}

/// The library's stage progress drawn as [`Output::progress`] bars.
pub struct Bars<'a> {
    out: &'a Output,
    bar: RefCell<Option<ProgressBar>>,
}

impl Progress for Bars<'_> {
    fn begin(&self, stage: &str, steps: Option<u64>) {
        self.end();
        *self.bar.borrow_mut() = Some(self.out.progress(steps.unwrap_or(0), stage));
    }

    fn step(&self, status: &str) {
        if let Some(bar) = self.bar.borrow().as_ref() {
            bar.inc(1);
            bar.set_message(status.to_owned());
        }
    }

    fn end(&self) {
        if let Some(bar) = self.bar.borrow_mut().take() {
            bar.finish_and_clear();
        }
    }
}

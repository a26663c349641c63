//! Where command results go: JSON on stdout under `--json`, human text and progress on stderr.

use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::io::Write;

/// How a command reports its result and progress.
pub struct Output {
    json: bool,
}

impl Output {
    /// Reporting in JSON (`--json`) or for a person.
    pub fn new(json: bool) -> Self {
        Self { json }
    }

    /// True when `--json` was given.
    #[allow(dead_code)] // read by commands that change what they compute for JSON output
    pub fn json(&self) -> bool {
        self.json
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
}

//! Locating the external `ffmpeg`/`ffprobe` programs (overridable by environment variables).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use crate::error::VideoError;

/// Environment variable naming the `ffmpeg` program to run.
pub const FFMPEG_ENV: &str = "MARKERLESS_FFMPEG";
/// Environment variable naming the `ffprobe` program to run.
pub const FFPROBE_ENV: &str = "MARKERLESS_FFPROBE";

/// The FFmpeg programs to run.
#[derive(Debug, Clone)]
pub(crate) struct Tools {
    pub ffmpeg: PathBuf,
    pub ffprobe: PathBuf,
}

impl Tools {
    /// `$MARKERLESS_FFMPEG` / `$MARKERLESS_FFPROBE`, else `ffmpeg` / `ffprobe` on `PATH`.
    pub fn from_env() -> Self {
        let var = |name: &str, default: &str| {
            std::env::var_os(name).filter(|v| !v.is_empty()).map_or(default.into(), PathBuf::from)
        };
        Self { ffmpeg: var(FFMPEG_ENV, "ffmpeg"), ffprobe: var(FFPROBE_ENV, "ffprobe") }
    }

    /// Checks that both programs run; else [`VideoError::NeedsFfmpeg`] for `video` with `reason`.
    pub fn require(self, video: &Path, reason: &str) -> Result<Self, VideoError> {
        for program in [&self.ffmpeg, &self.ffprobe] {
            if !runs(program) {
                return Err(VideoError::NeedsFfmpeg {
                    path: video.to_owned(),
                    reason: reason.to_owned(),
                    program: program.display().to_string(),
                });
            }
        }
        Ok(self)
    }
}

fn runs(program: &Path) -> bool {
    Command::new(program)
        .arg("-version")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Whether the `ffmpeg` and `ffprobe` programs (see [`FFMPEG_ENV`], [`FFPROBE_ENV`]) can be run.
pub fn ffmpeg_available() -> bool {
    let tools = Tools::from_env();
    runs(&tools.ffmpeg) && runs(&tools.ffprobe)
}

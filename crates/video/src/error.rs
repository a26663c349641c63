//! Typed errors of frame sources, sinks and `frames.csv`.

use std::path::PathBuf;

/// A `frames.csv` file (header `frame,t`) is malformed; `line` is 1-based.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: line {line}, field `{field}`: {reason}", path.display())]
pub struct FramesCsvError {
    /// The file concerned (or `<memory>` for parsed text).
    pub path: PathBuf,
    /// 1-based line number.
    pub line: usize,
    /// Column name (`frame`, `t`) or `header`.
    pub field: String,
    /// What is wrong and what is expected.
    pub reason: String,
}

/// Everything that can go wrong while reading or writing frames.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    /// A file or folder could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The input is not something a frame source can read.
    #[error("{}: {reason}", path.display())]
    Unsupported {
        /// The file or folder concerned.
        path: PathBuf,
        /// Why it cannot be read.
        reason: String,
    },
    /// The stream needs FFmpeg (B-frames, High profile, HEVC, …) and FFmpeg is not available.
    #[error(
        "{}: {reason}, which needs FFmpeg, but `{program}` could not be run; install it \
         (`apt-get install ffmpeg`) or point MARKERLESS_FFMPEG/MARKERLESS_FFPROBE at the programs",
        path.display()
    )]
    NeedsFfmpeg {
        /// The video file.
        path: PathBuf,
        /// What about the stream needs FFmpeg.
        reason: String,
        /// The program that was tried.
        program: String,
    },
    /// The external FFmpeg/ffprobe program failed.
    #[error("{}: {program} failed: {message}", path.display())]
    Ffmpeg {
        /// The video file.
        path: PathBuf,
        /// `ffmpeg` or `ffprobe` (as run).
        program: String,
        /// The program's own last error lines.
        message: String,
    },
    /// A frame could not be decoded or encoded.
    #[error("{}: frame {frame}: {reason}", path.display())]
    CorruptFrame {
        /// The video file or image.
        path: PathBuf,
        /// 0-based frame index (display order).
        frame: usize,
        /// What the codec reported.
        reason: String,
    },
    /// A frame's size differs from the first frame's; sources stop with this error.
    #[error(
        "{}: frame {frame} is {}x{} but the stream started at {}x{}; resolution changes are not \
         supported, split the video",
        path.display(), found.0, found.1, expected.0, expected.1
    )]
    ResolutionChanged {
        /// The video file or image folder.
        path: PathBuf,
        /// 0-based frame index.
        frame: usize,
        /// Width, height of the first frame in pixels.
        expected: (usize, usize),
        /// Width, height of this frame in pixels.
        found: (usize, usize),
    },
    /// The input holds no frame at all.
    #[error("{}: contains no video frames", path.display())]
    NoFrames {
        /// The video file or image folder.
        path: PathBuf,
    },
    /// A `frames.csv` file is malformed.
    #[error(transparent)]
    FramesCsv(#[from] FramesCsvError),
    /// `frames.csv` and the decoded frames disagree.
    #[error("{}: {reason}", path.display())]
    FramesCsvMismatch {
        /// The `frames.csv` file.
        path: PathBuf,
        /// Which frame is missing or left over.
        reason: String,
    },
    /// A caller passed an invalid argument (size, rate, option).
    #[error("{0}")]
    InvalidArgument(String),
}

impl VideoError {
    /// Wraps an I/O error with the path it concerns.
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), source }
    }
}

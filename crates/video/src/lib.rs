//! Frame sources and sinks: MP4/MOV video and image folders in, MP4 and PNG folders out.
//!
//! - [`open`] a video file or an image folder and iterate its [`Frame`]s one at a time, in display
//!   order. `Frame::t` is in seconds: the container's presentation time for videos (exactly its
//!   pts × time base), `index / fps` for image folders, or the row of a `frames.csv` when one
//!   applies (given in [`OpenOptions::frames_csv`], or `frames.csv` inside an image folder).
//! - Videos are decoded in-process (the `mp4` demuxer + OpenH264) when they are Baseline H.264
//!   without B-frames — what [`Mp4Writer`] writes — and by the `ffmpeg` program otherwise (High
//!   profile with CABAC/8×8/B-frames, HEVC, MOV, …). Set `MARKERLESS_FFMPEG` /
//!   `MARKERLESS_FFPROBE` to use other programs. Rotation metadata is not applied.
//! - [`Mp4Writer`] writes high-quality H.264 Baseline MP4; [`PngFolderWriter`] writes PNGs.
//! - [`FrameTimes`] reads, validates and writes `frames.csv` (header `frame,t`).
//! - Long runs over a recording report to a [`Progress`].

mod error;
mod ffmpeg;
mod folder;
mod frames_csv;
mod mp4_boxes;
mod mp4_writer;
mod progress;
mod pure_mp4;
mod source;
mod tools;
mod yuv;

pub use error::{FramesCsvError, VideoError};
pub use folder::PngFolderWriter;
pub use frames_csv::{FrameTime, FrameTimes};
pub use mp4_writer::{Mp4Writer, QP};
pub use progress::{Progress, Silent};
pub use source::{open, Backend, Frame, FrameSource, OpenOptions, SourceInfo};
pub use tools::{ffmpeg_available, FFMPEG_ENV, FFPROBE_ENV};

//! The frame source API: [`open`] a video file or image folder and iterate its [`Frame`]s.

use std::path::{Path, PathBuf};

use markerless_image::RgbImage;

use crate::error::VideoError;
use crate::ffmpeg::FfmpegSource;
use crate::folder::ImageFolderSource;
use crate::frames_csv::FrameTimes;
use crate::pure_mp4::{PureMp4Source, StreamCheck};
use crate::tools::Tools;

/// One decoded frame.
#[derive(Debug, Clone)]
pub struct Frame {
    /// 0-based index in display order.
    pub index: usize,
    /// Timestamp in seconds: the container's presentation time (or the `frames.csv` value when
    /// one is given); for image folders without `frames.csv`, `index / fps`.
    pub t: f64,
    /// The picture, 8-bit RGB.
    pub image: RgbImage,
}

/// Which decoder a source uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    /// Choose: image folders are read directly; MP4 files use the pure-cargo path when the stream
    /// is Baseline H.264 without frame reordering, FFmpeg otherwise.
    Auto,
    /// The `ffmpeg` program as a subprocess (any codec FFmpeg reads).
    Ffmpeg,
    /// The in-process `mp4` demuxer + OpenH264 decoder (Baseline H.264 without B-frames).
    PureMp4,
    /// A folder of PNG/JPEG images (the only backend for folders).
    ImageFolder,
}

/// Options for [`open`].
#[derive(Debug, Clone)]
pub struct OpenOptions {
    /// Frame rate (Hz) that gives image-folder frames `t = index / fps` when no `frames.csv`
    /// applies; also the nominal rate reported for folders. Default 30.
    pub fps: f64,
    /// A `frames.csv` whose times replace the container's (or the folder's own `frames.csv`).
    pub frames_csv: Option<PathBuf>,
    /// Decoder choice; default [`Backend::Auto`].
    pub backend: Backend,
}

impl Default for OpenOptions {
    fn default() -> Self {
        Self { fps: 30.0, frames_csv: None, backend: Backend::Auto }
    }
}

/// What is known about a source once it is open.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceInfo {
    /// Width in pixels of the first frame (every frame has it, or the source stops with
    /// [`VideoError::ResolutionChanged`]).
    pub width: usize,
    /// Height in pixels of the first frame.
    pub height: usize,
    /// Number of frames as the container header or folder says (a header may overstate it,
    /// e.g. AVI files with empty "repeat" packets); `None` when unknown.
    pub frame_count: Option<usize>,
    /// Nominal frame rate in Hz (container average, or the `fps` option for folders).
    pub fps: f64,
    /// The decoder in use (never [`Backend::Auto`]).
    pub backend: Backend,
}

/// An open video or image folder that yields frames one at a time (never all in memory).
///
/// Iterating gives `Result<Frame, VideoError>`; after the first error the iterator ends.
pub struct FrameSource {
    path: PathBuf,
    info: SourceInfo,
    decoder: Decoder,
    times: Option<(PathBuf, FrameTimes)>,
    next_index: usize,
    done: bool,
}

enum Decoder {
    Folder(ImageFolderSource),
    Ffmpeg(Box<FfmpegSource>),
    Pure(Box<PureMp4Source>),
}

/// Opens `path`: a folder of PNG/JPEG images (sorted by file name, with an optional
/// `frames.csv` inside), or an MP4/MOV video.
pub fn open(path: &Path, options: &OpenOptions) -> Result<FrameSource, VideoError> {
    if !(options.fps.is_finite() && options.fps > 0.0) {
        let fps = options.fps;
        return Err(VideoError::InvalidArgument(format!("fps must be positive, got {fps}")));
    }
    let meta = std::fs::metadata(path).map_err(|e| VideoError::io(path, e))?;
    let (decoder, info, folder_csv) = if meta.is_dir() {
        let folder = ImageFolderSource::open(path, options.fps)?;
        let csv = path.join("frames.csv");
        let info = folder.info().clone();
        (Decoder::Folder(folder), info, csv.is_file().then_some(csv))
    } else {
        let (decoder, info) = open_video(path, options.backend)?;
        (decoder, info, None)
    };
    let times = match options.frames_csv.clone().or(folder_csv) {
        Some(csv) => {
            let times = FrameTimes::read(&csv)?;
            Some((csv, times))
        }
        None => None,
    };
    Ok(FrameSource { path: path.to_owned(), info, decoder, times, next_index: 0, done: false })
}

/// Leading bytes of single-picture files, which FFmpeg would read as a one-frame video.
const PICTURE_MAGIC: [(&[u8], &str); 5] =
    [(b"\x89PNG", "PNG"), (b"\xFF\xD8\xFF", "JPEG"), (b"BM", "BMP"), (b"GIF8", "GIF"), (b"II*\0", "TIFF")];

/// Refuses a file that is one picture (a PNG renamed `.mp4`) rather than a video.
fn refuse_picture(path: &Path) -> Result<(), VideoError> {
    let mut head = [0u8; 4];
    let n =
        std::io::Read::read(&mut std::fs::File::open(path).map_err(|e| VideoError::io(path, e))?, &mut head)
            .map_err(|e| VideoError::io(path, e))?;
    match PICTURE_MAGIC.iter().find(|(magic, _)| head[..n].starts_with(magic)) {
        Some((_, kind)) => Err(VideoError::Unsupported {
            path: path.to_owned(),
            reason: format!(
                "this is a {kind} picture, not a video; pass a video file, or a folder of frames as --video"
            ),
        }),
        None => Ok(()),
    }
}

fn open_video(path: &Path, backend: Backend) -> Result<(Decoder, SourceInfo), VideoError> {
    refuse_picture(path)?;
    let ffmpeg = |tools: Tools| -> Result<(Decoder, SourceInfo), VideoError> {
        let source = FfmpegSource::open(path, tools)?;
        let info = source.info().clone();
        Ok((Decoder::Ffmpeg(Box::new(source)), info))
    };
    let pure = |source: PureMp4Source| {
        let info = source.info().clone();
        (Decoder::Pure(Box::new(source)), info)
    };
    match backend {
        Backend::Ffmpeg => ffmpeg(Tools::from_env().require(path, "FFmpeg was requested")?),
        Backend::PureMp4 => match PureMp4Source::open(path)? {
            StreamCheck::Supported(source) => Ok(pure(*source)),
            StreamCheck::NeedsFfmpeg(reason) => {
                Err(VideoError::Unsupported { path: path.to_owned(), reason: reason.to_string() })
            }
        },
        Backend::ImageFolder => Err(VideoError::Unsupported {
            path: path.to_owned(),
            reason: "the image-folder backend needs a folder, this is a file".into(),
        }),
        Backend::Auto => match PureMp4Source::open(path) {
            Ok(StreamCheck::Supported(source)) => Ok(pure(*source)),
            Ok(StreamCheck::NeedsFfmpeg(reason)) => {
                ffmpeg(Tools::from_env().require(path, &reason.to_string())?)
            }
            // Not an MP4 the pure demuxer reads (MOV variants, MKV, …): FFmpeg may still read it.
            Err(VideoError::Unsupported { reason, .. }) => ffmpeg(Tools::from_env().require(path, &reason)?),
            Err(e) => Err(e),
        },
    }
}

impl FrameSource {
    /// Size (of the first frame, decoded while opening), frame count and rate.
    pub fn info(&self) -> &SourceInfo {
        &self.info
    }

    /// The file or folder being read.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Decodes the next frame in display order; `Ok(None)` at the end.
    pub fn next_frame(&mut self) -> Result<Option<Frame>, VideoError> {
        if self.done {
            return Ok(None);
        }
        let result = self.decode_next();
        if !matches!(result, Ok(Some(_))) {
            self.done = true;
        }
        result
    }

    fn decode_next(&mut self) -> Result<Option<Frame>, VideoError> {
        let index = self.next_index;
        let decoded = match &mut self.decoder {
            Decoder::Folder(d) => d.next_frame(index)?,
            Decoder::Ffmpeg(d) => d.next_frame(index)?,
            Decoder::Pure(d) => d.next_frame(index)?,
        };
        let Some((own_t, image)) = decoded else {
            if index == 0 {
                return Err(VideoError::NoFrames { path: self.path.clone() });
            }
            if let Some((csv, times)) = &self.times {
                let last = times.rows()[times.len() - 1].frame;
                if last >= index {
                    return Err(VideoError::FramesCsvMismatch {
                        path: csv.clone(),
                        reason: format!(
                            "lists frame {last} but {} has only {index} frames",
                            self.path.display()
                        ),
                    });
                }
            }
            return Ok(None);
        };
        let expected = (self.info.width, self.info.height);
        if image.size() != expected {
            return Err(VideoError::ResolutionChanged {
                path: self.path.clone(),
                frame: index,
                expected,
                found: image.size(),
            });
        }
        let t = match &self.times {
            Some((csv, times)) => times.time_of(index).ok_or_else(|| VideoError::FramesCsvMismatch {
                path: csv.clone(),
                reason: format!("has no row for frame {index} of {}", self.path.display()),
            })?,
            None => own_t,
        };
        self.next_index += 1;
        Ok(Some(Frame { index, t, image }))
    }
}

impl Iterator for FrameSource {
    type Item = Result<Frame, VideoError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.next_frame().transpose()
    }
}

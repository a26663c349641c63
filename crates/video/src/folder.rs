//! Image folders: a source reading PNG/JPEG files sorted by name, and a PNG sink.

use std::path::{Path, PathBuf};

use markerless_image::{first_unread_image, image_files, load_rgb, save_rgb, RgbImage};

use crate::error::VideoError;
use crate::source::{Backend, SourceInfo};

/// Frames from a folder of images, in file-name order, `t = index / fps`.
pub(crate) struct ImageFolderSource {
    files: Vec<PathBuf>,
    fps: f64,
    info: SourceInfo,
    /// The first image, decoded by `open` to learn the size.
    first: Option<RgbImage>,
}

impl ImageFolderSource {
    /// Lists the folder's `.png`/`.jpg`/`.jpeg` files (any case) and reads the first one; a
    /// picture in another format (`.bmp`, `.tif`, …) is an error naming it.
    pub fn open(dir: &Path, fps: f64) -> Result<Self, VideoError> {
        if let Some(path) = first_unread_image(dir).map_err(|e| VideoError::io(dir, e))? {
            let reason =
                "frames in this format are not read; convert the folder's frames to PNG or JPEG".into();
            return Err(VideoError::Unsupported { path, reason });
        }
        let files = image_files(dir).map_err(|e| VideoError::io(dir, e))?;
        let Some(first_path) = files.first() else {
            return Err(VideoError::NoFrames { path: dir.to_owned() });
        };
        let first = load(first_path, 0)?;
        let info = SourceInfo {
            width: first.width(),
            height: first.height(),
            frame_count: Some(files.len()),
            fps,
            backend: Backend::ImageFolder,
        };
        Ok(Self { files, fps, info, first: Some(first) })
    }

    /// Size of the first image, number of images, the given rate.
    pub fn info(&self) -> &SourceInfo {
        &self.info
    }

    /// Reads image `index`: `(index / fps seconds, image)`, or `None` past the last file.
    pub fn next_frame(&mut self, index: usize) -> Result<Option<(f64, RgbImage)>, VideoError> {
        let Some(path) = self.files.get(index) else { return Ok(None) };
        let image = match self.first.take() {
            Some(first) if index == 0 => first,
            _ => load(path, index)?,
        };
        Ok(Some((index as f64 / self.fps, image)))
    }
}

fn load(path: &Path, frame: usize) -> Result<RgbImage, VideoError> {
    load_rgb(path).map_err(|e| VideoError::CorruptFrame {
        path: path.to_owned(),
        frame,
        reason: e.source.to_string(),
    })
}

/// Writes frames as `000000.png`, `000001.png`, … into a folder (created if missing).
pub struct PngFolderWriter {
    dir: PathBuf,
    frames: usize,
}

impl PngFolderWriter {
    /// Creates `dir` (and parents) if needed.
    pub fn create(dir: &Path) -> Result<Self, VideoError> {
        std::fs::create_dir_all(dir).map_err(|e| VideoError::io(dir, e))?;
        Ok(Self { dir: dir.to_owned(), frames: 0 })
    }

    /// Writes the next frame; returns the file written.
    pub fn write_frame(&mut self, image: &RgbImage) -> Result<PathBuf, VideoError> {
        let path = self.dir.join(format!("{:06}.png", self.frames));
        save_rgb(image, &path).map_err(|e| VideoError::CorruptFrame {
            path: path.clone(),
            frame: self.frames,
            reason: e.source.to_string(),
        })?;
        self.frames += 1;
        Ok(path)
    }

    /// Number of frames written so far.
    pub fn frames_written(&self) -> usize {
        self.frames
    }
}

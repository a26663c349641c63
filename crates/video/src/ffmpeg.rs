//! Decoding through the `ffmpeg` program: raw RGB frames stream through a pipe, and the
//! `showinfo` filter reports each frame's container pts on stderr.
//!
//! Frames come in display order with the container's timestamps (`-copyts`, no frame dropping
//! or duplication); rotation metadata is not applied (`-noautorotate`), so frames are as stored.
//! The first decoding error ends the stream with an error (`-xerror`, `-err_detect explode`)
//! instead of being concealed.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, ErrorKind, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::mpsc::{self, Receiver};
use std::thread::JoinHandle;

use markerless_image::{Image, RgbImage};

use crate::error::VideoError;
use crate::source::{Backend, SourceInfo};
use crate::tools::Tools;

/// How many of FFmpeg's last problem reports an error message quotes.
const ERROR_TAIL_LINES: usize = 6;
/// Log-level tags (`-loglevel level+info`) of the stderr lines kept for error messages.
const PROBLEM_LEVELS: [&str; 4] = ["[warning]", "[error]", "[fatal]", "[panic]"];

/// A running `ffmpeg` decoding one video.
pub(crate) struct FfmpegSource {
    path: PathBuf,
    program: String,
    info: SourceInfo,
    child: Child,
    stdout: ChildStdout,
    frames: Receiver<FrameMeta>,
    /// The first frame's report, received while opening.
    first: Option<FrameMeta>,
    stderr: Option<JoinHandle<Vec<String>>>,
}

/// What `showinfo` said about one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FrameMeta {
    /// Presentation time in seconds (`None`: the frame had no pts).
    t: Option<f64>,
    /// Width, height in pixels.
    size: (usize, usize),
}

impl FfmpegSource {
    /// Probes the first video stream with `ffprobe`, starts `ffmpeg` on it and waits for the
    /// first frame, whose size (not the container header's) becomes the source's size.
    pub fn open(path: &Path, tools: Tools) -> Result<Self, VideoError> {
        let mut info = probe(path, &tools.ffprobe)?;
        let program = tools.ffmpeg.display().to_string();
        let mut child = Command::new(&tools.ffmpeg)
            .args(["-hide_banner", "-nostdin", "-nostats", "-loglevel", "level+info", "-xerror"])
            .args(["-err_detect:v", "explode", "-noautorotate", "-copyts", "-i"])
            .arg(path)
            .args(["-map", "0:v:0", "-an", "-sn", "-dn", "-vf", "showinfo"])
            .args(["-fps_mode", "passthrough", "-sws_flags", "accurate_rnd+full_chroma_int"])
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "pipe:1"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| VideoError::Ffmpeg {
                path: path.to_owned(),
                program: program.clone(),
                message: format!("could not start: {e}"),
            })?;
        let stdout = child.stdout.take().expect("stdout was piped");
        let stderr = child.stderr.take().expect("stderr was piped");
        let (sender, frames) = mpsc::channel();
        let stderr = std::thread::spawn(move || {
            let mut reader = BufReader::new(stderr);
            let mut tail = VecDeque::with_capacity(ERROR_TAIL_LINES + 1);
            let mut time_base = None;
            let mut line = Vec::new();
            while matches!(reader.read_until(b'\n', &mut line), Ok(n) if n > 0) {
                let text = String::from_utf8_lossy(&line);
                let text = text.trim_end();
                if let Some(tb) = parse_time_base(text) {
                    time_base = Some(tb);
                } else if let Some((pts, size)) = parse_frame_line(text) {
                    let t = pts
                        .zip(time_base)
                        .map(|(pts, (num, den))| ticks_to_seconds(pts.saturating_mul(num), den));
                    // The receiver may be gone when the caller stopped early.
                    let _ = sender.send(FrameMeta { t, size });
                } else if PROBLEM_LEVELS.iter().any(|level| text.contains(level)) {
                    tail.push_back(text.to_owned());
                    if tail.len() > ERROR_TAIL_LINES {
                        tail.pop_front();
                    }
                }
                line.clear();
            }
            tail.into()
        });
        let first = frames.recv().ok();
        if let Some(meta) = first {
            (info.width, info.height) = meta.size;
        }
        let stderr = Some(stderr);
        Ok(Self { path: path.to_owned(), program, info, child, stdout, frames, first, stderr })
    }

    /// Size of the first frame; frame count and rate from `ffprobe`.
    pub fn info(&self) -> &SourceInfo {
        &self.info
    }

    /// Reads frame `index` (display order): `(t seconds, image)`, or `None` at the end.
    pub fn next_frame(&mut self, index: usize) -> Result<Option<(f64, RgbImage)>, VideoError> {
        let Some(meta) = self.first.take().or_else(|| self.frames.recv().ok()) else {
            return self.finish(index).map(|()| None);
        };
        let expected = (self.info.width, self.info.height);
        if meta.size != expected {
            let path = self.path.clone();
            return Err(VideoError::ResolutionChanged { path, frame: index, expected, found: meta.size });
        }
        let (w, h) = meta.size;
        let mut pixels = vec![[0u8; 3]; w * h];
        if let Err(e) = self.stdout.read_exact(pixels.as_flattened_mut()) {
            let reason = match e.kind() {
                ErrorKind::UnexpectedEof => {
                    format!("ffmpeg stopped mid-frame: {}", condense(&self.error_tail(), &self.path))
                }
                _ => format!("reading ffmpeg's output: {e}"),
            };
            return Err(VideoError::CorruptFrame { path: self.path.clone(), frame: index, reason });
        }
        let t = meta.t.ok_or_else(|| VideoError::CorruptFrame {
            path: self.path.clone(),
            frame: index,
            reason: "the frame has no presentation timestamp".into(),
        })?;
        let image = Image::from_vec(w, h, pixels).expect("buffer sized w*h");
        Ok(Some((t, image)))
    }

    /// End of the stream: FFmpeg must have exited cleanly with nothing left on its pipe.
    fn finish(&mut self, index: usize) -> Result<(), VideoError> {
        let mut rest = [0u8; 1];
        let leftover = matches!(self.stdout.read(&mut rest), Ok(n) if n > 0);
        let status = self.child.wait().map_err(|e| VideoError::io(&self.path, e))?;
        let tail = self.error_tail();
        if !status.success() {
            let path = self.path.clone();
            let reason = format!("{} stopped ({status}): {}", self.program, condense(&tail, &self.path));
            return Err(VideoError::CorruptFrame { path, frame: index, reason });
        }
        if leftover {
            let reason = "ffmpeg sent pixels without a frame report (unexpected output)".into();
            return Err(VideoError::CorruptFrame { path: self.path.clone(), frame: index, reason });
        }
        Ok(())
    }

    /// FFmpeg's last stderr lines (waits for its stderr to close).
    fn error_tail(&mut self) -> Vec<String> {
        self.stderr.take().and_then(|h| h.join().ok()).unwrap_or_default()
    }
}

impl Drop for FfmpegSource {
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// Longest FFmpeg report quoted in an error, characters.
const MAX_REPORT_CHARS: usize = 160;

/// FFmpeg's last report as one short phrase: its last non-empty line without the `[tag @ 0x…]`
/// prefixes and the file's path (the error names it already), cut to [`MAX_REPORT_CHARS`].
fn condense(lines: &[String], path: &Path) -> String {
    let Some(last) = lines.iter().rev().map(|l| l.trim()).find(|l| !l.is_empty()) else {
        return "no error report; run ffmpeg on the file to see why".into();
    };
    let mut text = last;
    while let Some(rest) = text.strip_prefix('[').and_then(|t| t.split_once(']')) {
        text = rest.1.trim_start();
    }
    let text =
        text.replace(&format!("{}: ", path.display()), "").replace(&path.display().to_string(), "the file");
    match text.char_indices().nth(MAX_REPORT_CHARS) {
        Some((cut, _)) => format!("{}…", &text[..cut]),
        None => text,
    }
}

/// `pts · num / den` in seconds: exact for tick counts below 2^53, correctly rounded division.
pub(crate) fn ticks_to_seconds(ticks: i64, den: i64) -> f64 {
    ticks as f64 / den as f64
}

/// Runs `ffprobe` on the first video stream.
fn probe(path: &Path, ffprobe: &Path) -> Result<SourceInfo, VideoError> {
    let program = ffprobe.display().to_string();
    let output = Command::new(ffprobe)
        .args(["-v", "error", "-select_streams", "v:0", "-show_entries"])
        .args(["stream=width,height,nb_frames,avg_frame_rate,r_frame_rate"])
        .args(["-of", "default=noprint_wrappers=1"])
        .arg(path)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| VideoError::Ffmpeg {
            path: path.to_owned(),
            program: program.clone(),
            message: format!("could not start: {e}"),
        })?;
    if !output.status.success() {
        let lines: Vec<String> = String::from_utf8_lossy(&output.stderr).lines().map(str::to_owned).collect();
        return Err(VideoError::Ffmpeg { path: path.to_owned(), program, message: condense(&lines, path) });
    }
    let text = String::from_utf8_lossy(&output.stdout);
    let field =
        |name: &str| text.lines().find_map(|l| l.strip_prefix(name)?.strip_prefix('=')).map(str::trim);
    let (Some(w), Some(h)) = (field("width"), field("height")) else {
        let reason = "no video stream found".into();
        return Err(VideoError::Unsupported { path: path.to_owned(), reason });
    };
    let (Ok(width), Ok(height)) = (w.parse::<usize>(), h.parse::<usize>()) else {
        let message = format!("unreadable frame size `{w}x{h}`");
        return Err(VideoError::Ffmpeg { path: path.to_owned(), program, message });
    };
    let rate = |name| field(name).and_then(parse_ratio).filter(|r| *r > 0.0);
    Ok(SourceInfo {
        width,
        height,
        frame_count: field("nb_frames").and_then(|n| n.parse().ok()),
        fps: rate("avg_frame_rate").or_else(|| rate("r_frame_rate")).unwrap_or(0.0),
        backend: Backend::Ffmpeg,
    })
}

/// `"30000/1001"` → 29.97…; `None` for `0/0` or text that is not a ratio.
fn parse_ratio(text: &str) -> Option<f64> {
    let (num, den) = text.split_once('/')?;
    let (num, den) = (num.parse::<f64>().ok()?, den.parse::<f64>().ok()?);
    (den != 0.0).then(|| num / den)
}

/// `… config in time_base: 1/15360, frame_rate: 30/1` → `(1, 15360)`.
fn parse_time_base(line: &str) -> Option<(i64, i64)> {
    let rest = line.split_once("config in time_base:")?.1.trim_start();
    let ratio = rest.split(|c: char| c == ',' || c.is_whitespace()).next()?;
    let (num, den) = ratio.split_once('/')?;
    let (num, den) = (num.parse().ok()?, den.parse().ok()?);
    (den > 0).then_some((num, den))
}

/// `… n:   3 pts:   1536 pts_time:0.1 … s:320x240 …` → `(Some(1536), (320, 240))`.
fn parse_frame_line(line: &str) -> Option<(Option<i64>, (usize, usize))> {
    let rest = line.split_once("] n:")?.1;
    let value = |key: &str| {
        let after = rest.split_once(key)?.1.trim_start();
        after.split_whitespace().next()
    };
    let pts = value(" pts:")?.parse().ok();
    let (w, h) = value(" s:")?.split_once('x')?;
    Some((pts, (w.parse().ok()?, h.parse().ok()?)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn condenses_ffmpeg_reports_to_one_short_phrase() {
        let lines: Vec<String> = [
            "[mov,mp4,m4a,3gp,3g2,mj2 @ 0x5581] [error] moov atom not found",
            "/tmp/x.mp4: Invalid data found when processing input",
            "",
        ]
        .map(String::from)
        .to_vec();
        assert_eq!(condense(&lines, Path::new("/tmp/x.mp4")), "Invalid data found when processing input");
        assert_eq!(condense(&lines[..1], Path::new("/tmp/x.mp4")), "moov atom not found");
        let long = vec!["x".repeat(600)];
        assert_eq!(condense(&long, Path::new("a")).chars().count(), MAX_REPORT_CHARS + 1);
    }

    #[test]
    fn parses_showinfo_lines() {
        let tb = "[Parsed_showinfo_0 @ 0x55] config in time_base: 1/15360, frame_rate: 30/1";
        assert_eq!(parse_time_base(tb), Some((1, 15360)));
        assert_eq!(parse_time_base("[Parsed_showinfo_0 @ 0x55] config out time_base: 0/0"), None);
        let frame = "[Parsed_showinfo_0 @ 0x55] [info] n:  12 pts:   6144 pts_time:0.4     pos: 48 \
                     fmt:yuv420p sar:1/1 s:320x240 i:P iskey:0 type:B checksum:C0310680";
        assert_eq!(parse_frame_line(frame), Some((Some(6144), (320, 240))));
        let nopts = "[Parsed_showinfo_0 @ 0x55] n:   0 pts:NOPTS pts_time:NOPTS s:64x48 i:P";
        assert_eq!(parse_frame_line(nopts), Some((None, (64, 48))));
        assert_eq!(parse_frame_line("[Parsed_showinfo_0 @ 0x55]   side data - SEI:"), None);
        assert_eq!(parse_ratio("30000/1001"), Some(30000.0 / 1001.0));
        assert_eq!(parse_ratio("0/0"), None);
        assert_eq!(ticks_to_seconds(6144, 15360), 0.4);
    }
}

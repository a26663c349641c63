//! The pure-cargo video path: the `mp4` crate demuxes, OpenH264 decodes.
//!
//! Only Baseline-profile H.264 whose frames are stored in display order (no B-frames) is taken:
//! what [`crate::Mp4Writer`] and most simple encoders write. Anything else is reported as needing
//! FFmpeg ([`StreamCheck::NeedsFfmpeg`]), because OpenH264 lacks CABAC/8×8/B-frame decoding.

use std::collections::VecDeque;
use std::fs::File;
use std::io::{BufReader, Seek};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use markerless_image::{Image, RgbImage};
use openh264::decoder::{DecodedYUV, Decoder, DecoderConfig};
use openh264::formats::YUVSource;
use openh264::OpenH264API;

use crate::error::VideoError;
use crate::ffmpeg::ticks_to_seconds;
use crate::mp4_boxes::check_box_tree;
use crate::source::{Backend, SourceInfo};

/// H.264 `profile_idc` of the Baseline profile (also Constrained Baseline).
const PROFILE_BASELINE: u8 = 66;

/// The result of inspecting a video file with the pure demuxer.
pub(crate) enum StreamCheck {
    /// The stream is Baseline H.264 without reordering; ready to decode.
    Supported(Box<PureMp4Source>),
    /// The stream needs FFmpeg; the reason says why (e.g. "H.264 High profile").
    NeedsFfmpeg(FfmpegReason),
}

/// What about a stream needs FFmpeg rather than the built-in decoder.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub(crate) enum FfmpegReason {
    /// Not H.264; the codec as the demuxer names it, when it does.
    #[error("the video codec is {}", .0.as_deref().unwrap_or("not H.264"))]
    Codec(Option<String>),
    /// A fragmented MP4.
    #[error("the MP4 is fragmented")]
    Fragmented,
    /// H.264 features OpenH264 lacks, e.g. "H.264 High profile".
    #[error("the stream uses {}", .0.join(" with "))]
    Features(Vec<String>),
}

/// An open MP4 whose video track is decoded in-process.
pub(crate) struct PureMp4Source {
    path: PathBuf,
    info: SourceInfo,
    reader: mp4::Mp4Reader<BufReader<File>>,
    decoder: Decoder,
    track_id: u32,
    sample_count: u32,
    next_sample: u32,
    /// Bytes of each NAL unit's length prefix (1, 2 or 4).
    length_size: usize,
    /// SPS and PPS as Annex-B, sent with the first sample.
    parameter_sets: Vec<u8>,
    /// Annex-B bytes of the current sample (reused).
    annex_b: Vec<u8>,
    /// Media-timescale ticks subtracted from every pts (edit list), and the timescale.
    pts_shift: i64,
    timescale: i64,
    /// Timestamps (seconds) of samples sent to the decoder whose pictures are not out yet.
    pending_times: VecDeque<f64>,
    /// Pictures flushed from the decoder at the end, waiting to be returned.
    flushed: VecDeque<RgbImage>,
    /// The first frame, decoded while opening.
    first: Option<(f64, RgbImage)>,
}

impl PureMp4Source {
    /// Opens `path` and checks whether this path can decode it.
    ///
    /// Files the `mp4` crate cannot parse give [`VideoError::Unsupported`].
    pub fn open(path: &Path) -> Result<StreamCheck, VideoError> {
        let mut file = File::open(path).map_err(|e| VideoError::io(path, e))?;
        let size = file.metadata().map_err(|e| VideoError::io(path, e))?.len();
        let unsupported = |reason: String| VideoError::Unsupported { path: path.to_owned(), reason };
        check_box_tree(&mut BufReader::new(&mut file), size)
            .map_err(|reason| unsupported(format!("damaged MP4: {reason}")))?;
        file.rewind().map_err(|e| VideoError::io(path, e))?;
        let parsed =
            catch_unwind(AssertUnwindSafe(|| mp4::Mp4Reader::read_header(BufReader::new(file), size)));
        let reader = match parsed {
            Ok(Ok(reader)) => reader,
            Ok(Err(e)) => return Err(unsupported(format!("not an MP4 the built-in demuxer reads ({e})"))),
            Err(_) => return Err(unsupported("the built-in MP4 demuxer failed on this file".into())),
        };
        let facts = match inspect(&reader, path)? {
            Ok(facts) => facts,
            Err(reason) => return Ok(StreamCheck::NeedsFfmpeg(reason)),
        };
        let decoder = Decoder::with_api_config(OpenH264API::from_source(), DecoderConfig::new())
            .map_err(|e| unsupported(format!("could not start the H.264 decoder: {e}")))?;
        let mut source = Box::new(Self {
            path: path.to_owned(),
            info: facts.info,
            reader,
            decoder,
            track_id: facts.track_id,
            sample_count: facts.sample_count,
            next_sample: 1,
            length_size: facts.length_size,
            parameter_sets: facts.parameter_sets,
            annex_b: Vec::new(),
            pts_shift: facts.pts_shift,
            timescale: facts.timescale,
            pending_times: VecDeque::new(),
            flushed: VecDeque::new(),
            first: None,
        });
        let Some(first) = source.decode_next(0)? else {
            return Err(VideoError::NoFrames { path: path.to_owned() });
        };
        (source.info.width, source.info.height) = first.1.size();
        source.first = Some(first);
        Ok(StreamCheck::Supported(source))
    }

    /// Size of the first frame, frame count from the sample table, average rate.
    pub fn info(&self) -> &SourceInfo {
        &self.info
    }

    /// Frame `index` (display order): `(t seconds, image)`, or `None` at the end.
    pub fn next_frame(&mut self, index: usize) -> Result<Option<(f64, RgbImage)>, VideoError> {
        match self.first.take() {
            Some(first) => Ok(Some(first)),
            None => self.decode_next(index),
        }
    }

    /// Decodes the next picture; `index` is only used in error messages.
    fn decode_next(&mut self, index: usize) -> Result<Option<(f64, RgbImage)>, VideoError> {
        while self.next_sample <= self.sample_count {
            let sample_id = self.next_sample;
            self.next_sample += 1;
            let t = self.load_sample(sample_id, index)?;
            self.pending_times.push_back(t);
            let corrupt = |e: openh264::Error| VideoError::CorruptFrame {
                path: self.path.clone(),
                frame: index,
                reason: format!("H.264 sample {sample_id} does not decode: {e}"),
            };
            if let Some(yuv) = self.decoder.decode(&self.annex_b).map_err(corrupt)? {
                let image = to_rgb(&yuv);
                return Ok(self.pending_times.pop_front().map(|t| (t, image)));
            }
        }
        if self.flushed.is_empty() && !self.pending_times.is_empty() {
            let frames = self.decoder.flush_remaining().map_err(|e| VideoError::CorruptFrame {
                path: self.path.clone(),
                frame: index,
                reason: format!("flushing the H.264 decoder: {e}"),
            })?;
            self.flushed.extend(frames.iter().map(to_rgb));
            if self.flushed.len() < self.pending_times.len() {
                let missing = self.pending_times.len() - self.flushed.len();
                let reason = format!("{missing} frame(s) at the end of the stream did not decode");
                return Err(VideoError::CorruptFrame { path: self.path.clone(), frame: index, reason });
            }
        }
        Ok(self.flushed.pop_front().zip(self.pending_times.pop_front()).map(|(image, t)| (t, image)))
    }

    /// Reads sample `sample_id` (1-based) into `annex_b`; returns its presentation time (s).
    fn load_sample(&mut self, sample_id: u32, frame: usize) -> Result<f64, VideoError> {
        let corrupt = |reason: String| VideoError::CorruptFrame { path: self.path.clone(), frame, reason };
        let read = catch_unwind(AssertUnwindSafe(|| self.reader.read_sample(self.track_id, sample_id)));
        let sample = match read {
            Ok(Ok(Some(sample))) => sample,
            Ok(Ok(None)) => return Err(corrupt(format!("sample {sample_id} is missing from the file"))),
            Ok(Err(e)) => return Err(corrupt(format!("sample {sample_id} cannot be read: {e}"))),
            Err(_) => return Err(corrupt(format!("sample {sample_id} has a corrupt sample table"))),
        };
        self.annex_b.clear();
        if sample_id == 1 {
            self.annex_b.extend_from_slice(&self.parameter_sets);
        }
        let mut rest: &[u8] = &sample.bytes;
        while !rest.is_empty() {
            if rest.len() < self.length_size {
                return Err(corrupt(format!("sample {sample_id} ends inside a NAL length")));
            }
            let (prefix, body) = rest.split_at(self.length_size);
            let len = prefix.iter().fold(0usize, |acc, &b| (acc << 8) | usize::from(b));
            if len > body.len() {
                let have = body.len();
                return Err(corrupt(format!("sample {sample_id}: NAL of {len} bytes, only {have} left")));
            }
            self.annex_b.extend_from_slice(&[0, 0, 0, 1]);
            self.annex_b.extend_from_slice(&body[..len]);
            rest = &body[len..];
        }
        let start = i64::try_from(sample.start_time).unwrap_or(i64::MAX);
        let pts = start.saturating_add(i64::from(sample.rendering_offset)).saturating_sub(self.pts_shift);
        Ok(ticks_to_seconds(pts, self.timescale))
    }
}

/// What the decoder needs to know about the video track.
struct TrackFacts {
    info: SourceInfo,
    track_id: u32,
    sample_count: u32,
    length_size: usize,
    parameter_sets: Vec<u8>,
    pts_shift: i64,
    timescale: i64,
}

/// Checks the first video track: `Ok(Err(reason))` when it needs FFmpeg.
fn inspect(
    reader: &mp4::Mp4Reader<BufReader<File>>,
    path: &Path,
) -> Result<Result<TrackFacts, FfmpegReason>, VideoError> {
    let unsupported = |reason: String| VideoError::Unsupported { path: path.to_owned(), reason };
    let mut video: Vec<&mp4::Mp4Track> =
        reader.tracks().values().filter(|t| matches!(t.track_type(), Ok(mp4::TrackType::Video))).collect();
    video.sort_by_key(|t| t.track_id());
    let Some(track) = video.first() else {
        return Err(unsupported("the file has no video track".into()));
    };
    let stbl = &track.trak.mdia.minf.stbl;
    let Some(avc1) = stbl.stsd.avc1.as_ref() else {
        return Ok(Err(FfmpegReason::Codec(track.media_type().ok().map(|codec| codec.to_string()))));
    };
    if reader.is_fragmented() {
        return Ok(Err(FfmpegReason::Fragmented));
    }
    let avcc = &avc1.avcc;
    let mut needs = Vec::new();
    if avcc.avc_profile_indication != PROFILE_BASELINE {
        needs.push(match avcc.avc_profile_indication {
            77 => "H.264 Main profile".to_owned(),
            88 => "H.264 Extended profile".to_owned(),
            100 => "H.264 High profile".to_owned(),
            other => format!("H.264 profile_idc {other}"),
        });
    }
    let reordered = stbl.ctts.as_ref().is_some_and(|c| {
        let first = c.entries.first().map_or(0, |e| e.sample_offset);
        c.entries.iter().any(|e| e.sample_offset != first)
    });
    if reordered {
        needs.push("B-frames (frames stored out of display order)".to_owned());
    }
    if !needs.is_empty() {
        return Ok(Err(FfmpegReason::Features(needs)));
    }
    let sample_count = track.sample_count();
    if sample_count == 0 {
        return Err(VideoError::NoFrames { path: path.to_owned() });
    }
    let timed: u64 = stbl.stts.entries.iter().map(|e| u64::from(e.sample_count)).sum();
    if timed < u64::from(sample_count) {
        let reason = format!("{sample_count} samples but timing for only {timed} (corrupt stts)");
        return Err(unsupported(reason));
    }
    if avcc.sequence_parameter_sets.is_empty() || avcc.picture_parameter_sets.is_empty() {
        return Err(unsupported("the avcC box has no SPS/PPS".into()));
    }
    let mut parameter_sets = Vec::new();
    for nal in avcc.sequence_parameter_sets.iter().chain(&avcc.picture_parameter_sets) {
        parameter_sets.extend_from_slice(&[0, 0, 0, 1]);
        parameter_sets.extend_from_slice(&nal.bytes);
    }
    let timescale = i64::from(track.timescale().max(1));
    let duration = track.trak.mdia.mdhd.duration as f64 / timescale as f64;
    Ok(Ok(TrackFacts {
        info: SourceInfo {
            width: usize::from(track.width()),
            height: usize::from(track.height()),
            frame_count: Some(sample_count as usize),
            fps: if duration > 0.0 { f64::from(sample_count) / duration } else { 0.0 },
            backend: Backend::PureMp4,
        },
        track_id: track.track_id(),
        sample_count,
        length_size: usize::from(avcc.length_size_minus_one & 3) + 1,
        parameter_sets,
        pts_shift: edit_shift(track, reader.timescale(), timescale),
        timescale,
    }))
}

/// Ticks (media timescale) to subtract from the sample times so they match the presentation
/// timeline of the edit list: leading empty edits delay the media, the first real edit's
/// `media_time` is where presentation starts.
fn edit_shift(track: &mp4::Mp4Track, movie_timescale: u32, media_timescale: i64) -> i64 {
    let Some(elst) = track.trak.edts.as_ref().and_then(|e| e.elst.as_ref()) else { return 0 };
    let mut delay = 0i64;
    for entry in &elst.entries {
        let empty = entry.media_time == u64::from(u32::MAX) || entry.media_time == u64::MAX;
        if !empty {
            return i64::try_from(entry.media_time).unwrap_or(0) - delay;
        }
        let movie = i64::from(movie_timescale.max(1));
        let segment = i64::try_from(entry.segment_duration).unwrap_or(i64::MAX);
        delay = delay.saturating_add(segment.saturating_mul(media_timescale) / movie);
    }
    -delay
}

fn to_rgb(yuv: &DecodedYUV<'_>) -> RgbImage {
    let (w, h) = yuv.dimensions();
    let mut pixels = vec![[0u8; 3]; w * h];
    yuv.write_rgb8(pixels.as_flattened_mut());
    Image::from_vec(w, h, pixels).expect("buffer sized w*h")
}

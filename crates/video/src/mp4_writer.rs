//! Writing MP4 video: H.264 Baseline from OpenH264's encoder, muxed by the `mp4` crate.
//!
//! Every frame is coded with the constant quantiser [`QP`] (≈ 40 dB PSNR on textured frames, about
//! 18 KB per 960×540 frame), so decoded frames stay close to the source; frame `k` gets the exact
//! container time [`Mp4Writer::frame_time`]`(k)`.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use markerless_image::RgbImage;
use openh264::encoder::{
    BitRate, Encoder, EncoderConfig, FrameRate, IntraFramePeriod, Profile, QpRange, RateControlMode,
    UsageType, VuiConfig,
};
use openh264::formats::YUVSlices;
use openh264::OpenH264API;

use crate::error::VideoError;
use crate::yuv::Yuv420;

/// The constant H.264 quantiser of every frame (12 = best OpenH264 allows, 51 = worst).
pub const QP: u8 = 18;
/// Highest frame rate accepted, Hz.
const MAX_FPS: f64 = 1000.0;
/// Bits per pixel per frame the encoder is told (it sets the signalled level); with a constant
/// quantiser this does not limit quality.
const BITS_PER_PIXEL: f64 = 2.0;

/// NAL unit types (H.264 Table 7-1) the muxer treats specially.
const NAL_IDR: u8 = 5;
const NAL_SPS: u8 = 7;
const NAL_PPS: u8 = 8;

/// An MP4 file being written, frame by frame; call [`Mp4Writer::finish`] at the end.
pub struct Mp4Writer {
    path: PathBuf,
    width: usize,
    height: usize,
    timescale: u32,
    sample_ticks: u32,
    encoder: Encoder,
    muxer: mp4::Mp4Writer<BufWriter<File>>,
    track_added: bool,
    yuv: Yuv420,
    sample: Vec<u8>,
    frames: usize,
}

impl Mp4Writer {
    /// Creates `path` for `width` × `height` frames (both even, at most 3840×2160) at `fps` Hz.
    pub fn create(path: &Path, width: usize, height: usize, fps: f64) -> Result<Self, VideoError> {
        if width == 0 || height == 0 || width % 2 == 1 || height % 2 == 1 {
            return Err(VideoError::InvalidArgument(format!(
                "{}: H.264 4:2:0 needs an even, non-zero frame size, got {width}x{height}",
                path.display()
            )));
        }
        if width.max(height) > 3840 || width.min(height) > 2160 {
            return Err(VideoError::InvalidArgument(format!(
                "{}: the encoder supports at most 3840x2160, got {width}x{height}",
                path.display()
            )));
        }
        let (timescale, sample_ticks) = time_base(fps).ok_or_else(|| {
            VideoError::InvalidArgument(format!(
                "{}: fps must be in (0, {MAX_FPS}] Hz, got {fps}",
                path.display()
            ))
        })?;
        let bitrate = (BITS_PER_PIXEL * (width * height) as f64 * fps).min(f64::from(i32::MAX));
        let config = EncoderConfig::new()
            .profile(Profile::Baseline)
            .usage_type(UsageType::CameraVideoRealTime)
            // Buffer-based control within [QP, QP]: a constant quantiser.
            .rate_control_mode(RateControlMode::Bufferbased)
            .bitrate(BitRate::from_bps(bitrate as u32))
            .max_frame_rate(FrameRate::from_hz(fps as f32))
            .qp(QpRange::new(QP, QP))
            .skip_frames(false)
            .intra_frame_period(IntraFramePeriod::from_num_frames(fps.round().max(1.0) as u32))
            .vui(VuiConfig::bt601())
            .num_threads(1);
        let encoder = Encoder::with_api_config(OpenH264API::from_source(), config)
            .map_err(|e| encoder_error(path, 0, &e))?;
        let file = File::create(path).map_err(|e| VideoError::io(path, e))?;
        let mp4_config = mp4::Mp4Config {
            major_brand: "isom".parse().expect("valid fourcc"),
            minor_version: 512,
            compatible_brands: ["isom", "iso2", "avc1", "mp41"]
                .map(|b| b.parse().expect("valid fourcc"))
                .to_vec(),
            timescale: 1000,
        };
        let muxer = mp4::Mp4Writer::write_start(BufWriter::new(file), &mp4_config)
            .map_err(|e| mux_error(path, &e))?;
        Ok(Self {
            path: path.to_owned(),
            width,
            height,
            timescale,
            sample_ticks,
            encoder,
            muxer,
            track_added: false,
            yuv: Yuv420::new(width, height),
            sample: Vec::new(),
            frames: 0,
        })
    }

    /// Container time (seconds) of frame `index`: `index · ticks / timescale`, equal to
    /// `index / fps` for integer and NTSC (`n·1000/1001`) rates.
    pub fn frame_time(&self, index: usize) -> f64 {
        (index as f64 * f64::from(self.sample_ticks)) / f64::from(self.timescale)
    }

    /// Encodes and muxes the next frame (same size as given to [`Mp4Writer::create`]).
    pub fn write_frame(&mut self, image: &RgbImage) -> Result<(), VideoError> {
        if image.size() != (self.width, self.height) {
            let (w, h) = image.size();
            return Err(VideoError::InvalidArgument(format!(
                "{}: frame {} is {w}x{h}, the video is {}x{}",
                self.path.display(),
                self.frames,
                self.width,
                self.height
            )));
        }
        self.yuv.fill_from(image);
        let (w, h) = (self.width, self.height);
        let planes = YUVSlices::new((&self.yuv.y, &self.yuv.u, &self.yuv.v), (w, h), (w, w / 2, w / 2));
        let frame = self.frames;
        let stream = self.encoder.encode(&planes).map_err(|e| encoder_error(&self.path, frame, &e))?;
        self.sample.clear();
        let (mut sps, mut pps, mut is_sync) = (None, None, false);
        for layer in (0..stream.num_layers()).filter_map(|i| stream.layer(i)) {
            for nal in (0..layer.nal_count()).filter_map(|i| layer.nal_unit(i)) {
                let body = strip_start_code(nal);
                let Some(&header) = body.first() else { continue };
                match header & 0x1f {
                    NAL_SPS => sps = Some(body.to_vec()),
                    NAL_PPS => pps = Some(body.to_vec()),
                    kind => {
                        is_sync |= kind == NAL_IDR;
                        let len = u32::try_from(body.len()).expect("NAL unit under 4 GiB");
                        self.sample.extend_from_slice(&len.to_be_bytes());
                        self.sample.extend_from_slice(body);
                    }
                }
            }
        }
        if self.sample.is_empty() {
            let e = openh264::Error::msg("the encoder produced no picture data");
            return Err(encoder_error(&self.path, frame, &e));
        }
        if !self.track_added {
            let (Some(seq_param_set), Some(pic_param_set)) = (sps, pps) else {
                let e = openh264::Error::msg("the first frame came without SPS/PPS");
                return Err(encoder_error(&self.path, frame, &e));
            };
            let avc = mp4::AvcConfig { width: w as u16, height: h as u16, seq_param_set, pic_param_set };
            let track = mp4::TrackConfig {
                track_type: mp4::TrackType::Video,
                timescale: self.timescale,
                language: "und".into(),
                media_conf: mp4::MediaConfig::AvcConfig(avc),
            };
            self.muxer.add_track(&track).map_err(|e| mux_error(&self.path, &e))?;
            self.track_added = true;
        }
        let sample = mp4::Mp4Sample {
            start_time: frame as u64 * u64::from(self.sample_ticks),
            duration: self.sample_ticks,
            rendering_offset: 0,
            is_sync,
            bytes: mp4::Bytes::copy_from_slice(&self.sample),
        };
        self.muxer.write_sample(1, &sample).map_err(|e| mux_error(&self.path, &e))?;
        self.frames += 1;
        Ok(())
    }

    /// Number of frames written so far.
    pub fn frames_written(&self) -> usize {
        self.frames
    }

    /// Writes the index (`moov`) and closes the file; returns the number of frames.
    pub fn finish(mut self) -> Result<usize, VideoError> {
        if self.frames == 0 {
            return Err(VideoError::NoFrames { path: self.path });
        }
        self.muxer.write_end().map_err(|e| mux_error(&self.path, &e))?;
        let file = self.muxer.into_writer();
        let file = file.into_inner().map_err(|e| VideoError::io(&self.path, e.into_error()))?;
        file.sync_all().map_err(|e| VideoError::io(&self.path, e))?;
        Ok(self.frames)
    }
}

/// `(timescale, ticks per frame)` representing `fps` exactly when it is a whole number of
/// mHz or an NTSC rate (`k/1001`); other rates are rounded to the nearest mHz.
fn time_base(fps: f64) -> Option<(u32, u32)> {
    if !(fps.is_finite() && fps > 0.0 && fps <= MAX_FPS) {
        return None;
    }
    let ntsc = fps * 1001.0;
    if (ntsc - ntsc.round()).abs() < 1e-6 && (fps - fps.round()).abs() > 1e-6 {
        return Some((ntsc.round() as u32, 1001));
    }
    let millis = (fps * 1000.0).round().max(1.0);
    Some((millis as u32, 1000))
}

fn strip_start_code(nal: &[u8]) -> &[u8] {
    nal.strip_prefix(&[0, 0, 0, 1]).or_else(|| nal.strip_prefix(&[0, 0, 1])).unwrap_or(nal)
}

fn encoder_error(path: &Path, frame: usize, e: &openh264::Error) -> VideoError {
    VideoError::CorruptFrame { path: path.to_owned(), frame, reason: format!("H.264 encoder: {e}") }
}

fn mux_error(path: &Path, e: &mp4::Error) -> VideoError {
    VideoError::Unsupported { path: path.to_owned(), reason: format!("MP4 muxer: {e}") }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_base_is_exact_for_common_rates() {
        assert_eq!(time_base(30.0), Some((30_000, 1000)));
        assert_eq!(time_base(30_000.0 / 1001.0), Some((30_000, 1001)));
        assert_eq!(time_base(12.5), Some((12_500, 1000)));
        assert_eq!(time_base(0.0), None);
        assert_eq!(time_base(f64::NAN), None);
        for k in [0usize, 1, 7, 29, 599, 100_000] {
            let (scale, ticks) = time_base(30.0).unwrap();
            assert_eq!((k as f64 * f64::from(ticks)) / f64::from(scale), k as f64 / 30.0);
        }
    }
}

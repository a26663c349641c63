//! Real encoder output (x264 High profile with B-frames, HEVC) decoded through FFmpeg.

mod common;

use std::path::Path;
use std::process::Command;

use common::*;
use markerless_video::{open, Backend, OpenOptions};

fn decode_clip(codec_args: &[&str], name: &str) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    let frames = sequence();
    ffmpeg_encode(&frames, FPS, codec_args, &path);
    let source = open(&path, &OpenOptions::default()).unwrap();
    let info = source.info().clone();
    assert_eq!(info.backend, Backend::Ffmpeg);
    assert_eq!((info.width, info.height, info.frame_count), (WIDTH, HEIGHT, Some(FRAMES)));
    assert!((info.fps - FPS).abs() < 1e-9, "fps {}", info.fps);
    let decoded = decode_all(source);
    let worst = assert_matches_source(&decoded, &frames, 38.0);
    eprintln!("{name}: worst PSNR {worst:.2} dB over {FRAMES} frames");
    for f in &decoded {
        assert_eq!(f.t, f.index as f64 / FPS, "{name}: frame {} time", f.index);
    }
}

#[test]
fn x264_high_profile_with_b_frames_decodes_in_display_order() {
    if ffmpeg_or_skip("x264_high_profile_with_b_frames_decodes_in_display_order") {
        decode_clip(X264_HIGH, "high.mp4");
    }
}

#[test]
fn hevc_decodes_in_display_order() {
    if ffmpeg_or_skip("hevc_decodes_in_display_order") {
        decode_clip(X265, "hevc.mp4");
    }
}

#[test]
fn mov_container_decodes() {
    if ffmpeg_or_skip("mov_container_decodes") {
        decode_clip(X264_HIGH, "clip.mov");
    }
}

/// `(pts × time_base)` of every video packet, sorted (display order), as ffprobe reports them.
fn ffprobe_packet_times(path: &Path) -> Vec<f64> {
    let run = |entries: &str| {
        let out = Command::new("ffprobe")
            .args(["-v", "error", "-select_streams", "v:0", "-show_entries", entries])
            .args(["-of", "csv=p=0"])
            .arg(path)
            .output()
            .unwrap();
        assert!(out.status.success());
        String::from_utf8(out.stdout).unwrap()
    };
    let tb = run("stream=time_base");
    let (num, den) = tb.trim().split_once('/').unwrap();
    let (num, den): (i64, i64) = (num.parse().unwrap(), den.parse().unwrap());
    let mut pts: Vec<i64> = run("packet=pts").lines().map(|l| l.trim().parse().unwrap()).collect();
    pts.sort_unstable();
    pts.iter().map(|&p| (p * num) as f64 / den as f64).collect()
}

#[test]
fn variable_frame_rate_times_match_container_pts() {
    if !ffmpeg_or_skip("variable_frame_rate_times_match_container_pts") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("vfr.mp4");
    // Irregular frame spacing in an odd time base, with B-frames.
    let mut args = X264_HIGH.to_vec();
    args.extend(["-vf", "settb=1/90000,setpts='(N*N*0.002+N/30)/TB'", "-fps_mode", "passthrough"]);
    args.extend(["-enc_time_base", "1:90000", "-video_track_timescale", "90000"]);
    ffmpeg_encode(&sequence(), FPS, &args, &path);
    let expected = ffprobe_packet_times(&path);
    let decoded = decode_all(open(&path, &OpenOptions::default()).unwrap());
    let times: Vec<f64> = decoded.iter().map(|f| f.t).collect();
    assert_eq!(times, expected);
    // The spacing really is irregular (and so cannot come from index / fps).
    let gaps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    assert!(gaps.last().unwrap() - gaps[0] > 0.08, "{gaps:?}");
    assert!(times.iter().any(|t| (t * FPS - (t * FPS).round()).abs() > 0.01), "{times:?}");
}

#[test]
fn pure_and_ffmpeg_agree_on_an_ffmpeg_written_baseline_file() {
    if !ffmpeg_or_skip("pure_and_ffmpeg_agree_on_an_ffmpeg_written_baseline_file") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("baseline.mp4");
    let frames = sequence();
    ffmpeg_encode(&frames, FPS, &["-c:v", "libx264", "-profile:v", "baseline", "-crf", "16"], &path);
    let pure = open(&path, &OpenOptions::default()).unwrap();
    assert_eq!(pure.info().backend, Backend::PureMp4);
    let pure = decode_all(pure);
    let options = OpenOptions { backend: Backend::Ffmpeg, ..OpenOptions::default() };
    let ffmpeg = decode_all(open(&path, &options).unwrap());
    assert_matches_source(&pure, &frames, 38.0);
    assert_eq!(pure.len(), ffmpeg.len());
    for (a, b) in pure.iter().zip(&ffmpeg) {
        assert_eq!(a.t, b.t, "frame {}", a.index);
        assert!(psnr(&a.image, &b.image) > 45.0, "frame {}", a.index);
    }
}

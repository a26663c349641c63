//! Bad video input: unreadable, truncated, corrupt, no frames, resolution change.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::*;
use markerless_video::{open, Backend, Mp4Writer, OpenOptions, VideoError};

fn our_video(dir: &Path, frames: usize) -> PathBuf {
    let path = dir.join("ours.mp4");
    let mut writer = Mp4Writer::create(&path, WIDTH, HEIGHT, FPS).unwrap();
    for k in 0..frames {
        writer.write_frame(&frame(k, WIDTH, HEIGHT)).unwrap();
    }
    writer.finish().unwrap();
    path
}

/// Overwrites `len` bytes at `at` (fraction of the file size) with deterministic garbage.
fn scramble(path: &Path, at: f64, len: usize) {
    let mut bytes = std::fs::read(path).unwrap();
    let start = (bytes.len() as f64 * at) as usize;
    let mut state = 0x2545_f491_4f6c_dd1du64;
    for b in &mut bytes[start..start + len] {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        *b = state as u8;
    }
    std::fs::write(path, bytes).unwrap();
}

/// Decodes until the first error (opening decodes frame 0); returns (frames decoded, the error).
fn first_error(path: &Path, options: &OpenOptions) -> (usize, VideoError) {
    let mut good = 0;
    let source = match open(path, options) {
        Ok(source) => source,
        Err(e) => return (0, e),
    };
    for result in source {
        match result {
            Ok(_) => good += 1,
            Err(e) => return (good, e),
        }
    }
    panic!("{}: all {good} frames decoded without error", path.display());
}

#[test]
fn not_a_video_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notes.mp4");
    std::fs::write(&path, "hello, not a video").unwrap();
    let e = open(&path, &OpenOptions::default()).err().unwrap().to_string();
    assert!(e.contains("notes.mp4"), "{e}");
    let pure = OpenOptions { backend: Backend::PureMp4, ..OpenOptions::default() };
    let e = open(&path, &pure).err().unwrap();
    assert!(matches!(e, VideoError::Unsupported { .. }), "{e}");
    assert!(e.to_string().contains("notes.mp4"), "{e}");
}

#[test]
fn truncated_file_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = our_video(dir.path(), 6);
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let pure = OpenOptions { backend: Backend::PureMp4, ..OpenOptions::default() };
    let e = open(&path, &pure).err().unwrap().to_string();
    assert!(e.contains("ours.mp4"), "{e}");
    if ffmpeg_or_skip("truncated_file_is_an_error_naming_it (ffmpeg part)") {
        let e = open(&path, &OpenOptions::default()).err().unwrap().to_string();
        assert!(e.contains("ours.mp4") && e.contains("ffprobe"), "{e}");
    }
}

#[test]
fn corrupt_frame_in_pure_path_names_the_frame() {
    let dir = tempfile::tempdir().unwrap();
    let path = our_video(dir.path(), 12);
    // Past the first (largest, intra) frame, so frames before the damage decode.
    scramble(&path, 0.7, 3000);
    let (good, e) = first_error(&path, &OpenOptions::default());
    eprintln!("pure: {good} frames, then {e}");
    assert!(matches!(&e, VideoError::CorruptFrame { frame, .. } if *frame == good), "{e:?}");
    assert!(e.to_string().contains(&format!("ours.mp4: frame {good}")), "{e}");
}

#[test]
fn corrupt_frame_through_ffmpeg_names_the_frame() {
    if !ffmpeg_or_skip("corrupt_frame_through_ffmpeg_names_the_frame") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("high.mp4");
    let mut args = X264_HIGH.to_vec();
    args.extend(["-movflags", "+faststart"]);
    ffmpeg_encode(&sequence(), FPS, &args, &path);
    scramble(&path, 0.5, 3000);
    let (good, e) = first_error(&path, &OpenOptions::default());
    eprintln!("ffmpeg: {good} frames, then {e}");
    assert!(good < FRAMES);
    assert!(e.to_string().contains(&format!("high.mp4: frame {good}")), "{e}");
}

#[test]
fn video_without_frames_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    // A valid MP4 with an H.264 track that holds no samples.
    let empty = dir.path().join("empty.mp4");
    let ours = our_video(dir.path(), 1);
    let (sps, pps) = {
        let file = std::fs::File::open(&ours).unwrap();
        let size = file.metadata().unwrap().len();
        let reader = mp4::Mp4Reader::read_header(std::io::BufReader::new(file), size).unwrap();
        let track = reader.tracks().values().next().unwrap();
        (track.sequence_parameter_set().unwrap().to_vec(), track.picture_parameter_set().unwrap().to_vec())
    };
    let config = mp4::Mp4Config {
        major_brand: "isom".parse().unwrap(),
        minor_version: 512,
        compatible_brands: vec!["isom".parse().unwrap()],
        timescale: 1000,
    };
    let mut writer = mp4::Mp4Writer::write_start(std::fs::File::create(&empty).unwrap(), &config).unwrap();
    let avc = mp4::AvcConfig { width: 320, height: 240, seq_param_set: sps, pic_param_set: pps };
    writer.add_track(&mp4::TrackConfig::from(mp4::MediaConfig::AvcConfig(avc))).unwrap();
    writer.write_end().unwrap();
    let e = open(&empty, &OpenOptions::default()).err().unwrap();
    assert!(matches!(e, VideoError::NoFrames { .. }), "{e:?}");
    assert!(e.to_string().contains("empty.mp4: contains no video frames"), "{e}");

    if ffmpeg_or_skip("video_without_frames_is_an_error (audio-only part)") {
        let audio = dir.path().join("audio.mp4");
        let status = Command::new("ffmpeg")
            .args(["-hide_banner", "-loglevel", "error", "-y", "-f", "lavfi"])
            .args(["-i", "sine=frequency=440:duration=0.3", "-c:a", "aac"])
            .arg(&audio)
            .status()
            .unwrap();
        assert!(status.success());
        let e = open(&audio, &OpenOptions::default()).err().unwrap().to_string();
        assert!(e.contains("audio.mp4") && e.contains("no video"), "{e}");
    }
}

#[test]
fn resolution_change_mid_stream_is_an_error_on_both_paths() {
    if !ffmpeg_or_skip("resolution_change_mid_stream_is_an_error_on_both_paths") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let part = |name: &str, size: (usize, usize)| {
        let path = dir.path().join(name);
        let frames: Vec<_> = (0..6).map(|k| frame(k, size.0, size.1)).collect();
        let args = ["-c:v", "libx264", "-profile:v", "baseline", "-bsf:v", "h264_mp4toannexb", "-f", "h264"];
        ffmpeg_encode(&frames, FPS, &args, &path);
        std::fs::read(path).unwrap()
    };
    let mut stream = part("a.h264", (WIDTH, HEIGHT));
    stream.extend(part("b.h264", (256, 192)));
    let joined = dir.path().join("joined.h264");
    std::fs::write(&joined, stream).unwrap();
    let path = dir.path().join("joined.mp4");
    let status = Command::new("ffmpeg")
        .args(["-hide_banner", "-loglevel", "error", "-y", "-r", "30", "-i"])
        .arg(&joined)
        .args(["-c", "copy"])
        .arg(&path)
        .status()
        .unwrap();
    assert!(status.success());
    for backend in [Backend::Auto, Backend::Ffmpeg] {
        let options = OpenOptions { backend, ..OpenOptions::default() };
        let (good, e) = first_error(&path, &options);
        assert_eq!(good, 6, "{backend:?}: {e}");
        assert!(
            matches!(
                e,
                VideoError::ResolutionChanged { frame: 6, expected: (320, 240), found: (256, 192), .. }
            ),
            "{backend:?}: {e:?}"
        );
    }
}

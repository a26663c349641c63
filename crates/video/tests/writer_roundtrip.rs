//! `Mp4Writer` output read back by the pure path and by FFmpeg.

mod common;

use common::*;
use markerless_video::{open, Backend, Mp4Writer, OpenOptions};

fn write_sequence(path: &std::path::Path) -> Vec<markerless_image::RgbImage> {
    let frames = sequence();
    let mut writer = Mp4Writer::create(path, WIDTH, HEIGHT, FPS).unwrap();
    for f in &frames {
        writer.write_frame(f).unwrap();
    }
    assert_eq!(writer.frame_time(7), 7.0 / 30.0);
    assert_eq!(writer.finish().unwrap(), FRAMES);
    frames
}

#[test]
fn writer_to_pure_reader_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("video.mp4");
    let frames = write_sequence(&path);
    let source = open(&path, &OpenOptions::default()).unwrap();
    let info = source.info().clone();
    assert_eq!(info.backend, Backend::PureMp4);
    assert_eq!((info.width, info.height, info.frame_count), (WIDTH, HEIGHT, Some(FRAMES)));
    assert!((info.fps - FPS).abs() < 1e-9, "fps {}", info.fps);
    let decoded = decode_all(source);
    let worst = assert_matches_source(&decoded, &frames, 38.0);
    eprintln!("writer -> pure reader: worst PSNR {worst:.2} dB");
    for f in &decoded {
        assert_eq!(f.t, f.index as f64 / FPS, "frame {} time", f.index);
    }
}

#[test]
fn writer_to_ffmpeg_reader_round_trip() {
    if !ffmpeg_or_skip("writer_to_ffmpeg_reader_round_trip") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("video.mp4");
    let frames = write_sequence(&path);
    let options = OpenOptions { backend: Backend::Ffmpeg, ..OpenOptions::default() };
    let source = open(&path, &options).unwrap();
    assert_eq!(source.info().backend, Backend::Ffmpeg);
    assert_eq!(source.info().frame_count, Some(FRAMES));
    let decoded = decode_all(source);
    let worst = assert_matches_source(&decoded, &frames, 38.0);
    eprintln!("writer -> ffmpeg reader: worst PSNR {worst:.2} dB");
    let pure = decode_all(open(&path, &OpenOptions::default()).unwrap());
    for (a, b) in decoded.iter().zip(&pure) {
        assert_eq!(a.t, b.t, "frame {} time: ffmpeg vs pure", a.index);
        let p = psnr(&a.image, &b.image);
        assert!(p > 45.0, "frame {}: ffmpeg and pure decodes differ ({p:.1} dB)", a.index);
    }
}

#[test]
fn writer_output_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.mp4"), dir.path().join("b.mp4"));
    write_sequence(&a);
    write_sequence(&b);
    assert_eq!(std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
}

#[test]
fn writer_rejects_bad_arguments() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.mp4");
    for (w, h, fps) in [(321, 240, 30.0), (0, 240, 30.0), (320, 240, 0.0), (320, 240, f64::NAN)] {
        let e = Mp4Writer::create(&path, w, h, fps).err().expect("rejected");
        assert!(e.to_string().contains("bad.mp4"), "{e}");
    }
    let mut writer = Mp4Writer::create(&path, 64, 48, 30.0).unwrap();
    let e = writer.write_frame(&frame(0, 32, 48)).unwrap_err();
    assert!(e.to_string().contains("frame 0 is 32x48, the video is 64x48"), "{e}");
    let empty = Mp4Writer::create(&path, 64, 48, 30.0).unwrap();
    assert!(empty.finish().unwrap_err().to_string().contains("no video frames"));
}

#[test]
fn ntsc_rate_container_times_are_exact() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ntsc.mp4");
    let fps = 30_000.0 / 1001.0;
    let mut writer = Mp4Writer::create(&path, 64, 48, fps).unwrap();
    for k in 0..5 {
        writer.write_frame(&frame(k, 64, 48)).unwrap();
    }
    let expected: Vec<f64> = (0..5).map(|k| writer.frame_time(k)).collect();
    writer.finish().unwrap();
    assert_eq!(expected[3], 3.0 * 1001.0 / 30_000.0);
    let mut backends = vec![Backend::PureMp4];
    if ffmpeg_or_skip("ntsc_rate_container_times_are_exact (ffmpeg part)") {
        backends.push(Backend::Ffmpeg);
    }
    for backend in backends {
        let source = open(&path, &OpenOptions { backend, ..OpenOptions::default() }).unwrap();
        assert!((source.info().fps - fps).abs() < 1e-9, "{backend:?}: fps {}", source.info().fps);
        let times: Vec<f64> = decode_all(source).iter().map(|f| f.t).collect();
        assert_eq!(times, expected, "{backend:?}");
    }
}

//! A stream that needs FFmpeg, opened while FFmpeg is missing. Alone in its test binary because
//! it changes the process environment.

mod common;

use common::*;
use markerless_video::{open, Backend, Mp4Writer, OpenOptions, VideoError, FFMPEG_ENV};

#[test]
fn b_frame_file_without_ffmpeg_gives_one_clear_error() {
    if !ffmpeg_or_skip("b_frame_file_without_ffmpeg_gives_one_clear_error") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let high = dir.path().join("phone_clip.mp4");
    ffmpeg_encode(&sequence()[..6], FPS, X264_HIGH, &high);
    let ours = dir.path().join("ours.mp4");
    let mut writer = Mp4Writer::create(&ours, WIDTH, HEIGHT, FPS).unwrap();
    writer.write_frame(&frame(0, WIDTH, HEIGHT)).unwrap();
    writer.finish().unwrap();

    std::env::set_var(FFMPEG_ENV, dir.path().join("no-such-ffmpeg"));
    let e = open(&high, &OpenOptions::default()).err().expect("needs ffmpeg");
    assert!(matches!(e, VideoError::NeedsFfmpeg { .. }), "{e:?}");
    let message = e.to_string();
    for needle in ["phone_clip.mp4", "High profile", "B-frames", "apt-get install ffmpeg"] {
        assert!(message.contains(needle), "`{needle}` missing from: {message}");
    }
    eprintln!("{message}");
    // Our own Baseline files still decode without FFmpeg.
    let frames: Vec<_> = open(&ours, &OpenOptions::default()).unwrap().collect();
    assert_eq!(frames.len(), 1);
    assert!(frames[0].is_ok());
    let forced = OpenOptions { backend: Backend::Ffmpeg, ..OpenOptions::default() };
    let e = open(&ours, &forced).err().expect("ffmpeg requested but missing");
    assert!(e.to_string().contains("no-such-ffmpeg"), "{e}");
}

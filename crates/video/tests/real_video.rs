//! A real recorded clip (OpenCV's `tree.avi`, Cinepak in AVI) read through the FFmpeg path.

mod common;

use std::path::Path;
use std::process::Command;

use common::*;
use markerless_image::load_rgb;
use markerless_video::{open, Backend, OpenOptions};

const TREE: &str = "opencv_samples/video/tree.avi";

fn ffprobe(path: &Path, entries: &str) -> String {
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0", "-show_entries", entries, "-of", "csv=p=0"])
        .arg(path)
        .output()
        .unwrap();
    assert!(out.status.success());
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn real_avi_frames_and_times_match_ffmpeg_and_ffprobe() {
    let path = common::shared_data(TREE);
    let path = path.as_path();
    if !ffmpeg_or_skip("real_avi_frames_and_times_match_ffmpeg_and_ffprobe") {
        return;
    }
    let tb = ffprobe(path, "stream=time_base");
    let (num, den) = tb.trim().split_once('/').unwrap();
    let (num, den): (i64, i64) = (num.parse().unwrap(), den.parse().unwrap());
    // Per decoded frame: the AVI header claims more frames (`nb_frames`) than it stores.
    let pts: Vec<i64> = ffprobe(path, "frame=pts").lines().map(|l| l.trim().parse().unwrap()).collect();
    let claimed: usize = ffprobe(path, "stream=nb_frames").trim().parse().unwrap();
    assert!(pts.len() > 50, "{} frames", pts.len());

    // Frame 30 exported by a separate ffmpeg run, as the reference picture.
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("f30.png");
    let status = Command::new("ffmpeg")
        .args(["-v", "error", "-i"])
        .arg(path)
        .args(["-vf", "select=eq(n\\,30)", "-frames:v", "1", "-pix_fmt", "rgb24"])
        .arg(&png)
        .status()
        .unwrap();
    assert!(status.success());
    let reference = load_rgb(&png).unwrap();

    let source = open(path, &OpenOptions::default()).unwrap();
    let info = source.info().clone();
    assert_eq!(info.backend, Backend::Ffmpeg);
    assert_eq!((info.width, info.height), (320, 240));
    assert!((info.fps - 1e6 / 66667.0).abs() < 1e-9, "fps {}", info.fps);
    let mut count = 0;
    for frame in source {
        let frame = frame.unwrap();
        assert_eq!(frame.t, (pts[frame.index] * num) as f64 / den as f64, "frame {}", frame.index);
        if frame.index == 30 {
            assert_eq!(frame.image, reference, "frame 30 pixels");
        }
        count += 1;
    }
    assert_eq!(count, pts.len());
    assert_eq!(info.frame_count, Some(claimed), "the container's claim");
}

//! Image-folder frame sources and the PNG folder sink.

mod common;

use std::path::Path;

use common::*;
use markerless_image::save_rgb;
use markerless_video::{open, Backend, FrameTimes, OpenOptions, PngFolderWriter, VideoError};

fn write_folder(dir: &Path, n: usize) -> Vec<markerless_image::RgbImage> {
    let mut writer = PngFolderWriter::create(dir).unwrap();
    let frames: Vec<_> = (0..n).map(|k| frame(k, 64, 48)).collect();
    for f in &frames {
        writer.write_frame(f).unwrap();
    }
    assert_eq!(writer.frames_written(), n);
    frames
}

#[test]
fn png_folder_round_trip_is_lossless_with_index_over_fps_times() {
    let dir = tempfile::tempdir().unwrap();
    let frames = write_folder(&dir.path().join("frames"), 5);
    // Files that are not images are ignored.
    std::fs::write(dir.path().join("frames/notes.txt"), "x").unwrap();
    let options = OpenOptions { fps: 25.0, ..OpenOptions::default() };
    let source = open(&dir.path().join("frames"), &options).unwrap();
    let info = source.info().clone();
    assert_eq!(info.backend, Backend::ImageFolder);
    assert_eq!((info.width, info.height, info.frame_count, info.fps), (64, 48, Some(5), 25.0));
    let decoded = decode_all(source);
    assert_eq!(decoded.len(), 5);
    for (k, f) in decoded.iter().enumerate() {
        assert_eq!((f.index, f.t), (k, k as f64 / 25.0));
        assert_eq!(f.image, frames[k], "frame {k} pixels");
    }
}

#[test]
fn folder_frames_csv_gives_the_times_and_files_sort_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let images = [frame(0, 32, 32), frame(5, 32, 32), frame(9, 32, 32)];
    // Written out of order; names sort b < c < d; one JPEG.
    save_rgb(&images[2], &dir.path().join("d.png")).unwrap();
    save_rgb(&images[0], &dir.path().join("b.PNG")).unwrap();
    save_rgb(&images[1], &dir.path().join("c.jpg")).unwrap();
    let times = FrameTimes::from_times(&[10.0, 10.04, 10.1]).unwrap();
    times.write(&dir.path().join("frames.csv")).unwrap();
    let decoded = decode_all(open(dir.path(), &OpenOptions::default()).unwrap());
    let got: Vec<f64> = decoded.iter().map(|f| f.t).collect();
    assert_eq!(got, [10.0, 10.04, 10.1]);
    assert_eq!(decoded[0].image, images[0]);
    assert_eq!(decoded[2].image, images[2]);
    assert!(psnr(&decoded[1].image, &images[1]) > 30.0, "JPEG frame");
    // An explicit frames.csv wins over the folder's.
    let other = dir.path().join("other.csv");
    FrameTimes::from_times(&[1.0, 2.0, 3.0]).unwrap().write(&other).unwrap();
    let options = OpenOptions { frames_csv: Some(other), ..OpenOptions::default() };
    let decoded = decode_all(open(dir.path(), &options).unwrap());
    assert_eq!(decoded.iter().map(|f| f.t).collect::<Vec<_>>(), [1.0, 2.0, 3.0]);
}

#[test]
fn frames_csv_that_does_not_fit_the_frames_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    write_folder(dir.path(), 3);
    let csv = dir.path().join("frames.csv");
    FrameTimes::from_times(&[0.0, 0.1]).unwrap().write(&csv).unwrap();
    let results: Vec<_> = open(dir.path(), &OpenOptions::default()).unwrap().collect();
    assert_eq!(results.len(), 3);
    let e = results[2].as_ref().unwrap_err().to_string();
    assert!(e.contains("frames.csv") && e.contains("no row for frame 2"), "{e}");

    FrameTimes::from_times(&[0.0, 0.1, 0.2, 0.3]).unwrap().write(&csv).unwrap();
    let results: Vec<_> = open(dir.path(), &OpenOptions::default()).unwrap().collect();
    let e = results.last().unwrap().as_ref().unwrap_err().to_string();
    assert!(e.contains("lists frame 3") && e.contains("only 3 frames"), "{e}");

    std::fs::write(&csv, "frame,t\n0,0\n1,oops\n").unwrap();
    let e = open(dir.path(), &OpenOptions::default()).err().unwrap().to_string();
    assert!(e.contains("frames.csv: line 3, field `t`"), "{e}");
}

#[test]
fn folder_errors_name_the_file_and_frame() {
    let dir = tempfile::tempdir().unwrap();
    let e = open(dir.path(), &OpenOptions::default()).err().unwrap();
    assert!(matches!(e, VideoError::NoFrames { .. }), "{e}");

    write_folder(dir.path(), 2);
    save_rgb(&frame(2, 48, 48), &dir.path().join("000002.png")).unwrap();
    std::fs::write(dir.path().join("000003.png"), b"not a png").unwrap();
    let results: Vec<_> = open(dir.path(), &OpenOptions::default()).unwrap().collect();
    assert_eq!(results.len(), 3, "the iterator ends after the first error");
    let e = results[2].as_ref().unwrap_err();
    assert!(matches!(e, VideoError::ResolutionChanged { frame: 2, found: (48, 48), .. }), "{e}");

    std::fs::remove_file(dir.path().join("000002.png")).unwrap();
    let results: Vec<_> = open(dir.path(), &OpenOptions::default()).unwrap().collect();
    let e = results[2].as_ref().unwrap_err().to_string();
    assert!(e.contains("000003.png: frame 2"), "{e}");

    let missing = open(&dir.path().join("absent"), &OpenOptions::default()).err().unwrap();
    assert!(missing.to_string().contains("absent"), "{missing}");
    let bad_fps = OpenOptions { fps: 0.0, ..OpenOptions::default() };
    assert!(open(dir.path(), &bad_fps).is_err());
}

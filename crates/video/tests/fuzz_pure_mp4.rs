//! The pure MP4 path never panics on damaged files: it decodes or returns an error.

mod common;

use common::*;
use markerless_video::{open, Backend, FrameSource, Mp4Writer, OpenOptions};
use proptest::prelude::*;

fn valid_file() -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v.mp4");
    let mut writer = Mp4Writer::create(&path, 64, 48, FPS).unwrap();
    for k in 0..4 {
        writer.write_frame(&frame(k, 64, 48)).unwrap();
    }
    writer.finish().unwrap();
    std::fs::read(path).unwrap()
}

fn decode_everything(bytes: &[u8]) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("damaged.mp4");
    std::fs::write(&path, bytes).unwrap();
    let options = OpenOptions { backend: Backend::PureMp4, ..OpenOptions::default() };
    if let Ok(source) = open(&path, &options) {
        for result in source {
            if let Err(e) = result {
                assert!(e.to_string().contains("damaged.mp4"), "{e}");
            }
        }
    }
}

#[test]
fn frame_source_is_send() {
    fn assert_send<T: Send>() {}
    assert_send::<FrameSource>();
}

proptest! {
    // A fixed seed: the same damaged files on every run (a zero-sized box once hung the demuxer).
    #![proptest_config(ProptestConfig { cases: 64, rng_seed: proptest::test_runner::RngSeed::Fixed(7), ..ProptestConfig::default() })]

    #[test]
    fn damaged_files_never_panic(edits in proptest::collection::vec((0.0f64..1.0, any::<u8>()), 1..12),
                                 cut in proptest::option::of(0.3f64..1.0)) {
        let mut bytes = valid_file();
        for (at, value) in edits {
            let i = ((bytes.len() - 1) as f64 * at) as usize;
            bytes[i] = value;
        }
        if let Some(cut) = cut {
            bytes.truncate((bytes.len() as f64 * cut) as usize);
        }
        decode_everything(&bytes);
    }
}

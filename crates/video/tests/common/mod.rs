//! Shared helpers: a textured moving test sequence, PSNR, and running the system ffmpeg.
#![allow(dead_code)]

use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};

use markerless_image::{Image, RgbImage};

/// Test clip size and rate.
pub const WIDTH: usize = 320;
pub const HEIGHT: usize = 240;
pub const FRAMES: usize = 24;
pub const FPS: f64 = 30.0;

/// Frame `k` of a textured sequence: multi-scale colour pattern drifting 3 px right and 2 px
/// down per frame, plus a moving bright disc, so neighbouring frames differ clearly.
pub fn frame(k: usize, width: usize, height: usize) -> RgbImage {
    let shift = (3.0 * k as f32, 2.0 * k as f32);
    Image::from_fn(width, height, |x, y| {
        let (u, v) = (x as f32 - shift.0, y as f32 - shift.1);
        let coarse = (u * 0.05).sin() * (v * 0.043).cos();
        let medium = (u * 0.21 + v * 0.13).sin();
        let fine = ((u * 0.9).sin() * (v * 0.7).sin() + hash(u as i32, v as i32)) * 0.5;
        let (dx, dy) = (x as f32 - 40.0 - 8.0 * k as f32, y as f32 - 120.0);
        let disc = if dx * dx + dy * dy < 400.0 { 80.0 } else { 0.0 };
        let base = 128.0 + 50.0 * coarse + 25.0 * medium + 20.0 * fine;
        let r = base + disc + 30.0 * (u * 0.02).sin();
        let g = base + disc * 0.5 - 20.0 * (v * 0.03).cos();
        let b = base - 25.0 * coarse;
        [r, g, b].map(|c| c.round().clamp(0.0, 255.0) as u8)
    })
}

/// Deterministic pseudo-random value in [-1, 1] per integer texel (view-locked grain).
fn hash(x: i32, y: i32) -> f32 {
    let mut h = (x as u32).wrapping_mul(0x9E37_79B1) ^ (y as u32).wrapping_mul(0x85EB_CA77);
    h ^= h >> 15;
    h = h.wrapping_mul(0xC2B2_AE3D);
    h ^= h >> 13;
    (h & 0xFFFF) as f32 / 32767.5 - 1.0
}

/// The whole test sequence at the default size.
pub fn sequence() -> Vec<RgbImage> {
    (0..FRAMES).map(|k| frame(k, WIDTH, HEIGHT)).collect()
}

/// Peak signal-to-noise ratio over all channels, dB.
pub fn psnr(a: &RgbImage, b: &RgbImage) -> f64 {
    assert_eq!(a.size(), b.size());
    let sq: f64 = a
        .as_slice()
        .iter()
        .flatten()
        .zip(b.as_slice().iter().flatten())
        .map(|(&p, &q)| (f64::from(p) - f64::from(q)).powi(2))
        .sum();
    let mse = sq / (a.as_slice().len() * 3) as f64;
    if mse == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (255.0f64 * 255.0 / mse).log10()
    }
}

/// True when ffmpeg can be used; otherwise prints why the test is skipped, or panics under CI.
pub fn ffmpeg_or_skip(test: &str) -> bool {
    if markerless_video::ffmpeg_available() {
        return true;
    }
    if std::env::var_os("CI").is_some() {
        panic!("{test}: ffmpeg/ffprobe are required under CI (apt-get install ffmpeg)");
    }
    eprintln!("skipping {test}: ffmpeg/ffprobe not found (apt-get install ffmpeg)");
    false
}

/// Encodes `frames` (rgb24 at `fps`) with the system ffmpeg and the given codec arguments.
pub fn ffmpeg_encode(frames: &[RgbImage], fps: f64, codec_args: &[&str], out: &Path) {
    let (w, h) = frames[0].size();
    let mut child = Command::new("ffmpeg")
        .args(["-hide_banner", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24"])
        .args(["-s", &format!("{w}x{h}"), "-r", &fps.to_string(), "-i", "pipe:0"])
        .args(codec_args)
        .args(["-pix_fmt", "yuv420p"])
        .arg(out)
        .stdin(Stdio::piped())
        .spawn()
        .expect("ffmpeg starts");
    let mut stdin = child.stdin.take().unwrap();
    for f in frames {
        stdin.write_all(f.as_slice().as_flattened()).unwrap();
    }
    drop(stdin);
    assert!(child.wait().unwrap().success(), "ffmpeg failed encoding {}", out.display());
}

/// x264 High profile, CABAC, 8×8 transforms, B-frames (what phones and x264 write).
pub const X264_HIGH: &[&str] =
    &["-c:v", "libx264", "-profile:v", "high", "-preset", "slow", "-bf", "3", "-crf", "16"];
/// HEVC (x265), quiet.
pub const X265: &[&str] = &["-c:v", "libx265", "-crf", "16", "-x265-params", "log-level=error"];

/// Decodes every frame of a source, panicking on errors.
pub fn decode_all(source: markerless_video::FrameSource) -> Vec<markerless_video::Frame> {
    source.map(|f| f.expect("frame decodes")).collect()
}

/// Checks decoded frames against the source: PSNR ≥ `min_db` and each frame matches its own
/// source frame better than the neighbouring ones (display order). Returns the lowest PSNR.
pub fn assert_matches_source(decoded: &[markerless_video::Frame], source: &[RgbImage], min_db: f64) -> f64 {
    assert_eq!(decoded.len(), source.len(), "frame count");
    let mut worst = f64::INFINITY;
    for (k, f) in decoded.iter().enumerate() {
        assert_eq!(f.index, k);
        let own = psnr(&f.image, &source[k]);
        worst = worst.min(own);
        assert!(own >= min_db, "frame {k}: PSNR {own:.2} dB < {min_db} dB");
        for j in [k.wrapping_sub(1), k + 1] {
            if let Some(other) = source.get(j) {
                let p = psnr(&f.image, other);
                assert!(p + 3.0 < own, "frame {k} is closer to source {j} ({p:.1} vs {own:.1} dB)");
            }
        }
    }
    worst
}

/// `../shared/data/<rel>` seen from this crate; panics naming the path when the project's
/// shared data folder is missing (a test on real data must not pass without it).
pub fn shared_data(rel: &str) -> std::path::PathBuf {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data").join(rel);
    assert!(
        p.exists(),
        "{} missing: the tests need the project's shared data folder beside the repo (CI has it)",
        p.display()
    );
    p
}

//! Mutation fuzzing of every parser of the program's input files: `camera.json`, `frames.csv`,
//! IMU logs (parsed, then checked), BAL problems, `tracks.bin`, `scene.bin` and the studio map's
//! `map.json` and `map.bin`.
//!
//! `fuzz_parsers SEEDS SECONDS [SEED [TARGETS]]`: for SECONDS per parser (TARGETS: the names of
//! the parsers to run, comma-separated, e.g. `map.json,map.bin`; default all), each parser gets
//! mutations of its seed file from the folder SEEDS (`camera.json`, `frames.csv`, `imu.csv`,
//! `problem.txt`, `tracks.bin`, `scene.bin`, `map.json`, `map.bin`; `bench/fuzz/run.sh` makes
//! them): bit flips, byte insertions and
//! deletions, truncations, repeated slices and numbers replaced by extreme ones (`1e300`, `NaN`,
//! `-0`, `4294967295`). The binary files get their checksum recomputed half of the time, so the
//! mutations reach the decoder behind it. A panic, or one call running longer than 5 s, is a
//! finding: the input is written to `SEEDS/findings/` and the run exits with status 1. Parse
//! errors are the expected outcome and are only counted.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use markerless_container::{fnv1a64, CHECKSUM_LEN};
use markerless_geom::Camera;
use markerless_imu::{validate, ImuLog};
use markerless_optim::BalProblem;
use markerless_sfm::Scene;
use markerless_studio::{decode_map_bin, decode_map_json};
use markerless_track::Tracks;
use markerless_video::FrameTimes;

/// One call longer than this is a hang, s.
const HANG_S: u64 = 5;

/// A parser under test: its name, seed file, whether it is a checksummed binary, and the call.
struct Target {
    name: &'static str,
    seed: &'static str,
    checksummed: bool,
    parse: fn(&[u8]) -> bool,
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

const TARGETS: [Target; 8] = [
    Target {
        name: "camera.json",
        seed: "camera.json",
        checksummed: false,
        parse: |b| Camera::from_json_str(&text(b)).is_ok(),
    },
    Target {
        name: "frames.csv",
        seed: "frames.csv",
        checksummed: false,
        parse: |b| FrameTimes::parse(b, Path::new("frames.csv")).is_ok(),
    },
    Target {
        name: "IMU log",
        seed: "imu.csv",
        checksummed: false,
        parse: |b| ImuLog::parse(Path::new("imu.csv"), &text(b)).is_ok_and(|log| validate(&log).is_ok()),
    },
    Target {
        name: "BAL",
        seed: "problem.txt",
        checksummed: false,
        parse: |b| BalProblem::parse(&text(b), "problem.txt").is_ok(),
    },
    Target {
        name: "tracks.bin",
        seed: "tracks.bin",
        checksummed: true,
        parse: |b| Tracks::from_bytes(b, Path::new("tracks.bin")).is_ok(),
    },
    Target {
        name: "scene.bin",
        seed: "scene.bin",
        checksummed: true,
        parse: |b| Scene::from_bytes(b, Path::new("scene.bin")).is_ok(),
    },
    Target { name: "map.json", seed: "map.json", checksummed: false, parse: |b| decode_map_json(b).is_ok() },
    Target {
        name: "map.bin",
        seed: "map.bin",
        checksummed: true,
        parse: |b| decode_map_bin(b, Path::new("map.bin")).is_ok(),
    },
];

/// xorshift64*: a small seeded generator, enough for choosing mutations.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// Uniform in `0..n` (`n > 0`).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

const EXTREMES: [&[u8]; 8] = [b"1e300", b"NaN", b"-0", b"inf", b"4294967295", b"-1", b"0", b"1e-320"];

/// One to four random edits of `seed`.
fn mutate(seed: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        let at = rng.below(b.len() + 1);
        match rng.below(6) {
            0 if !b.is_empty() => {
                let i = at.min(b.len() - 1);
                b[i] ^= 1 << rng.below(8);
            }
            1 => b.insert(at, rng.next() as u8),
            2 if at < b.len() => {
                let n = 1 + rng.below(16).min(b.len() - at - 1);
                b.drain(at..at + n);
            }
            3 => b.truncate(at),
            4 if at < b.len() => {
                let end = (at + 1 + rng.below(64)).min(b.len());
                let slice = b[at..end].to_vec();
                b.splice(at..at, slice);
            }
            _ => {
                // Replace the number (or word) around `at` by an extreme one.
                let is_word = |c: u8| c.is_ascii_alphanumeric() || b".-+".contains(&c);
                let start = (0..at.min(b.len())).rev().take_while(|&i| is_word(b[i])).last().unwrap_or(at);
                let end = (at..b.len()).take_while(|&i| is_word(b[i])).last().map_or(at, |i| i + 1);
                b.splice(start..end.max(start), EXTREMES[rng.below(EXTREMES.len())].iter().copied());
            }
        }
    }
    b
}

/// Rewrites the trailing FNV-1a checksum so that the decoder behind it sees the mutation.
fn reseal(b: &mut [u8]) {
    if b.len() > CHECKSUM_LEN {
        let body = b.len() - CHECKSUM_LEN;
        let sum = fnv1a64(&b[..body]).to_le_bytes();
        b[body..].copy_from_slice(&sum);
    }
}

/// Writes a finding and stops the run.
fn finding(dir: &Path, target: &str, what: &str, input: &[u8]) -> ! {
    let findings = dir.join("findings");
    std::fs::create_dir_all(&findings).expect("findings folder");
    let file = findings.join(format!("{}-{what}", target.replace([' ', '.'], "_")));
    std::fs::write(&file, input).expect("finding written");
    eprintln!("FINDING: {target}: {what}; input in {}", file.display());
    std::process::exit(1);
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(seeds), Some(Ok(seconds))) = (args.get(1), args.get(2).map(|s| s.parse::<u64>())) else {
        eprintln!("usage: fuzz_parsers SEEDS SECONDS [SEED [TARGETS]]");
        std::process::exit(2);
    };
    let chosen: Option<Vec<&str>> = args.get(4).map(|t| t.split(',').collect());
    if let Some(unknown) = chosen.iter().flatten().find(|n| !TARGETS.iter().any(|t| t.name == **n)) {
        let names: Vec<&str> = TARGETS.iter().map(|t| t.name).collect();
        eprintln!("fuzz_parsers: no parser {unknown:?}; the parsers are {}", names.join(", "));
        std::process::exit(2);
    }
    let seeds = PathBuf::from(seeds);
    let mut rng = Rng(args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1) | 1);
    // Panics are findings, reported by the loop; keep the default hook from printing each one.
    std::panic::set_hook(Box::new(|_| {}));

    // The watchdog: `started` holds the current call's start (ms since `epoch`, 0 when idle).
    let epoch = Instant::now();
    let started = Arc::new(AtomicU64::new(0));
    let current: Arc<std::sync::Mutex<(String, Vec<u8>)>> = Arc::default();
    {
        let (started, current, seeds) = (started.clone(), current.clone(), seeds.clone());
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_millis(100));
            let s = started.load(Ordering::Relaxed);
            if s > 0 && (epoch.elapsed().as_millis() as u64).saturating_sub(s) > HANG_S * 1000 {
                let (name, input) = current.lock().expect("input lock").clone();
                finding(&seeds, &name, "hang", &input);
            }
        });
    }

    for target in TARGETS.iter().filter(|t| chosen.as_ref().is_none_or(|c| c.contains(&t.name))) {
        let seed = std::fs::read(seeds.join(target.seed))
            .unwrap_or_else(|e| panic!("{}: {e}", seeds.join(target.seed).display()));
        let (mut calls, mut accepted) = (0u64, 0u64);
        let end = Instant::now() + Duration::from_secs(seconds);
        while Instant::now() < end {
            let mut input = mutate(&seed, &mut rng);
            if target.checksummed && rng.below(2) == 0 {
                reseal(&mut input);
            }
            *current.lock().expect("input lock") = (target.name.to_owned(), input.clone());
            started.store(epoch.elapsed().as_millis() as u64 + 1, Ordering::Relaxed);
            let outcome = catch_unwind(AssertUnwindSafe(|| (target.parse)(&input)));
            started.store(0, Ordering::Relaxed);
            match outcome {
                Ok(ok) => accepted += ok as u64,
                Err(_) => finding(&seeds, target.name, "panic", &input),
            }
            calls += 1;
        }
        println!("{}: {calls} inputs in {seconds} s, {accepted} accepted, no panic or hang", target.name);
    }
}

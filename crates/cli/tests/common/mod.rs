//! Running the `markerless` binary from tests.

#![allow(dead_code)] // each test file uses its own part

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs the binary with `args`.
pub fn markerless(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_markerless")).args(args).output().expect("the binary runs")
}

/// Runs the binary with `args`, failing the test when it runs longer than `seconds` (it is
/// killed then): a guard against hangs.
pub fn markerless_within(seconds: u64, args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_markerless"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let start = Instant::now();
    while child.try_wait().expect("the child can be polled").is_none() {
        if start.elapsed() > Duration::from_secs(seconds) {
            let _ = child.kill();
            panic!("markerless {args:?} ran longer than {seconds} s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("the child's output")
}

/// What the run printed on stderr.
pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Runs a command with `--json` that must succeed and parses its stdout.
pub fn json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["--json"];
    all.extend(args);
    let out = markerless(&all);
    assert!(out.status.success(), "markerless {args:?} failed: {}", stderr(&out));
    serde_json::from_slice(&out.stdout).expect("--json prints one JSON object")
}

/// Runs a command that must fail with exit code 1 and one `error:` line containing `needle`.
pub fn refused(args: &[&str], needle: &str) {
    let out = markerless(args);
    let message = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "markerless {args:?}: {message}");
    assert!(message.starts_with("error: ") && message.contains(needle), "markerless {args:?}: {message}");
    assert_eq!(message.trim_end().lines().count(), 1, "markerless {args:?}: {message}");
}

/// Simulates the small walk the tests share (seed 3, 480×270, 16 s at 10 fps, MP4) into `dir`;
/// returns what `simulate` printed.
pub fn small_walk(dir: &Path) -> serde_json::Value {
    let args = ["simulate", "pile", "--seed", "3", "--width", "480", "--height", "270", "--seconds", "16"];
    let mut all = args.to_vec();
    all.extend(["--fps", "10", "--format", "mp4", "--out", path(dir)]);
    json(&all)
}

/// A temporary path as a command-line argument.
pub fn path(p: &Path) -> &str {
    p.to_str().expect("UTF-8 temporary path")
}

/// The project's shared real data (beside the repository); fails clearly when it is missing.
pub fn shared(rel: &str) -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data").join(rel);
    assert!(
        p.exists(),
        "{} missing: these tests need the project's shared data folder beside the repository (CI has it)",
        p.display()
    );
    p
}

//! Times rendering of a simulated clip (default: the standard 960×540, 30 fps, 20 s clip).
//!
//! `cargo run --release -p markerless-sim --example render_clip -- [seed] [out_dir] [seconds]`:
//! renders every frame in memory (no PNG encoding) and prints the wall time; with `out_dir` it
//! then also writes the whole dataset (PNG frames included) there and times that.

use std::time::Instant;

use markerless_sim::{Config, PileSim};
use rayon::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let seed = args.next().map(|s| s.parse()).transpose()?.unwrap_or(1);
    let out_dir = args.next();
    let seconds = args.next().map(|s| s.parse()).transpose()?.unwrap_or(Config::default().seconds);
    let config = Config { seed, seconds, ..Config::default() };
    let start = Instant::now();
    let sim = PileSim::new(&config)?;
    let setup = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let n = sim.frame_count();
    let checksum: u64 = (0..n)
        .into_par_iter()
        .map(|i| sim.render_frame(i).map(|img| img.as_slice().iter().map(|p| p[1] as u64).sum::<u64>()))
        .sum::<Result<u64, _>>()?;
    let render = start.elapsed().as_secs_f64();
    let gt = sim.ground_truth();
    println!(
        "seed {seed}: setup {setup:.2} s, {n} frames {}x{} rendered in {render:.1} s ({:.1} ms/frame, {} threads), volume {:.2} m³, checksum {checksum}",
        config.width,
        config.height,
        1e3 * render / n as f64,
        rayon::current_num_threads(),
        gt.volume_m3
    );
    if let Some(dir) = out_dir {
        let start = Instant::now();
        markerless_sim::write_recording(
            &config,
            dir.as_ref(),
            markerless_sim::ImageFormat::Png,
            &mut |_| {},
        )?;
        println!("wrote {dir} in {:.1} s", start.elapsed().as_secs_f64());
    }
    Ok(())
}

//! Detects a chessboard in each image given on the command line and prints the corner count,
//! the time and the first corner: `cargo run --release -p markerless-calib --example detect --
//! COLSxROWS IMAGE...`.

use markerless_calib::{detect_chessboard, BoardSize};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (c, r) = args[0].split_once('x').expect("board as COLSxROWS");
    let board = BoardSize { cols: c.parse().expect("cols"), rows: r.parse().expect("rows") };
    for path in &args[1..] {
        let img = markerless_image::load_gray(std::path::Path::new(path)).expect("image").to_f32();
        let t = std::time::Instant::now();
        let result = detect_chessboard(&img, board);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        match result {
            Ok(corners) => println!(
                "{path}: {} corners in {ms:.1} ms, first {:?} last {:?}",
                corners.len(),
                corners[0],
                corners[corners.len() - 1]
            ),
            Err(e) => println!("{path}: {e} ({ms:.1} ms)"),
        }
    }
}

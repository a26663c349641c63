//! Calibrates a folder of chessboard photos and prints the intrinsics, RMS and per-image
//! results: `cargo run --release -p markerless-calib --example calibrate -- DIR COLSxROWS
//! SQUARE_M [fisheye]`.

use markerless_calib::{calibrate_folder, BoardSize, Lens};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (c, r) = args[1].split_once('x').expect("board as COLSxROWS");
    let board = BoardSize { cols: c.parse().expect("cols"), rows: r.parse().expect("rows") };
    let square: f64 = args[2].parse().expect("square in metres");
    let lens = if args.get(3).is_some_and(|a| a == "fisheye") { Lens::KannalaBrandt } else { Lens::Pinhole };
    let result = calibrate_folder(std::path::Path::new(&args[0]), board, square, lens).expect("calibration");
    let cal = &result.calibration;
    println!("params {:?}\nstd {:?}", cal.camera.params(), cal.intrinsics_std);
    println!("rms {:.4} px, {} iterations, converged {}", cal.rms_px, cal.iterations, cal.converged);
    println!("detection {:.3} s, calibration {:.3} s", result.detection_s, result.calibration_s);
    let mut view = cal.views.iter();
    for d in &result.images {
        match &d.corners {
            Ok(_) => {
                let v = view.next().expect("one view per detection");
                println!(
                    "{}: rms {:.3} px{}",
                    d.path.display(),
                    v.rms_px,
                    if v.outlier { " OUTLIER" } else { "" }
                );
            }
            Err(e) => println!("{}: rejected: {e}", d.path.display()),
        }
    }
}

//! Shared test fixtures: synthetic board poses, exact corner projections and an analytic,
//! antialiased rasterisation of a chessboard through a camera model.

#![allow(dead_code)] // each test binary uses a subset

use markerless_calib::{board_points, BoardSize};
use markerless_geom::{so3_exp, Camera, Se3};
use markerless_image::GrayF32Image;
use nalgebra::{Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `n` board poses `cam_from_board` looking at the board centre from `distance` metres, tilted
/// up to `max_tilt` radians about random in-plane axes and rolled at random (seeded).
pub fn board_poses(
    board: BoardSize,
    square: f64,
    n: usize,
    distance: f64,
    max_tilt: f64,
    seed: u64,
) -> Vec<Se3> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let centre =
        Vector3::new((board.cols - 1) as f64 * square / 2.0, (board.rows - 1) as f64 * square / 2.0, 0.0);
    (0..n)
        .map(|_| {
            let axis_angle: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
            let tilt = rng.gen_range(0.3 * max_tilt..max_tilt);
            let roll = rng.gen_range(-0.4..0.4);
            let r = so3_exp(&Vector3::new(axis_angle.cos() * tilt, axis_angle.sin() * tilt, roll));
            // Board centre in front of the camera, shifted a little off axis.
            let offset = Vector3::new(rng.gen_range(-0.15..0.15), rng.gen_range(-0.15..0.15), 1.0) * distance;
            Se3::new(r, offset - r * centre)
        })
        .collect()
}

/// Exact pixel positions of the board's inner corners seen from `pose`.
pub fn project_corners(camera: &Camera, pose: &Se3, board: BoardSize, square: f64) -> Vec<Vector2<f64>> {
    board_points(board, square)
        .iter()
        .map(|x| camera.project(&pose.act(x)).expect("corner in view"))
        .collect()
}

/// Bearings of `k × k` sub-samples per pixel, row-major per pixel then sub-sample.
pub fn pixel_rays(camera: &Camera, k: usize) -> Vec<Option<Vector3<f64>>> {
    let (w, h) = (camera.width() as usize, camera.height() as usize);
    let mut rays = Vec::with_capacity(w * h * k * k);
    for y in 0..h {
        for x in 0..w {
            for sy in 0..k {
                for sx in 0..k {
                    let u = x as f64 - 0.5 + (sx as f64 + 0.5) / k as f64;
                    let v = y as f64 - 0.5 + (sy as f64 + 0.5) / k as f64;
                    rays.push(camera.unproject(&Vector2::new(u, v)));
                }
            }
        }
    }
    rays
}

/// Renders the board (black square at the first corner's top-left, a one-square white margin,
/// grey 128 beyond) from `pose`, averaging the `k × k` sub-sample `rays` of [`pixel_rays`];
/// intensities 30 (black) to 220 (white).
pub fn render_board(
    rays: &[Option<Vector3<f64>>],
    (w, h): (usize, usize),
    k: usize,
    pose: &Se3,
    board: BoardSize,
    square: f64,
) -> GrayF32Image {
    // Board frame: camera centre c and ray directions; intersect with z = 0.
    let board_from_cam = pose.inverse();
    let c = board_from_cam.act(&Vector3::zeros());
    let r = board_from_cam.rotation;
    let shade = |d: &Vector3<f64>| -> f32 {
        let d = r * d;
        if d.z.abs() < 1e-12 {
            return 128.0;
        }
        let s = -c.z / d.z;
        if s <= 0.0 {
            return 128.0;
        }
        let p = c + d * s;
        let (i, j) = ((p.x / square).floor() as i64, (p.y / square).floor() as i64);
        let (cols, rows) = (board.cols as i64, board.rows as i64);
        if i < -2 || j < -2 || i > cols || j > rows {
            128.0
        } else if i < -1 || j < -1 || i >= cols || j >= rows {
            220.0
        } else if (i + j).rem_euclid(2) == 1 {
            30.0
        } else {
            220.0
        }
    };
    let n = (k * k) as f32;
    GrayF32Image::from_fn(w, h, |x, y| {
        let base = (y * w + x) * k * k;
        rays[base..base + k * k].iter().map(|d| d.as_ref().map_or(128.0, shade)).sum::<f32>() / n
    })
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

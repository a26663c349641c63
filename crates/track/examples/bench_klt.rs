//! KLT benchmark harness, run by `bench/track/run.sh` next to the OpenCV script.
//!
//! `bench_klt speed --frames DIR [--threads N]`: for every consecutive pair of the PNG frames in
//! DIR (sorted by name), detect up to 1100 Shi–Tomasi corners in the first frame (quality 0.01,
//! min distance 8 px, block 3) and track them forward and backward (21×21 window, 4 pyramid
//! levels, 30 iterations / 0.01 px, forward–backward ≤ 1 px). Each frame is converted to f32 and
//! gets its pyramid once. Prints one JSON line with ms/frame (frames loaded beforehand).
//!
//! `bench_klt accuracy --image PNG --out DIR`: warps a real image by known affine motions
//! (bilinear resampling), saves each pair as 8-bit PNGs with our corners of the first image and
//! their true positions in the second (`corners.csv`), tracks them with our tracker and writes
//! `ours.csv` (`x,y` or empty when lost), for the OpenCV script to compare on the same corners.
//!
//! `--threads 0` (default) uses all cores.

use std::path::{Path, PathBuf};
use std::time::Instant;

use markerless_image::{
    good_features_to_track, load_gray, sample_bilinear, save_gray, GoodFeaturesParams, GrayF32Image,
    GrayImage, Image, Pyramid,
};
use markerless_track::{track_points_fb, LkParams};

const FB_THRESHOLD: f32 = 1.0;

fn detector() -> GoodFeaturesParams {
    GoodFeaturesParams { max_corners: 1100, quality_level: 0.01, min_distance: 8.0, block_size: 3 }
}

fn lk() -> LkParams {
    LkParams { window: 21, levels: 4, max_iterations: 30, epsilon: 0.01, ..LkParams::default() }
}

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned()
}

fn required(args: &[String], name: &str) -> Result<String, String> {
    arg(args, name).ok_or_else(|| format!("missing {name} VALUE"))
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let threads: usize = arg(&args, "--threads").map_or(Ok(0), |t| t.parse()).unwrap_or_else(|e| {
        eprintln!("error: --threads: {e}");
        std::process::exit(2)
    });
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
    let result = pool.install(|| match args.first().map(String::as_str) {
        Some("speed") => required(&args, "--frames").and_then(|d| speed(Path::new(&d))),
        Some("accuracy") => required(&args, "--image")
            .and_then(|i| required(&args, "--out").map(|o| (i, o)))
            .and_then(|(i, o)| accuracy(Path::new(&i), Path::new(&o))),
        _ => Err("usage: bench_klt speed --frames DIR [--threads N] | accuracy --image PNG --out DIR".into()),
    });
    if let Err(e) = result {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

/// CPU time of the whole process (all threads), seconds, from `/proc/self/stat` (clock ticks
/// of 10 ms; Linux only, 0 elsewhere). Robust to other processes competing for the cores.
fn process_cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<f64> = rest.split_whitespace().skip(11).take(2).filter_map(|v| v.parse().ok()).collect();
    f.iter().sum::<f64>() / 100.0
}

fn speed(dir: &Path) -> Result<(), String> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "png"))
        .collect();
    paths.sort();
    if paths.len() < 2 {
        return Err(format!("{}: need at least 2 PNG frames", dir.display()));
    }
    let frames: Vec<GrayImage> =
        paths.iter().map(|p| load_gray(p).map_err(|e| e.to_string())).collect::<Result<_, _>>()?;
    let (params, det) = (lk(), detector());
    // Warm-up pass (page faults, thread start), then the timed pass.
    for timed in [false, true] {
        let start = Instant::now();
        let cpu_start = process_cpu_seconds();
        let (mut corners_total, mut tracked_total) = (0usize, 0usize);
        let (mut detect_s, mut pyramid_s) = (0.0f64, 0.0f64);
        let mut prev_f32 = frames[0].to_f32();
        let mut prev = Pyramid::build(&prev_f32, params.levels).map_err(|e| e.to_string())?;
        for frame in &frames[1..] {
            let t0 = Instant::now();
            let corners = good_features_to_track(&prev_f32, &det, None).map_err(|e| e.to_string())?;
            detect_s += t0.elapsed().as_secs_f64();
            let pts: Vec<[f32; 2]> = corners.iter().map(|c| [c.x, c.y]).collect();
            let t0 = Instant::now();
            let next_f32 = frame.to_f32();
            let next = Pyramid::build(&next_f32, params.levels).map_err(|e| e.to_string())?;
            pyramid_s += t0.elapsed().as_secs_f64();
            let out = track_points_fb(&prev, &next, &pts, None, &params, FB_THRESHOLD);
            corners_total += pts.len();
            tracked_total += out.iter().filter(|q| q.is_some()).count();
            prev = next;
            prev_f32 = next_f32;
        }
        if timed {
            let pairs = frames.len() - 1;
            let ms = start.elapsed().as_secs_f64() * 1e3 / pairs as f64;
            let cpu_ms = (process_cpu_seconds() - cpu_start) * 1e3 / pairs as f64;
            let (w, h) = frames[0].size();
            println!(
                "{{\"impl\":\"markerless\",\"width\":{w},\"height\":{h},\"threads\":{},\"pairs\":{pairs},\"ms_per_frame\":{ms:.3},\"cpu_ms_per_frame\":{cpu_ms:.3},\"gftt_ms_per_frame\":{:.3},\"pyramid_ms_per_frame\":{:.3},\"corners_per_frame\":{:.1},\"tracked_per_frame\":{:.1}}}",
                rayon::current_num_threads(),
                detect_s * 1e3 / pairs as f64,
                pyramid_s * 1e3 / pairs as f64,
                corners_total as f64 / pairs as f64,
                tracked_total as f64 / pairs as f64
            );
        }
    }
    Ok(())
}

/// A 2-D affine map `p ↦ A p + t`, pixels.
#[derive(Clone, Copy)]
struct Affine {
    a: [[f32; 2]; 2],
    t: [f32; 2],
}

impl Affine {
    fn similarity(angle: f32, scale: f32, centre: [f32; 2], shift: [f32; 2]) -> Self {
        let (c, s) = (scale * angle.cos(), scale * angle.sin());
        let a = [[c, -s], [s, c]];
        let t = [
            centre[0] - a[0][0] * centre[0] - a[0][1] * centre[1] + shift[0],
            centre[1] - a[1][0] * centre[0] - a[1][1] * centre[1] + shift[1],
        ];
        Self { a, t }
    }

    fn apply(&self, p: [f32; 2]) -> [f32; 2] {
        [
            self.a[0][0] * p[0] + self.a[0][1] * p[1] + self.t[0],
            self.a[1][0] * p[0] + self.a[1][1] * p[1] + self.t[1],
        ]
    }

    fn inverse_apply(&self, q: [f32; 2]) -> [f32; 2] {
        let [[a, b], [c, d]] = self.a;
        let det = a * d - b * c;
        let (x, y) = (q[0] - self.t[0], q[1] - self.t[1]);
        [(d * x - b * y) / det, (-c * x + a * y) / det]
    }
}

fn accuracy(image: &Path, out: &Path) -> Result<(), String> {
    let src = load_gray(image).map_err(|e| e.to_string())?;
    let a = src.to_f32();
    let (w, h) = a.size();
    let centre = [w as f32 / 2.0, h as f32 / 2.0];
    let motions = [
        ("shift", Affine::similarity(0.0, 1.0, centre, [3.37, -2.18])),
        ("large_shift", Affine::similarity(0.0, 1.0, centre, [-14.6, 9.3])),
        ("rotate_scale", Affine::similarity(0.03, 1.02, centre, [1.7, 2.9])),
    ];
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let stem = image.file_stem().and_then(|s| s.to_str()).unwrap_or("image");
    for (name, m) in motions {
        let dir = out.join(format!("{stem}_{name}"));
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        // Pixel q of the second image shows the first image at m⁻¹(q); outside reads 0.
        let b: GrayF32Image = Image::from_fn(w, h, |x, y| {
            let p = m.inverse_apply([x as f32, y as f32]);
            sample_bilinear(&a, p[0], p[1]).unwrap_or(0.0)
        });
        let b8 = b.to_u8();
        save_gray(&src, &dir.join("a.png")).map_err(|e| e.to_string())?;
        save_gray(&b8, &dir.join("b.png")).map_err(|e| e.to_string())?;
        let corners = good_features_to_track(&a, &detector(), None).map_err(|e| e.to_string())?;
        let pts: Vec<[f32; 2]> = corners.iter().map(|c| [c.x, c.y]).collect();
        let mut csv = String::from("x,y,true_x,true_y\n");
        for p in &pts {
            let t = m.apply(*p);
            csv.push_str(&format!("{},{},{},{}\n", p[0], p[1], t[0], t[1]));
        }
        std::fs::write(dir.join("corners.csv"), csv).map_err(|e| e.to_string())?;
        let params = lk();
        let pa = Pyramid::build(&a, params.levels).map_err(|e| e.to_string())?;
        let pb = Pyramid::build(&b8.to_f32(), params.levels).map_err(|e| e.to_string())?;
        let found = track_points_fb(&pa, &pb, &pts, None, &params, FB_THRESHOLD);
        let mut csv = String::from("x,y\n");
        for q in &found {
            match q {
                Some(q) => csv.push_str(&format!("{},{}\n", q[0], q[1])),
                None => csv.push_str(",\n"),
            }
        }
        std::fs::write(dir.join("ours.csv"), csv).map_err(|e| e.to_string())?;
        println!("{}", dir.display());
    }
    Ok(())
}

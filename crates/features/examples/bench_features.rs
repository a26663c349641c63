//! Benchmark harness for `bench/features/run.sh` (prints JSON lines):
//!
//! - `speed THREADS REPS MANIFEST`: ms per image of SIFT and ORB on each pair's source image,
//!   and of brute-force matching (SIFT L2, ORB Hamming) of the source against the warped image.
//! - `warps OUT IMAGE...`: writes exactly known similarity warps of each image (8-bit PNG) and
//!   prints one manifest line per warp.
//! - `sizes OUT IMAGE...`: resamples each image (centre crop to 16:9) to 1920×1080 and 960×540
//!   and writes a known homography warp of each; one manifest line per size.
//! - `profile ALGO REPS IMAGE`: runs only `sift` or `orb` REPS times on one image on the current
//!   thread (for `perf stat` / `perf record`), printing the keypoint count and a checksum of all
//!   keypoints and descriptors (to compare builds bit for bit).
//! - `accuracy MANIFEST [sift|orb]`: SIFT and ORB (or only the one named) repeatability and
//!   match precision on every warp.
//! - `ring PAR`: verified SIFT matches of ring neighbours (< 30° apart) against the true cameras.
//! - `search CHECKS QUERY IMAGE...`: one image's SIFT descriptors against all the others' pooled:
//!   brute force vs the k-d tree (build and query ms, agreement of the nearest neighbour).

use markerless_features::*;
use markerless_geom::two_view::sampson_error;
use markerless_geom::{rotation_distance, Camera, Se3};
use markerless_image::{load_gray, sample_bilinear, save_gray, GrayF32Image, Image};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector2, Vector3};
use std::path::{Path, PathBuf};
use std::time::Instant;

type Res<T> = Result<T, Box<dyn std::error::Error + Send + Sync>>;

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("speed") => speed(args[1].parse()?, args[2].parse()?, Path::new(&args[3])),
        Some("warps") => warps(Path::new(&args[1]), &args[2..]),
        Some("profile") => profile(&args[1], args[2].parse()?, Path::new(&args[3])),
        Some("sizes") => sizes(Path::new(&args[1]), &args[2..]),
        Some("accuracy") => accuracy(Path::new(&args[1]), args.get(2).map(String::as_str)),
        Some("ring") => ring(Path::new(&args[1])),
        Some("search") => search(args[1].parse()?, Path::new(&args[2]), &args[3..]),
        _ => Err("usage: bench_features speed THREADS REPS MANIFEST | warps OUT IMAGE... | sizes OUT IMAGE... | profile ALGO REPS IMAGE | accuracy MANIFEST [sift|orb] | ring PAR | search CHECKS QUERY IMAGE...".into()),
    }
}

fn gray(path: &Path) -> Res<GrayF32Image> {
    Ok(load_gray(path)?.to_f32())
}

/// Best-of-`reps` wall time of `f`, milliseconds.
fn best_ms<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..reps.max(1) {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed().as_secs_f64() * 1e3);
        out = Some(r);
    }
    (best, out.expect("at least one repetition"))
}

/// CPU time of the calling thread, ms (`/proc/thread-self/schedstat`; NaN where unavailable).
fn thread_cpu_ms() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse::<f64>().ok()))
        .map_or(f64::NAN, |ns| ns * 1e-6)
}

/// Best-of-`reps` wall time and mean calling-thread CPU time of `f`, ms. The CPU time is what
/// a one-thread run costs regardless of the machine's load; the kernel updates it at scheduler
/// ticks (a few ms), so it is averaged over the repetitions.
fn best_wall_cpu<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, f64, T) {
    let mut wall = f64::INFINITY;
    let mut out = None;
    let c = thread_cpu_ms();
    for _ in 0..reps.max(1) {
        let t = Instant::now();
        let r = f();
        wall = wall.min(t.elapsed().as_secs_f64() * 1e3);
        out = Some(r);
    }
    (wall, (thread_cpu_ms() - c) / reps.max(1) as f64, out.expect("at least one repetition"))
}

/// Repetitions of ORB, cheap enough for ten (steadier CPU means).
fn orb_reps(reps: usize) -> usize {
    reps.max(10)
}

/// Repetitions of a brute-force match of `n × m` descriptors: one when it takes seconds.
fn match_reps(reps: usize, n: usize, m: usize) -> usize {
    if n * m > 50_000_000 {
        1
    } else {
        reps
    }
}

fn speed(threads: usize, reps: usize, manifest: &Path) -> Res<()> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    pool.install(|| -> Res<()> {
        for line in std::fs::read_to_string(manifest)?.lines().filter(|l| !l.trim().is_empty()) {
            let (src, dst) = (field(line, "src")?, field(line, "warped")?);
            let (i1, i2) = (gray(Path::new(src))?, gray(Path::new(dst))?);
            let size = format!("{}x{}", i1.width(), i1.height());
            let (ms, cpu, f1) = best_wall_cpu(reps, || sift(&i1, &SiftParams::default()).unwrap());
            println!(r#"{{"impl":"markerless","algo":"sift","image":"{src}","size":"{size}","threads":{threads},"ms":{ms:.2},"cpu_ms":{cpu:.2},"keypoints":{}}}"#, f1.keypoints.len());
            let (ms, cpu, o1) = best_wall_cpu(orb_reps(reps), || orb(&i1, &OrbParams::default()).unwrap());
            println!(r#"{{"impl":"markerless","algo":"orb","image":"{src}","size":"{size}","threads":{threads},"ms":{ms:.2},"cpu_ms":{cpu:.2},"keypoints":{}}}"#, o1.keypoints.len());
            let (f2, o2) = (sift(&i2, &SiftParams::default())?, orb(&i2, &OrbParams::default())?);
            let p = MatchParams::default();
            let r = match_reps(reps, f1.keypoints.len(), f2.keypoints.len());
            let (ms, cpu, m) =
                best_wall_cpu(r, || match_float(&f1.descriptors, &f2.descriptors, SIFT_DIM, &p).unwrap());
            println!(
                r#"{{"impl":"markerless","algo":"match_sift","image":"{src}","size":"{size}","threads":{threads},"ms":{ms:.2},"cpu_ms":{cpu:.2},"query":{},"train":{},"matches":{}}}"#,
                f1.keypoints.len(),
                f2.keypoints.len(),
                m.len()
            );
            let (ms, cpu, m) = best_wall_cpu(orb_reps(reps), || match_binary(&o1.descriptors, &o2.descriptors, &p).unwrap());
            println!(
                r#"{{"impl":"markerless","algo":"match_orb","image":"{src}","size":"{size}","threads":{threads},"ms":{ms:.2},"cpu_ms":{cpu:.2},"query":{},"train":{},"matches":{}}}"#,
                o1.keypoints.len(),
                o2.keypoints.len(),
                m.len()
            );
        }
        Ok(())
    })
}

fn profile(algo: &str, reps: usize, image: &Path) -> Res<()> {
    let img = gray(image)?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let (n, words) = pool.install(|| -> Res<(usize, Vec<u64>)> {
        let mut out = (0, Vec::new());
        for _ in 0..reps {
            out = match algo {
                "sift" => {
                    let f = sift(&img, &SiftParams::default())?;
                    let d = f.descriptors.iter().map(|v| u64::from(v.to_bits()));
                    (f.keypoints.len(), keypoint_words(&f.keypoints).chain(d).collect())
                }
                "orb" => {
                    let f = orb(&img, &OrbParams::default())?;
                    let d = f.descriptors.iter().flatten().copied();
                    (f.keypoints.len(), keypoint_words(&f.keypoints).chain(d).collect())
                }
                _ => return Err(format!("profile: unknown algorithm {algo} (sift or orb)").into()),
            };
        }
        Ok(out)
    })?;
    println!("{algo}: {n} keypoints, checksum {:016x}", fnv1a(&words));
    Ok(())
}

/// Every field of every keypoint as raw bits.
fn keypoint_words(kps: &[Keypoint]) -> impl Iterator<Item = u64> + '_ {
    kps.iter().flat_map(|k| {
        [k.x, k.y, k.size, k.angle, k.response]
            .map(|v| u64::from(v.to_bits()))
            .into_iter()
            .chain([k.octave as u64])
    })
}

/// 64-bit FNV-1a hash of `words` (little-endian bytes): equal outputs give equal checksums.
fn fnv1a(words: &[u64]) -> u64 {
    words
        .iter()
        .flat_map(|w| w.to_le_bytes())
        .fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// The similarity warps measured: (name, rotation °, scale).
const WARPS: [(&str, f32, f32); 4] = [
    ("rot15", 15.0, 1.0),
    ("rot45", 45.0, 1.0),
    ("scale0.7_rot-30", -30.0, 0.7),
    ("scale1.4_rot60", 60.0, 1.4),
];

/// A 3×3 homography, row-major, mapping source pixels to warped-image pixels.
type Homography = [f32; 9];

fn apply(h: &Homography, x: f32, y: f32) -> [f32; 2] {
    let w = h[6] * x + h[7] * y + h[8];
    [(h[0] * x + h[1] * y + h[2]) / w, (h[3] * x + h[4] * y + h[5]) / w]
}

fn invert(h: &Homography) -> Res<Homography> {
    let m = Matrix3::from_row_slice(h).cast::<f64>().try_inverse().ok_or("singular homography")?;
    Ok(std::array::from_fn(|k| m[(k / 3, k % 3)] as f32))
}

/// `img` warped by `h` onto a `w × h` canvas (bilinear, 0 outside), pre-blurred by
/// `0.5·√(1/s² − 1)` when `h` shrinks by `s` < 1 so that it does not alias.
fn warp(img: &GrayF32Image, hom: &Homography, scale: f32, (w, h): (usize, usize)) -> Res<GrayF32Image> {
    let source = if scale < 0.95 {
        markerless_image::gaussian_blur(img, 0.5 * (1.0 / (scale * scale) - 1.0).sqrt())?
    } else {
        img.clone()
    };
    let inv = invert(hom)?;
    Ok(Image::from_fn(w, h, |x, y| {
        let [px, py] = apply(&inv, x as f32, y as f32);
        sample_bilinear(&source, px, py).unwrap_or(0.0)
    }))
}

/// Writes `warped` next to `src` and prints its manifest line.
fn emit(src: &Path, dst: &Path, warped: &GrayF32Image, name: &str, hom: &Homography, scale: f32) -> Res<()> {
    save_gray(&warped.to_u8(), dst)?;
    let hs: Vec<String> = hom.iter().map(|v| v.to_string()).collect();
    println!(
        r#"{{"src":"{}","warped":"{}","warp":"{name}","h":[{}],"scale":{scale}}}"#,
        src.display(),
        dst.display(),
        hs.join(",")
    );
    Ok(())
}

/// Rotation by `deg` and scaling by `scale` about the centre of a `w × h` image, plus the
/// projective terms `(px, py)` (1/pixels), as a homography.
fn about_centre(deg: f32, scale: f32, (px, py): (f32, f32), (w, h): (usize, usize)) -> Homography {
    let (c, s) = (scale * deg.to_radians().cos(), scale * deg.to_radians().sin());
    let (cx, cy) = (w as f32 / 2.0, h as f32 / 2.0);
    let to = Matrix3::new(1.0, 0.0, cx, 0.0, 1.0, cy, 0.0, 0.0, 1.0);
    let from = Matrix3::new(1.0, 0.0, -cx, 0.0, 1.0, -cy, 0.0, 0.0, 1.0);
    let m = to * Matrix3::new(c, -s, 0.0, s, c, 0.0, px, py, 1.0) * from;
    std::array::from_fn(|k| m[(k / 3, k % 3)] / m[(2, 2)])
}

fn stem(path: &str) -> String {
    Path::new(path).file_stem().and_then(|s| s.to_str()).unwrap_or("image").to_owned()
}

fn warps(out: &Path, images: &[String]) -> Res<()> {
    std::fs::create_dir_all(out)?;
    for path in images {
        let img = gray(Path::new(path))?;
        let stem = stem(path);
        let src = out.join(format!("{stem}.png"));
        save_gray(&img.to_u8(), &src)?;
        for (name, deg, scale) in WARPS {
            let hom = about_centre(deg, scale, (0.0, 0.0), img.size());
            let warped = warp(&img, &hom, scale, img.size())?;
            emit(&src, &out.join(format!("{stem}_{name}.png")), &warped, name, &hom, scale)?;
        }
    }
    Ok(())
}

/// Benchmark image sizes (16:9).
const SIZES: [(usize, usize); 2] = [(1920, 1080), (960, 540)];

/// `img`'s centred 16:9 crop resampled to `size` (bilinear, pre-blurred when shrinking).
fn resample(img: &GrayF32Image, (w, h): (usize, usize)) -> Res<GrayF32Image> {
    let (iw, ih) = (img.width() as f32, img.height() as f32);
    let (cw, ch) = if iw * 9.0 > ih * 16.0 { (ih * 16.0 / 9.0, ih) } else { (iw, iw * 9.0 / 16.0) };
    let s = w as f32 / cw;
    let (x0, y0) = ((iw - cw) / 2.0, (ih - ch) / 2.0);
    // Output pixel centres map to crop coordinates (x + ½)/s − ½.
    let t = [x0 + 0.5 / s - 0.5, y0 + 0.5 / s - 0.5];
    let hom = [s, 0.0, -s * t[0], 0.0, s, -s * t[1], 0.0, 0.0, 1.0];
    warp(img, &hom, s, (w, h))
}

fn sizes(out: &Path, images: &[String]) -> Res<()> {
    std::fs::create_dir_all(out)?;
    for path in images {
        let img = gray(Path::new(path))?;
        for size in SIZES {
            let base = resample(&img, size)?;
            let stem = format!("{}_{}x{}", stem(path), size.0, size.1);
            let src = out.join(format!("{stem}.png"));
            save_gray(&base.to_u8(), &src)?;
            // A mild viewpoint change: 10° rotation, 0.9 scale and a perspective tilt.
            let hom = about_centre(10.0, 0.9, (0.15 / size.0 as f32, -0.1 / size.1 as f32), size);
            let warped = warp(&base, &hom, 0.9, size)?;
            emit(&src, &out.join(format!("{stem}_homography.png")), &warped, "homography", &hom, 0.9)?;
        }
    }
    Ok(())
}

/// The value of `"key":` in a flat JSON line (strings unquoted, arrays as their inner text).
fn field<'a>(line: &'a str, key: &str) -> Res<&'a str> {
    let start = line.find(&format!("\"{key}\":")).ok_or(format!("no {key} in {line}"))? + key.len() + 3;
    let rest = &line[start..];
    let close = match rest.as_bytes().first() {
        Some(b'"') => '"',
        Some(b'[') => ']',
        _ => return Ok(rest.split([',', '}']).next().unwrap_or("")),
    };
    let inner = &rest[1..];
    Ok(&inner[..inner.find(close).ok_or("unterminated")?])
}

fn numbers(s: &str) -> Res<Vec<f32>> {
    Ok(s.split(',').map(|v| v.trim().parse()).collect::<Result<_, _>>()?)
}

/// Fraction of `a`'s keypoints (mapped inside `b`'s image) with a keypoint of `b` within
/// `tol` px whose size is within 1.5× of the mapped size.
fn repeatability(
    a: &[Keypoint],
    b: &[Keypoint],
    map: &impl Fn(f32, f32) -> [f32; 2],
    scale: f32,
    w: usize,
    h: usize,
) -> f64 {
    let tol = 1.5 * scale.max(1.0);
    let (mut visible, mut found) = (0usize, 0usize);
    for k in a {
        let p = map(k.x, k.y);
        if !(p[0] >= 16.0 && p[1] >= 16.0 && p[0] <= w as f32 - 17.0 && p[1] <= h as f32 - 17.0) {
            continue;
        }
        visible += 1;
        let want = k.size * scale;
        if b.iter()
            .any(|q| (q.x - p[0]).hypot(q.y - p[1]) < tol && q.size / want < 1.5 && want / q.size < 1.5)
        {
            found += 1;
        }
    }
    found as f64 / visible.max(1) as f64
}

fn accuracy(manifest: &Path, only: Option<&str>) -> Res<()> {
    let run = |algo: &str| only.is_none_or(|o| o == algo);
    for line in std::fs::read_to_string(manifest)?.lines().filter(|l| !l.trim().is_empty()) {
        let (src, dst, warp) = (field(line, "src")?, field(line, "warped")?, field(line, "warp")?);
        let (hv, scale) = (numbers(field(line, "h")?)?, field(line, "scale")?.parse::<f32>()?);
        let hom: Homography = hv.try_into().map_err(|_| format!("h needs 9 values in {line}"))?;
        let map = |x: f32, y: f32| apply(&hom, x, y);
        let (i1, i2) = (gray(Path::new(src))?, gray(Path::new(dst))?);
        let (w, h) = i2.size();
        let correct = |p: &Keypoint, q: &Keypoint| {
            let m = map(p.x, p.y);
            (m[0] - q.x).hypot(m[1] - q.y) < 3.0
        };
        if run("sift") {
            let (f1, f2) = (sift(&i1, &SiftParams::default())?, sift(&i2, &SiftParams::default())?);
            let m = match_float(&f1.descriptors, &f2.descriptors, SIFT_DIM, &MatchParams::default())?;
            let ok = m.iter().filter(|m| correct(&f1.keypoints[m.query], &f2.keypoints[m.train])).count();
            let rep = repeatability(&f1.keypoints, &f2.keypoints, &map, scale, w, h);
            println!(
                r#"{{"impl":"markerless","algo":"sift","src":"{src}","warp":"{warp}","keypoints":{},"matches":{},"correct":{ok},"repeatability":{rep:.4}}}"#,
                f1.keypoints.len(),
                m.len()
            );
        }
        if !run("orb") {
            continue;
        }
        let (o1, o2) = (orb(&i1, &OrbParams::default())?, orb(&i2, &OrbParams::default())?);
        let m = match_binary(&o1.descriptors, &o2.descriptors, &MatchParams::default())?;
        let ok = m.iter().filter(|m| correct(&o1.keypoints[m.query], &o2.keypoints[m.train])).count();
        println!(
            r#"{{"impl":"markerless","algo":"orb","src":"{src}","warp":"{warp}","keypoints":{},"matches":{},"correct":{ok}}}"#,
            o1.keypoints.len(),
            m.len()
        );
    }
    Ok(())
}

fn ring(par: &Path) -> Res<()> {
    let text = std::fs::read_to_string(par)?;
    let dir = par.parent().unwrap_or(Path::new("."));
    let views: Vec<(PathBuf, Camera, Se3)> = text
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|line| -> Res<_> {
            let mut it = line.split_whitespace();
            let name = it.next().ok_or("empty line")?;
            let v: Vec<f64> = it.map(str::parse).collect::<Result<_, _>>()?;
            let camera = Camera::pinhole(640, 480, v[0], v[4], v[2], v[5])?;
            let r = Rotation3::from_matrix_unchecked(Matrix3::from_row_slice(&v[9..18]));
            Ok((
                dir.join(name),
                camera,
                Se3::new(UnitQuaternion::from_rotation_matrix(&r), Vector3::new(v[18], v[19], v[20])),
            ))
        })
        .collect::<Res<_>>()?;
    let feats: Vec<SiftFeatures> =
        views.iter().map(|v| Ok(sift(&gray(&v.0)?, &SiftParams::default())?)).collect::<Res<_>>()?;
    for i in 0..views.len() - 1 {
        let (v1, v2) = (&views[i], &views[i + 1]);
        let rel = v2.2 * v1.2.inverse();
        if rel.rotation.angle().to_degrees() > 30.0 {
            continue;
        }
        let kinv = |c: &Camera| {
            let ((fx, fy), (cx, cy)) = (c.focal(), c.principal_point());
            Matrix3::new(fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0).try_inverse().expect("invertible K")
        };
        let f_true = kinv(&v2.1).transpose()
            * markerless_geom::lie::hat(&rel.translation)
            * rel.rotation.to_rotation_matrix().into_inner()
            * kinv(&v1.1);
        let (a, b) = (&feats[i], &feats[i + 1]);
        let m = match_float(&a.descriptors, &b.descriptors, SIFT_DIM, &MatchParams::default())?;
        let px = |f: &SiftFeatures, k: usize| Vector2::new(f.keypoints[k].x as f64, f.keypoints[k].y as f64);
        let x1: Vec<_> = m.iter().map(|m| px(a, m.query)).collect();
        let x2: Vec<_> = m.iter().map(|m| px(b, m.train)).collect();
        let good = |idx: &mut dyn Iterator<Item = usize>| {
            let e: Vec<f64> = idx.map(|k| sampson_error(&f_true, &x1[k], &x2[k]).sqrt()).collect();
            (e.iter().filter(|&&v| v < 2.0).count(), e.len())
        };
        let (pg, pn) = good(&mut (0..x1.len()));
        let g = verify_calibrated(&v1.1, &v2.1, &x1, &x2, &VerifyParams::default())?;
        let (ig, in_) = good(&mut g.inliers.iter().copied());
        let rot =
            g.cam2_from_cam1.map_or(f64::NAN, |p| rotation_distance(&p.rotation, &rel.rotation).to_degrees());
        println!(
            r#"{{"impl":"markerless","pair":"{}-{}","putative":{pn},"putative_good":{pg},"inliers":{in_},"inliers_good":{ig},"rotation_error_deg":{rot:.3},"config":"{:?}"}}"#,
            i + 1,
            i + 2,
            g.config
        );
    }
    Ok(())
}

fn search(checks: usize, query: &Path, database: &[String]) -> Res<()> {
    let q = sift(&gray(query)?, &SiftParams::default())?;
    let mut pooled = Vec::new();
    for path in database {
        pooled.extend(sift(&gray(Path::new(path))?, &SiftParams::default())?.descriptors);
    }
    let n = pooled.len() / SIFT_DIM;
    let loose = MatchParams { ratio: 1.0, mutual: false, ..MatchParams::default() };
    let (brute_ms, exact) = best_ms(3, || match_float(&q.descriptors, &pooled, SIFT_DIM, &loose).unwrap());
    let (build_ms, tree) = best_ms(3, || KdTree::build(&pooled, SIFT_DIM).unwrap());
    let (query_ms, approx) = best_ms(3, || match_approx(&q.descriptors, &tree, 1.0, checks).unwrap());
    let same = exact.iter().zip(&approx).filter(|(a, b)| a.train == b.train).count();
    println!(
        r#"{{"impl":"markerless","algo":"search","checks":{checks},"queries":{},"database":{n},"brute_ms":{brute_ms:.2},"build_ms":{build_ms:.2},"query_ms":{query_ms:.2},"same_nn":{:.4}}}"#,
        q.keypoints.len(),
        same as f64 / exact.len().max(1) as f64
    );
    Ok(())
}

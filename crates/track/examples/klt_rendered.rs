//! How far KLT tracks on rendered simulator frames are from where their surface points go.
//!
//! `cargo run --release -p markerless-track --example klt_rendered -- [frames] [source…]`
//!
//! The clip is the one of `crates/sfm/tests/rendered_pile.rs` (640×360, 10 fps, seed 1), first
//! `frames` frames (default 40). Each track's first observation is cast as a ray onto the scene's
//! meshes; the hit point projected into every later frame through the true pose is the track's
//! ground truth there. Tracks whose first window straddles a depth edge (a T-junction, not a
//! surface point) are counted apart.
//!
//! Sources: `noise` (the simulator's frames, noise σ = 1), `clean` (no noise), `h264` (`noise`
//! through the H.264 writer and decoder), `ss3` (no noise, rendered 3×3 supersampled and
//! box-filtered in linear light: a pixel-area integrating sensor). Each is tracked with the
//! default tracker (anchored affine refinement) and with translation-only chaining; printed per
//! run: errors against the truth by track age (median/p90, px), the median residual of the
//! keyframe observations after triangulating each track from the true poses (what mapping with
//! perfect poses sees), and the tracker's time (fastest of 3; frames prepared beforehand).

use std::time::Instant;

use markerless_geom::{triangulate::triangulate_multiview, Camera, Se3};
use markerless_image::{GrayF32Image, RgbImage};
use markerless_render::{render, Pinhole, Scene};
use markerless_sim::{Config, PileSim};
use markerless_track::{Tracker, TrackerConfig, Tracks};
use markerless_video::{open, Backend, Mp4Writer, OpenOptions};
use nalgebra::{Point3, Vector2, Vector3};
use rayon::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let frames: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(40);
    let mut wanted: Vec<String> = args.collect();
    if wanted.is_empty() {
        wanted = ["noise", "clean", "h264", "ss3"].map(String::from).to_vec();
    }
    let config = Config { width: 640, height: 360, seconds: 20.0, fps: 10.0, ..Config::default() };
    let sim = PileSim::new(&config)?;
    let clean = PileSim::new(&Config { noise_sigma: 0.0, ..config.clone() })?;
    let caster = RayCaster::new(sim.scene());
    let poses: Vec<Se3> = (0..frames)
        .map(|i| {
            let iso = sim.cam_from_world(i);
            Se3::new(iso.rotation, iso.translation.vector)
        })
        .collect();
    if wanted.iter().any(|w| w == "convention") {
        let (err, n) = convention_check(&sim)?;
        println!("convention: dark square's coverage centroid minus its projected centre ({n} px covered): ({:+.4}, {:+.4}) px", err[0], err[1]);
        wanted.retain(|w| w != "convention");
    }
    let rendered = |s: &PileSim| -> Result<Vec<RgbImage>, markerless_sim::SimError> {
        (0..frames).map(|i| s.render_frame(i)).collect()
    };
    for name in &wanted {
        let (what, images) = match name.as_str() {
            "noise" => ("simulator frames (noise σ = 1)", rendered(&sim)?),
            "clean" => ("simulator frames without noise", rendered(&clean)?),
            "h264" => (
                "simulator frames through H.264 (QP 18) and back",
                h264_round_trip(&rendered(&sim)?, config.fps)?,
            ),
            "ss3" => (
                "3×3 supersampled, box-filtered in linear light, no noise",
                (0..frames).map(|i| supersampled(&clean, i, 3)).collect(),
            ),
            other => return Err(format!("unknown source `{other}`: use noise, clean, h264 or ss3").into()),
        };
        let grey: Vec<GrayF32Image> = images.iter().map(|im| im.to_gray_f32()).collect();
        for (label, tracker) in [
            ("anchored", TrackerConfig::default()),
            ("translation", TrackerConfig { anchor_refinement: false, ..TrackerConfig::default() }),
        ] {
            let mut best = f64::INFINITY;
            let mut tracks = Tracks::default();
            for _ in 0..3 {
                let start = Instant::now();
                let mut t = Tracker::new(tracker)?;
                for (i, g) in grey.iter().enumerate() {
                    t.push(g, sim.frame_time(i))?;
                }
                tracks = t.into_tracks();
                best = best.min(start.elapsed().as_secs_f64());
            }
            let e = evaluate(&tracks, &sim, &poses, &caster, tracker.lk.window);
            println!("{name} / {label}: {what}; tracker {:.1} ms/frame\n{e}", 1e3 * best / frames as f64);
        }
    }
    Ok(())
}

/// Renders a black, 1 mm thick square (0.6 m, turned 0.3 rad) on a white floor 3 m below a
/// camera with the simulator's intrinsics looking straight down, and returns the centroid of
/// its coverage (from linear intensities) minus the projection of its centre, px, and the
/// covered area, px. A fronto-parallel square images affinely, so the two agree when the
/// renderer and `markerless_geom::Camera` share one pixel convention.
fn convention_check(sim: &PileSim) -> Result<([f64; 2], f64), Box<dyn std::error::Error>> {
    use markerless_render::{Lighting, Material, Mesh, Object};
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    let cam = sim.camera();
    let ((fx, fy), (cx, cy)) = (cam.focal(), cam.principal_point());
    let (w, h) = (cam.width() as usize, cam.height() as usize);
    let pinhole = Pinhole::new(w, h, fx, fy, cx, cy)?;
    let centre = nalgebra::Point3::new(0.137f32, -0.071, 0.0);
    let (white, black) = ([0.8f32; 3], [0.02f32; 3]);
    let scene = Scene {
        objects: vec![
            Object { mesh: Mesh::ground_grid(0.0, 0.0, 10.0, 0.0, 4), material: Material::Solid(white) },
            Object {
                mesh: Mesh::cuboid(centre, Vector3::new(0.6, 0.6, 0.001), 0.3),
                material: Material::Solid(black),
            },
        ],
        lighting: Lighting { haze_distance: f32::INFINITY, ..Lighting::default() },
    };
    let r = UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
    let pose = Isometry3::from_parts(Translation3::from(-(r * Vector3::new(0.0, 0.0, 3.0))), r);
    let img = render(&scene, &pinhole, &pose);
    // Linear intensities of the plain floor and of the square's inside.
    let (lw, lb) = (
        srgb_to_linear(img.get(5, 5)[1]),
        srgb_to_linear(img.get((cx + 0.137 * fx / 3.0) as usize, (cy + 0.071 * fy / 3.0) as usize)[1]),
    );
    let (mut sum, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for y in 0..h {
        for x in 0..w {
            let d = ((lw - srgb_to_linear(img.get(x, y)[1])) / (lw - lb)).clamp(0.0, 1.0);
            sum += d;
            sx += d * x as f64;
            sy += d * y as f64;
        }
    }
    let top = Vector3::new(centre.x as f64, centre.y as f64, 0.001);
    let p = cam.project(&(pose * nalgebra::Point3::from(top)).coords).ok_or("square centre not imaged")?;
    Ok(([sx / sum - p.x, sy / sum - p.y], sum))
}

/// `frames` encoded by the project's MP4 writer and decoded again (pure-Rust decoder).
fn h264_round_trip(frames: &[RgbImage], fps: f64) -> Result<Vec<RgbImage>, Box<dyn std::error::Error>> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("video.mp4");
    let (w, h) = frames[0].size();
    let mut writer = Mp4Writer::create(&path, w, h, fps)?;
    for f in frames {
        writer.write_frame(f)?;
    }
    writer.finish()?;
    let mut source = open(&path, &OpenOptions { fps, backend: Backend::PureMp4, ..OpenOptions::default() })?;
    let mut out = Vec::with_capacity(frames.len());
    while let Some(frame) = source.next_frame()? {
        out.push(frame.image);
    }
    if out.len() != frames.len() {
        return Err(format!("{}: decoded {} of {} frames", path.display(), out.len(), frames.len()).into());
    }
    Ok(out)
}

/// Frame `i` rendered at `s`× the resolution and box-filtered down in linear light (each output
/// pixel the mean of the `s × s` sub-pixels it covers).
fn supersampled(sim: &PileSim, i: usize, s: usize) -> RgbImage {
    let cam = sim.camera();
    let ((fx, fy), (cx, cy)) = (cam.focal(), cam.principal_point());
    let (w, h) = (cam.width() as usize, cam.height() as usize);
    let off = (s as f64 - 1.0) / 2.0;
    let sf = s as f64;
    let fine = Pinhole::new(w * s, h * s, fx * sf, fy * sf, cx * sf + off, cy * sf + off).expect("valid");
    let big = render(sim.scene(), &fine, &sim.cam_from_world(i));
    RgbImage::from_fn(w, h, |x, y| {
        let mut sum = [0.0f64; 3];
        for dy in 0..s {
            for dx in 0..s {
                let p = big.get(x * s + dx, y * s + dy);
                for c in 0..3 {
                    sum[c] += srgb_to_linear(p[c]);
                }
            }
        }
        sum.map(|v| linear_to_srgb(v / (s * s) as f64))
    })
}

fn srgb_to_linear(v: u8) -> f64 {
    let s = v as f64 / 255.0;
    if s <= 0.04045 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    }
}

fn linear_to_srgb(l: f64) -> u8 {
    let s = if l <= 0.003_130_8 { 12.92 * l } else { 1.055 * l.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0).round().clamp(0.0, 255.0) as u8
}

/// Nearest ray hits against every triangle of a scene (brute force behind per-object boxes).
struct RayCaster {
    objects: Vec<Triangles>,
}

/// One object's triangles (world, m) and their bounding box.
struct Triangles {
    lo: Point3<f64>,
    hi: Point3<f64>,
    tris: Vec<[Point3<f64>; 3]>,
}

impl RayCaster {
    fn new(scene: &Scene) -> Self {
        let objects = scene
            .objects
            .iter()
            .map(|o| {
                let pos: Vec<Point3<f64>> = o.mesh.positions().iter().map(|p| p.cast()).collect();
                let lo = pos.iter().fold(Point3::from([f64::INFINITY; 3]), |a, p| a.inf(p));
                let hi = pos.iter().fold(Point3::from([f64::NEG_INFINITY; 3]), |a, p| a.sup(p));
                let tris = o.mesh.triangles().iter().map(|t| t.map(|i| pos[i as usize])).collect();
                Triangles { lo, hi, tris }
            })
            .collect();
        Self { objects }
    }

    /// Distance along unit `dir` from `origin` to the nearest surface and that surface's object.
    fn cast(&self, origin: &Point3<f64>, dir: &Vector3<f64>) -> Option<(f64, usize)> {
        let mut best = (f64::INFINITY, usize::MAX);
        for (object, Triangles { lo, hi, tris }) in self.objects.iter().enumerate() {
            if !slab(origin, dir, lo, hi, best.0) {
                continue;
            }
            for [a, b, c] in tris {
                let (e1, e2) = (b - a, c - a);
                let pv = dir.cross(&e2);
                let det = e1.dot(&pv);
                if det.abs() < 1e-14 {
                    continue;
                }
                let tv = origin - a;
                let u = tv.dot(&pv) / det;
                let qv = tv.cross(&e1);
                let v = dir.dot(&qv) / det;
                let t = e2.dot(&qv) / det;
                if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 1e-6 && t < best.0 {
                    best = (t, object);
                }
            }
        }
        best.0.is_finite().then_some(best)
    }

    /// World point seen at `pixel` of a camera at `pose`, and its object.
    fn surface_point(&self, cam: &Camera, pose: &Se3, pixel: [f64; 2]) -> Option<(Vector3<f64>, usize)> {
        let inv = pose.inverse();
        let dir = inv.rotation * cam.unproject(&Vector2::new(pixel[0], pixel[1]))?;
        let origin = Point3::from(inv.translation);
        self.cast(&origin, &dir).map(|(d, object)| (origin.coords + dir * d, object))
    }
}

/// Whether the ray meets the box `[lo, hi]` before distance `max`.
fn slab(o: &Point3<f64>, d: &Vector3<f64>, lo: &Point3<f64>, hi: &Point3<f64>, max: f64) -> bool {
    let (mut t0, mut t1) = (0.0f64, max);
    for k in 0..3 {
        let inv = 1.0 / d[k];
        let (a, b) = ((lo[k] - o[k]) * inv, (hi[k] - o[k]) * inv);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    t0 <= t1 + 1e-9
}

/// Error statistics of the tracks of one kind (on smooth surface, or at a depth edge).
#[derive(Default)]
struct Errors {
    tracks: usize,
    /// Tracks without a second observation.
    lost_at_once: usize,
    /// Errors against the ray-cast truth per age bin (px).
    by_age: [Vec<f64>; 5],
    /// Sum of signed errors (x, y) and their count.
    bias: ([f64; 2], usize),
    /// Residuals of the keyframe observations after triangulating them from the true poses (px).
    triangulated: Vec<f64>,
}

/// Track ages (frames since the first observation) binned: upper bounds and labels.
const AGE_BINS: [(u32, &str); 5] = [(1, "1"), (4, "2-4"), (9, "5-9"), (19, "10-19"), (u32::MAX, "20+")];

/// One run's statistics.
struct Evaluation {
    tracks: usize,
    mean_length: f64,
    long: usize,
    surface: Errors,
    edge: Errors,
}

/// Whether the window of half-side `h` px around `p` in a frame at `pose` sees one smooth surface:
/// the same object at ±h px along both axes with depths whose second difference is under 5 %.
fn on_smooth_surface(caster: &RayCaster, cam: &Camera, pose: &Se3, p: [f64; 2], h: f64) -> bool {
    let depth = |dx: f64, dy: f64| {
        caster.surface_point(cam, pose, [p[0] + dx, p[1] + dy]).map(|(x, o)| (pose.act(&x).z, o))
    };
    let Some((d0, o0)) = depth(0.0, 0.0) else { return false };
    [[(h, 0.0), (-h, 0.0)], [(0.0, h), (0.0, -h)]].iter().all(|pair| {
        match (depth(pair[0].0, pair[0].1), depth(pair[1].0, pair[1].1)) {
            (Some((a, oa)), Some((b, ob))) => oa == o0 && ob == o0 && (a + b - 2.0 * d0).abs() < 0.05 * d0,
            _ => false,
        }
    })
}

fn evaluate(tracks: &Tracks, sim: &PileSim, poses: &[Se3], caster: &RayCaster, window: usize) -> Evaluation {
    let cam = sim.camera();
    let keyframe: Vec<bool> = (0..poses.len()).map(|f| tracks.keyframes.contains(&(f as u32))).collect();
    let per_track: Vec<(bool, Errors)> = tracks
        .tracks
        .par_iter()
        .filter(|t| t.observations[0].frame as usize + 1 < poses.len())
        .map(|t| {
            let first = t.observations[0];
            let p0 = [first.x as f64, first.y as f64];
            let pose = &poses[first.frame as usize];
            let smooth = on_smooth_surface(caster, cam, pose, p0, (window / 2) as f64);
            let mut e = Errors {
                tracks: 1,
                lost_at_once: usize::from(t.observations.len() == 1),
                ..Errors::default()
            };
            if let Some((x, _)) = caster.surface_point(cam, pose, p0) {
                for o in &t.observations[1..] {
                    if let Some(p) = cam.project(&poses[o.frame as usize].act(&x)) {
                        let d = [o.x as f64 - p.x, o.y as f64 - p.y];
                        let bin = AGE_BINS
                            .iter()
                            .position(|&(hi, _)| o.frame - first.frame <= hi)
                            .expect("open bin");
                        e.by_age[bin].push(d[0].hypot(d[1]));
                        e.bias = ([e.bias.0[0] + d[0], e.bias.0[1] + d[1]], e.bias.1 + 1);
                    }
                }
            }
            let key: Vec<_> = t.observations.iter().filter(|o| keyframe[o.frame as usize]).collect();
            if key.len() >= 3 {
                let (ps, bs): (Vec<Se3>, Vec<Vector3<f64>>) = key
                    .iter()
                    .filter_map(|o| {
                        let b = cam.unproject(&Vector2::new(o.x as f64, o.y as f64))?;
                        Some((poses[o.frame as usize], b))
                    })
                    .unzip();
                if let Ok(x) = triangulate_multiview(&ps, &bs) {
                    for o in &key {
                        if let Some(p) = cam.project(&poses[o.frame as usize].act(&x)) {
                            e.triangulated.push((o.x as f64 - p.x).hypot(o.y as f64 - p.y));
                        }
                    }
                }
            }
            (smooth, e)
        })
        .collect();
    let (mut surface, mut edge) = (Errors::default(), Errors::default());
    for (smooth, e) in per_track {
        let into = if smooth { &mut surface } else { &mut edge };
        into.tracks += e.tracks;
        into.lost_at_once += e.lost_at_once;
        for (a, b) in into.by_age.iter_mut().zip(e.by_age) {
            a.extend(b);
        }
        into.bias = ([into.bias.0[0] + e.bias.0[0], into.bias.0[1] + e.bias.0[1]], into.bias.1 + e.bias.1);
        into.triangulated.extend(e.triangulated);
    }
    let lengths: Vec<usize> = tracks.tracks.iter().map(|t| t.observations.len()).collect();
    Evaluation {
        tracks: lengths.len(),
        mean_length: lengths.iter().sum::<usize>() as f64 / lengths.len().max(1) as f64,
        long: lengths.iter().filter(|&&l| l >= 10).count(),
        surface,
        edge,
    }
}

/// `q`-quantile of `v` (sorted in place); NaN when empty.
fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

impl std::fmt::Display for Errors {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut all: Vec<f64> = self.by_age.iter().flatten().copied().collect();
        let n = self.bias.1.max(1) as f64;
        write!(
            f,
            "{} tracks ({} lost at once); vs ray-cast truth median {:.3} px, p90 {:.3} px, mean ({:+.3}, {:+.3}) px; \
             keyframes triangulated from true poses: median residual {:.3} px\n      median/p90 by age:",
            self.tracks,
            self.lost_at_once,
            quantile(&mut all, 0.5),
            quantile(&mut all, 0.9),
            self.bias.0[0] / n,
            self.bias.0[1] / n,
            quantile(&mut self.triangulated.clone(), 0.5),
        )?;
        for (v, (_, label)) in self.by_age.iter().zip(AGE_BINS) {
            let mut v = v.clone();
            write!(f, "  {label}: {:.3}/{:.3}", quantile(&mut v, 0.5), quantile(&mut v, 0.9))?;
        }
        Ok(())
    }
}

impl std::fmt::Display for Evaluation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "  {} tracks, mean length {:.1} frames, {} of 10+ frames",
            self.tracks, self.mean_length, self.long
        )?;
        writeln!(f, "    on smooth surfaces: {}", self.surface)?;
        write!(f, "    at depth edges:     {}", self.edge)
    }
}

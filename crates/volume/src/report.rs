//! The volume part of `report.json` and the self-contained `report.html` (inline SVG, canvas
//! and JavaScript; no network).

use std::fmt::Write as _;
use std::path::Path;

use markerless_image::RgbImage;
use serde::{Deserialize, Serialize};

use crate::base::BaseChoice;
use crate::error::VolumeError;
use crate::input::Views;
use crate::volume::{Method, PhaseTimes, VolumeEstimate};

/// Volume fields of `report.json` (the CLI adds scale, timings and tracking fields).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VolumeReport {
    /// Net volume above the base (m³).
    pub volume_m3: f64,
    /// 95 % interval (m³).
    pub volume_ci95_m3: [f64; 2],
    /// Material above the base (m³).
    pub fill_m3: f64,
    /// Voids below the base inside the footprint (m³).
    pub cut_m3: f64,
    /// fill − cut (m³), equal to `volume_m3`.
    pub net_m3: f64,
    /// Base the volume is measured against.
    pub base: BaseChoice,
    /// How the volume was measured.
    pub method: Method,
    /// Net volume against `[plane, lowest, triangulated]` (m³).
    pub volume_by_base_m3: [f64; 3],
    /// Footprint area (m²).
    pub footprint_area_m2: f64,
    /// Highest point above the base (m).
    pub max_height_m: f64,
    /// Seen fraction of the footprint.
    pub seen_fraction: f64,
    /// Ground plane `h = c0 + c1·a + c2·b` in the gravity frame (m).
    pub ground_plane: [f64; 3],
    /// RMS of the ground inliers about the plane (m).
    pub ground_rms_m: f64,
    /// Toe outline `(a, b)` in the gravity frame (m).
    pub toe_polygon_m: Vec<[f64; 2]>,
    /// Turns of the walk around the pile.
    pub walk_turns: f64,
    /// Other piles seen but not measured.
    pub other_piles: usize,
    /// Volume σ from the scale (m³).
    pub sigma_scale_m3: f64,
    /// Volume σ from the surface (m³).
    pub sigma_surface_m3: f64,
    /// Human-readable warnings.
    pub warnings: Vec<String>,
    /// Wall time of the volume stage's phases (s).
    pub volume_phases_s: PhaseTimes,
}

impl From<&VolumeEstimate> for VolumeReport {
    fn from(e: &VolumeEstimate) -> Self {
        Self {
            volume_m3: e.volume_m3,
            volume_ci95_m3: e.ci95_m3,
            fill_m3: e.fill_m3,
            cut_m3: e.cut_m3,
            net_m3: e.fill_m3 - e.cut_m3,
            base: e.base,
            method: e.method,
            volume_by_base_m3: e.volume_by_base_m3,
            footprint_area_m2: e.area_m2,
            max_height_m: e.max_height_m,
            seen_fraction: e.seen_fraction,
            ground_plane: e.plane.coeffs,
            ground_rms_m: e.plane.rms_m,
            toe_polygon_m: e.region.toe_polygon.clone(),
            walk_turns: e.region.winding,
            other_piles: e.region.other_piles,
            sigma_scale_m3: e.sigma_scale_m3,
            sigma_surface_m3: e.sigma_surface_m3,
            warnings: e.warnings.iter().map(|w| w.to_string()).collect(),
            volume_phases_s: e.timings_s,
        }
    }
}

fn base64(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
        for i in 0..4 {
            if i <= c.len() {
                s.push(T[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

fn png_data_uri(img: &RgbImage) -> String {
    let raw: Vec<u8> = img.as_slice().iter().flatten().copied().collect();
    let mut png = Vec::new();
    let enc = image::codecs::png::PngEncoder::new(&mut png);
    let ok = image::ImageEncoder::write_image(
        enc,
        &raw,
        img.width() as u32,
        img.height() as u32,
        image::ExtendedColorType::Rgb8,
    );
    if ok.is_err() {
        return String::new();
    }
    format!("data:image/png;base64,{}", base64(&png))
}

/// Blue–green–yellow ramp for t in [0, 1].
fn ramp(t: f64) -> (u8, u8, u8) {
    let t = t.clamp(0.0, 1.0);
    let c = |a: f64, b: f64, c: f64| {
        let v = if t < 0.5 { a + (b - a) * 2.0 * t } else { b + (c - b) * (2.0 * t - 1.0) };
        (v * 255.0) as u8
    };
    (c(0.27, 0.13, 0.99), c(0.0, 0.57, 0.91), c(0.33, 0.55, 0.14))
}

/// Keyframe thumbnail (at most 160 px wide) with the footprint's surface points tinted orange.
fn thumbnail(views: &Views, e: &VolumeEstimate, i: usize) -> RgbImage {
    let img = &views.views[i].image;
    let step = img.width().div_ceil(160).max(1);
    let (w, h) = (img.width() / step, img.height() / step);
    let mut t = RgbImage::from_fn(w, h, |x, y| img.get(x * step, y * step));
    let pose = &views.views[i].cam_from_world;
    for k in (0..e.surface.len()).filter(|&k| e.region.mask[k]) {
        let [a, b] = e.field.centre(k);
        let x = pose * e.frame.to_world(a, b, e.surface[k]);
        if let Some(q) = views.camera.project(&x.coords).filter(|q| views.camera.contains(q)) {
            let (px, py) = ((q.x / step as f64).round() as usize, (q.y / step as f64).round() as usize);
            if px < w && py < h {
                let c = t.get(px, py);
                t.set(px, py, [((c[0] as u16 + 255) / 2) as u8, ((c[1] as u16 + 140) / 2) as u8, c[2] / 2]);
            }
        }
    }
    t
}

fn top_view_svg(e: &VolumeEstimate) -> String {
    let f = &e.field;
    let inside: Vec<usize> = (0..f.height.len()).filter(|&k| e.region.mask[k]).collect();
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in inside.iter().map(|&k| f.centre(k)).chain(e.path.iter().map(|p| [p[0], p[1]])) {
        for d in 0..2 {
            lo[d] = lo[d].min(p[d] - 1.0);
            hi[d] = hi[d].max(p[d] + 1.0);
        }
    }
    let px = 480.0 / (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let map = |a: f64, b: f64| ((a - lo[0]) * px, (hi[1] - b) * px);
    let (w, h) = ((hi[0] - lo[0]) * px, (hi[1] - lo[1]) * px);
    let mut s = format!("<svg id=\"top\" xmlns=\"http://www.w3.org/2000/svg\" width=\"{w:.0}\" height=\"{h:.0}\" style=\"background:#eee\">");
    let top = e.max_height_m.max(1e-3);
    let cs = f.cell_m * px + 0.5;
    for k in 0..f.height.len() {
        let [a, b] = f.centre(k);
        if a < lo[0] || a > hi[0] || b < lo[1] || b > hi[1] {
            continue;
        }
        let z = if e.region.mask[k] {
            e.surface[k] - e.base_height[k]
        } else {
            f.height[k] - e.plane.height(a, b)
        };
        if !z.is_finite() {
            continue;
        }
        let (r, g, bl) = ramp(z / top);
        let (x, y) = map(a - 0.5 * f.cell_m, b + 0.5 * f.cell_m);
        let op = if e.region.mask[k] { 1.0 } else { 0.35 };
        let _ = write!(s, "<rect x=\"{x:.1}\" y=\"{y:.1}\" width=\"{cs:.1}\" height=\"{cs:.1}\" fill=\"rgb({r},{g},{bl})\" fill-opacity=\"{op}\"/>");
    }
    let toe: Vec<String> = e
        .region
        .toe_polygon
        .iter()
        .map(|p| {
            let (x, y) = map(p[0], p[1]);
            format!("{x:.1},{y:.1}")
        })
        .collect();
    let _ =
        write!(s, "<polygon points=\"{}\" fill=\"none\" stroke=\"#d00\" stroke-width=\"2\"/>", toe.join(" "));
    let walk: Vec<String> = e
        .path
        .iter()
        .map(|p| {
            let (x, y) = map(p[0], p[1]);
            format!("{x:.1},{y:.1}")
        })
        .collect();
    let _ = write!(
        s,
        "<polyline points=\"{}\" fill=\"none\" stroke=\"#000\" stroke-dasharray=\"4 3\"/>",
        walk.join(" ")
    );
    for (i, p) in e.path.iter().enumerate() {
        let (x, y) = map(p[0], p[1]);
        let c = if e.pile_at_border[i] { "#f80" } else { "#000" };
        let _ = write!(
            s,
            "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"3\" fill=\"{c}\"><title>keyframe {i}</title></circle>"
        );
    }
    s + "</svg>"
}

fn cross_section_svg(e: &VolumeEstimate) -> String {
    let f = &e.field;
    let inside: Vec<usize> = (0..f.height.len()).filter(|&k| e.region.mask[k]).collect();
    let row = inside.iter().map(|&k| k / f.nx).sum::<usize>() / inside.len().max(1);
    let cells: Vec<usize> = (0..f.nx).map(|i| row * f.nx + i).filter(|&k| e.region.mask[k]).collect();
    let (w, h) = (480.0, 200.0);
    let (a0, a1) = cells
        .first()
        .zip(cells.last())
        .map_or((0.0, 1.0), |(&p, &q)| (f.centre(p)[0] - 0.5, f.centre(q)[0] + 0.5));
    let zmax = cells.iter().map(|&k| e.surface[k]).fold(f64::NEG_INFINITY, f64::max);
    let zmin = cells.iter().map(|&k| e.base_height[k]).fold(f64::INFINITY, f64::min);
    let sc = (w / (a1 - a0)).min((h - 20.0) / (zmax - zmin).max(0.1));
    let pt = |a: f64, z: f64| format!("{:.1},{:.1}", (a - a0) * sc, h - 10.0 - (z - zmin) * sc);
    let surf: Vec<String> = cells.iter().map(|&k| pt(f.centre(k)[0], e.surface[k])).collect();
    let base: Vec<String> = cells.iter().map(|&k| pt(f.centre(k)[0], e.base_height[k])).collect();
    format!(
        "<svg id=\"section\" xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" style=\"background:#f8f8f8\">\
         <polyline points=\"{}\" fill=\"none\" stroke=\"#964\" stroke-width=\"2\"/>\
         <polyline points=\"{}\" fill=\"none\" stroke=\"#d00\" stroke-dasharray=\"5 3\"/></svg>",
        surf.join(" "),
        base.join(" ")
    )
}

/// One named line of a [`Plot`].
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// CSS colour, e.g. `#c33`.
    pub colour: String,
    /// `(x, y)` points in the plot's units, in drawing order.
    pub points: Vec<[f64; 2]>,
}

/// A line plot for the report, e.g. the IMU scale fit (speed from the scaled camera path against
/// the IMU-aligned speed over time).
#[derive(Debug, Clone, PartialEq)]
pub struct Plot {
    /// Element id suffix (the SVG is `plot-<id>`), letters, digits and `-` only.
    pub id: String,
    /// Heading.
    pub title: String,
    /// Caption under the heading.
    pub caption: String,
    /// Horizontal axis label with unit.
    pub x_label: String,
    /// Vertical axis label with unit.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
}

/// The plot as inline SVG: axes with min/max ticks, one polyline per series, a legend.
fn plot_svg(p: &Plot) -> String {
    let (w, h, left, bottom) = (480.0, 220.0, 48.0, 30.0);
    let pts =
        || p.series.iter().flat_map(|s| s.points.iter()).filter(|q| q[0].is_finite() && q[1].is_finite());
    let (mut x0, mut x1, mut y0, mut y1) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for q in pts() {
        (x0, x1, y0, y1) = (x0.min(q[0]), x1.max(q[0]), y0.min(q[1]), y1.max(q[1]));
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let (xs, ys) = ((w - left - 10.0) / (x1 - x0).max(1e-9), (h - bottom - 10.0) / (y1 - y0).max(1e-9));
    let map = |q: &[f64; 2]| format!("{:.1},{:.1}", left + (q[0] - x0) * xs, h - bottom - (q[1] - y0) * ys);
    let id: String = p.id.chars().filter(|c| c.is_ascii_alphanumeric() || *c == '-').collect();
    let mut s = format!(
        "<svg id=\"plot-{id}\" xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" style=\"background:#fff;font-size:11px\">\
         <line x1=\"{left}\" y1=\"{b}\" x2=\"{r}\" y2=\"{b}\" stroke=\"#444\"/><line x1=\"{left}\" y1=\"10\" x2=\"{left}\" y2=\"{b}\" stroke=\"#444\"/>\
         <text x=\"{left}\" y=\"{tb}\">{x0:.3}</text><text x=\"{r}\" y=\"{tb}\" text-anchor=\"end\">{x1:.3}</text>\
         <text x=\"{mx}\" y=\"{tb}\" text-anchor=\"middle\">{xl}</text>\
         <text x=\"2\" y=\"{b}\">{y0:.3}</text><text x=\"2\" y=\"20\">{y1:.3}</text>\
         <text x=\"2\" y=\"{my}\">{yl}</text>",
        b = h - bottom,
        r = w - 10.0,
        tb = h - bottom + 16.0,
        mx = 0.5 * (w + left),
        my = 0.5 * (h - bottom),
        xl = escape(&p.x_label),
        yl = escape(&p.y_label),
    );
    for (i, series) in p.series.iter().enumerate() {
        let line: Vec<String> =
            series.points.iter().filter(|q| q[0].is_finite() && q[1].is_finite()).map(map).collect();
        let colour = escape(&series.colour).replace('"', "");
        let _ = write!(
            s,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.5\"/>\
             <rect x=\"{lx}\" y=\"{ly}\" width=\"10\" height=\"3\" fill=\"{colour}\"/><text x=\"{tx}\" y=\"{ty}\">{}</text>",
            line.join(" "),
            escape(&series.name),
            lx = left + 10.0,
            ly = 14.0 + 14.0 * i as f64,
            tx = left + 24.0,
            ty = 18.0 + 14.0 * i as f64,
        );
    }
    s + "</svg>"
}

const VIEWER_JS: &str = r#"
(function(){const c=document.getElementById('pts');const g=c.getContext('2d');const P=POINTS;
let yaw=0.6,pitch=0.5,drag=null;let cx=0,cy=0,cz=0;for(const p of P){cx+=p[0];cy+=p[1];cz+=p[2];}
const n=Math.max(P.length,1);cx/=n;cy/=n;cz/=n;let r=0;for(const p of P){r=Math.max(r,Math.hypot(p[0]-cx,p[1]-cy,p[2]-cz));}
function draw(){g.fillStyle='#222';g.fillRect(0,0,c.width,c.height);const s=0.45*c.width/Math.max(r,1e-3);
const cyw=Math.cos(yaw),syw=Math.sin(yaw),cp=Math.cos(pitch),sp=Math.sin(pitch);
const q=P.map(p=>{const x=p[0]-cx,y=p[1]-cy,z=p[2]-cz;const u=cyw*x-syw*y,v=syw*x+cyw*y;return [u,cp*z-sp*v,sp*z+cp*v,p];});
q.sort((a,b)=>b[2]-a[2]);for(const e of q){g.fillStyle='rgb('+e[3][3]+','+e[3][4]+','+e[3][5]+')';
g.fillRect(c.width/2+e[0]*s,c.height/2-e[1]*s,2,2);}}
c.addEventListener('mousedown',e=>{drag=[e.clientX,e.clientY];});window.addEventListener('mouseup',()=>{drag=null;});
c.addEventListener('mousemove',e=>{if(!drag)return;yaw+=(e.clientX-drag[0])*0.01;pitch+=(e.clientY-drag[1])*0.01;drag=[e.clientX,e.clientY];draw();});
draw();})();
"#;

/// Writes `report.html`: the volume summary and warnings, a top view of the height map with the
/// toe line and camera path, a cross-section with the base, keyframe thumbnails with the pile
/// tinted, and an interactive 3D view of (up to 20 000 of) the dense points. `extra` is extra
/// key → value rows for the summary table (e.g. scale source and timings from the CLI); `plots`
/// are drawn after the cross-section (e.g. the IMU scale fit).
pub fn write_report_html(
    path: &Path,
    views: &Views,
    e: &VolumeEstimate,
    extra: &[(String, String)],
    plots: &[Plot],
) -> Result<(), VolumeError> {
    let r = VolumeReport::from(e);
    let mut rows = vec![
        (
            "Volume".to_string(),
            format!(
                "{:.2} m³ (95 %: {:.2} – {:.2} m³)",
                r.volume_m3, r.volume_ci95_m3[0], r.volume_ci95_m3[1]
            ),
        ),
        ("Fill / cut / net".to_string(), format!("{:.2} / {:.2} / {:.2} m³", r.fill_m3, r.cut_m3, r.net_m3)),
        (
            "Base".to_string(),
            format!(
                "{:?} (plane {:.2}, lowest {:.2}, triangulated {:.2} m³)",
                r.base, r.volume_by_base_m3[0], r.volume_by_base_m3[1], r.volume_by_base_m3[2]
            ),
        ),
        (
            "Footprint".to_string(),
            format!(
                "{:.1} m², highest point {:.2} m, {:.0} % seen",
                r.footprint_area_m2,
                r.max_height_m,
                100.0 * r.seen_fraction
            ),
        ),
        (
            "Walk".to_string(),
            format!("{:.0}° around the pile, {} keyframes", 360.0 * r.walk_turns, views.views.len()),
        ),
    ];
    rows.extend(extra.iter().cloned());
    let mut html = String::from("<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>Stockpile volume report</title>\
        <style>body{font-family:sans-serif;margin:2em;max-width:1000px}td{padding:2px 12px}.warn{color:#a40}\
        figure{display:inline-block;margin:4px}figcaption{font-size:80%}</style></head><body><h1>Stockpile volume</h1><table>");
    for (k, v) in &rows {
        let _ = write!(html, "<tr><td><b>{}</b></td><td>{}</td></tr>", escape(k), escape(v));
    }
    html.push_str("</table>");
    if !r.warnings.is_empty() {
        html.push_str("<h2>Warnings</h2><ul>");
        for w in &r.warnings {
            let _ = write!(html, "<li class=\"warn\">{}</li>", escape(w));
        }
        html.push_str("</ul>");
    }
    let _ = write!(html, "<h2>Top view</h2><p>Height above the base, toe line red, walk dashed (orange: pile leaves the image).</p>{}", top_view_svg(e));
    let _ = write!(
        html,
        "<h2>Cross-section</h2><p>Through the footprint's middle row: surface brown, base red.</p>{}",
        cross_section_svg(e)
    );
    for p in plots {
        let _ = write!(html, "<h2>{}</h2><p>{}</p>{}", escape(&p.title), escape(&p.caption), plot_svg(p));
    }
    html.push_str("<h2>Keyframes</h2><div>");
    let n = views.views.len();
    for i in (0..n).step_by(n.div_ceil(8).max(1)) {
        let _ = write!(
            html,
            "<figure><img src=\"{}\"><figcaption>keyframe {i}</figcaption></figure>",
            png_data_uri(&thumbnail(views, e, i))
        );
    }
    html.push_str("</div><h2>3D points</h2><p>Drag to rotate.</p><canvas id=\"pts\" width=\"640\" height=\"480\"></canvas><script>const POINTS=[");
    let step = e.dense.len().div_ceil(20_000).max(1);
    for p in e.dense.iter().step_by(step) {
        let q = p.position;
        let _ = write!(
            html,
            "[{:.3},{:.3},{:.3},{},{},{}],",
            q.x, q.y, q.z, p.colour[0], p.colour[1], p.colour[2]
        );
    }
    html.push_str("];");
    html.push_str(VIEWER_JS);
    html.push_str("</script></body></html>\n");
    std::fs::write(path, html)
        .map_err(|source| VolumeError::Write { path: path.display().to_string(), source })
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::base64;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (i, o) in [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foobar", "Zm9vYmFy")] {
            assert_eq!(base64(i.as_bytes()), o);
        }
    }
}

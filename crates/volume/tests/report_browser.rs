//! `report.html` in a real headless browser (Debian's `chromium`, driven through the DevTools
//! protocol by `tests/browser/load_in_chromium.py`): the page loads with no console error or
//! uncaught exception, and every figure (top view, cross-section, plots, keyframe thumbnails,
//! 3D point view) shows drawn content in the screenshot. Fails, never skips, without chromium.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{scene, Pile, Walk};
use markerless_volume::{estimate_volume, write_report_html, Plot, Series, VolumeParams};

/// Console errors, element rectangles (CSS px) and the screenshot of one page load.
struct Loaded {
    errors: Vec<String>,
    rects: Vec<(String, [f64; 4])>,
    screenshot: image::RgbImage,
}

fn load_in_chromium(page: &Path, selector: &str) -> Loaded {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/browser/load_in_chromium.py");
    let dir = page.parent().unwrap();
    let (json, png) = (dir.join("load.json"), dir.join("shot.png"));
    let run = Command::new("python3").arg(&script).arg(page).arg(selector).arg(&json).arg(&png).output();
    let out =
        run.unwrap_or_else(|e| panic!("cannot run python3 {}: {e}; install Python 3", script.display()));
    assert!(
        out.status.success(),
        "the browser test needs headless chromium (apt-get install -y chromium; .ci/run installs it): {} exited with {}: {}",
        script.display(),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["loaded"], true, "the page never fired its load event");
    let errors = v["errors"].as_array().unwrap().iter().map(|e| e.as_str().unwrap().to_string()).collect();
    let rects = v["rects"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let f = |k: &str| r[k].as_f64().unwrap();
            (r["id"].as_str().unwrap().to_string(), [f("x"), f("y"), f("w"), f("h")])
        })
        .collect();
    Loaded { errors, rects, screenshot: image::open(&png).unwrap().to_rgb8() }
}

/// Fraction of a rectangle's pixels that differ clearly (sum of channel differences > 60) from
/// its most common colour, i.e. drawn content over the figure's background.
fn drawn_fraction(img: &image::RgbImage, [x, y, w, h]: [f64; 4]) -> f64 {
    let (x0, y0) = (x.max(0.0) as u32, y.max(0.0) as u32);
    let (x1, y1) = (((x + w) as u32).min(img.width()), ((y + h) as u32).min(img.height()));
    let pixels: Vec<[u8; 3]> = (y0..y1)
        .flat_map(|yy| (x0..x1).map(move |xx| (xx, yy)))
        .map(|(xx, yy)| img.get_pixel(xx, yy).0)
        .collect();
    if pixels.is_empty() {
        return 0.0;
    }
    let mut counts = std::collections::HashMap::new();
    for p in &pixels {
        *counts.entry(*p).or_insert(0usize) += 1;
    }
    let background = counts.into_iter().max_by_key(|&(p, n)| (n, p)).unwrap().0;
    let far =
        |p: &[u8; 3]| p.iter().zip(&background).map(|(a, b)| (*a as i32 - *b as i32).abs()).sum::<i32>() > 60;
    pixels.iter().filter(|p| far(p)).count() as f64 / pixels.len() as f64
}

#[test]
fn report_loads_without_errors_and_every_figure_renders() {
    let pile = Pile {
        centre: [-3.0, 4.0],
        height: 0.8,
        radii: [2.0, 1.7],
        yaw: -0.3,
        lobes: [(0.0, 0.0), (0.06, 2.0)],
    };
    let walk =
        Walk { centre: pile.centre, radius: 6.5, look_height: pile.height / 3.0, frac: 1.0, keyframes: 12 };
    let (views, _) = scene(&[pile], &walk, 3);
    let mut params = VolumeParams::default();
    params.stereo.planes = 32;
    let estimate = estimate_volume(&views, &params).unwrap();
    let plot = Plot {
        id: "fit".into(),
        title: "Scale fit".into(),
        caption: "two synthetic speed curves".into(),
        x_label: "time (s)".into(),
        y_label: "speed (m/s)".into(),
        series: vec![
            Series {
                name: "a".into(),
                colour: "#888".into(),
                points: (0..50).map(|i| [i as f64 * 0.2, 1.0 + (i as f64 * 0.3).sin()]).collect(),
            },
            Series {
                name: "b".into(),
                colour: "#27c".into(),
                points: (0..50).map(|i| [i as f64 * 0.2, 1.1 + (i as f64 * 0.3).cos()]).collect(),
            },
        ],
    };
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("report.html");
    write_report_html(&page, &views, &estimate, &[("Scale".into(), "true poses".into())], &[plot]).unwrap();

    let loaded = load_in_chromium(&page, "svg, canvas, figure img");
    assert!(loaded.errors.is_empty(), "console errors: {:?}", loaded.errors);
    for id in ["top", "section", "plot-fit", "pts"] {
        let Some((_, rect)) = loaded.rects.iter().find(|(i, _)| i == id) else {
            panic!("figure #{id} missing from the page: {:?}", loaded.rects)
        };
        assert!(rect[2] > 100.0 && rect[3] > 100.0, "figure #{id} is {rect:?} CSS px");
        let drawn = drawn_fraction(&loaded.screenshot, *rect);
        assert!(drawn > 0.01, "figure #{id} at {rect:?} is blank ({:.4} drawn)", drawn);
    }
    let thumbnails: Vec<&[f64; 4]> =
        loaded.rects.iter().filter(|(i, _)| i == "img").map(|(_, r)| r).collect();
    assert!(thumbnails.len() >= 6, "{} keyframe thumbnails", thumbnails.len());
    for r in thumbnails {
        assert!(
            r[2] > 50.0 && drawn_fraction(&loaded.screenshot, *r) > 0.01,
            "thumbnail at {r:?} did not render"
        );
    }
}

#[test]
fn the_browser_check_catches_script_errors_and_blank_figures() {
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("broken.html");
    std::fs::write(
        &page,
        "<!DOCTYPE html><html><body><canvas id=\"pts\" width=\"200\" height=\"150\"></canvas>\
         <script>const g=document.getElementById('pts').getContext('2d');g.fillStyle='#222';\
         g.fillRect(0,0,200,150);drawPoints(g);</script></body></html>",
    )
    .unwrap();
    let loaded = load_in_chromium(&page, "canvas");
    assert!(
        loaded.errors.iter().any(|e| e.contains("drawPoints is not defined")),
        "uncaught error not reported: {:?}",
        loaded.errors
    );
    let (_, rect) = &loaded.rects[0];
    assert!(drawn_fraction(&loaded.screenshot, *rect) < 0.001, "an empty canvas counted as drawn");
}

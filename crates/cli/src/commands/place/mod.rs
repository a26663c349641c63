//! `markerless place`: the table plane in a rectangle of a TV keyframe, the known length that
//! makes the map metric, and the virtual object on the plane, written into `MAP/map.json`, with a
//! preview picture; from flags, or from a local web page (`--serve`) that writes the same.

mod serve;

use std::path::{Path, PathBuf};

use markerless_image::save_rgb;
use markerless_studio::composite::load_object;
use markerless_studio::{
    place, preview, KnownLength, MapFolder, PlaceOptions, PlaceReport, PlaceRequest, StudioMap,
};
use nalgebra::Vector2;

use crate::args::finite_numbers;
use crate::output::Output;

/// Arguments of `place`.
#[derive(clap::Args)]
pub struct Args {
    /// The map folder written by `markerless learn`.
    map: PathBuf,
    /// The TV keyframe the pixels below are in: a frame index of `MAP/tv/images.txt`.
    #[arg(long, required_unless_present = "serve")]
    keyframe: Option<u32>,
    /// Rectangle on the plane in that keyframe: X,Y of its top-left corner, width, height
    /// (pixels; (0,0) is the centre of the top-left pixel).
    #[arg(long, value_parser = parse_rect, allow_hyphen_values = true, required_unless_present = "serve")]
    rect: Option<[f64; 4]>,
    /// The virtual object: an OBJ file in metres, x forward, z up, origin at its bottom centre
    /// (materials from the MTL files beside it).
    #[arg(long)]
    object: PathBuf,
    /// Pixel U,V whose ray meets the plane at the object's origin (default: the centre of the
    /// flat region).
    #[arg(long, value_parser = parse_pixel, allow_hyphen_values = true)]
    at: Option<[f64; 2]>,
    /// Pixel U,V whose ray meets the plane in the object's forward (+x) direction from its
    /// origin (default: towards the camera).
    #[arg(long, value_parser = parse_pixel, allow_hyphen_values = true)]
    toward: Option<[f64; 2]>,
    /// U1,V1,U2,V2,METRES: two pixels whose rays meet the plane that many metres apart (e.g.
    /// two table corners); rescales the whole map to metres.
    #[arg(long, value_parser = parse_length, allow_hyphen_values = true)]
    known_length: Option<[f64; 5]>,
    /// Rotation of the object about the plane normal, degrees, counter-clockwise seen from above.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    rotate: f64,
    /// Where to write the preview of the keyframe with the object (default: MAP/preview.png).
    #[arg(long)]
    preview: Option<PathBuf>,
    /// Seed of the plane RANSAC.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Serve a page on http://127.0.0.1:PORT/ to choose the keyframe, drag the rectangle, click
    /// the object's place and heading and a known length, preview and save (the flags above
    /// then only fill the page in); stops with Ctrl-C.
    #[arg(long)]
    serve: bool,
    /// Port of `--serve` (0: any free one; the address is printed).
    #[arg(long, default_value_t = 8642, requires = "serve")]
    port: u16,
}

fn parse_rect(s: &str) -> Result<[f64; 4], String> {
    finite_numbers(s, "--rect", "X,Y,W,H in pixels, e.g. --rect 400,300,200,120")
}

fn parse_pixel(s: &str) -> Result<[f64; 2], String> {
    finite_numbers(s, "pixel", "U,V in pixels, e.g. 512.5,300")
}

fn parse_length(s: &str) -> Result<[f64; 5], String> {
    finite_numbers(s, "--known-length", "U1,V1,U2,V2,METRES, e.g. --known-length 100,400,700,420,1.6")
}

/// Places the object and updates the map folder, or serves the page that does.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    let object = std::path::absolute(&args.object)?;
    if args.serve {
        return serve::serve(args, &object);
    }
    let pixel = |p: [f64; 2]| Vector2::new(p[0], p[1]);
    let request = PlaceRequest {
        keyframe: args.keyframe.expect("clap requires --keyframe without --serve"),
        rect: args.rect.expect("clap requires --rect without --serve"),
        object,
        at: args.at.map(pixel),
        toward: args.toward.map(pixel),
        known_length: args.known_length.map(|[u1, v1, u2, v2, metres]| KnownLength {
            from: Vector2::new(u1, v1),
            to: Vector2::new(u2, v2),
            metres,
        }),
        rotate_deg: args.rotate,
    };
    let folder = MapFolder::at(&args.map);
    let map = folder.load()?;
    let placed = Placed::new(&map, &request, args.seed)?;
    let preview_path = args.preview.clone().unwrap_or_else(|| args.map.join("preview.png"));
    placed.save(&folder, &preview_path)?;
    out.emit(&placed.report, &placed.summary(&preview_path))
}

/// One placement, not yet written: the new map, what was found and the preview picture.
struct Placed {
    map: StudioMap,
    report: PlaceReport,
    preview: markerless_image::RgbImage,
    object: PathBuf,
}

impl Placed {
    fn new(map: &StudioMap, request: &PlaceRequest, seed: u64) -> anyhow::Result<Self> {
        let camera = map.tv_camera()?;
        let options = PlaceOptions { seed, ..PlaceOptions::default() };
        let (placed, report) = place(map, camera, request, &options)?;
        let shown = preview(&placed, camera, &load_object(&request.object)?)?;
        Ok(Self { map: placed, report, preview: shown.image, object: request.object.clone() })
    }

    /// Writes `map.json` (all the map's geometry when rescaled; the pictures stay) and the
    /// preview.
    fn save(&self, folder: &MapFolder, preview: &Path) -> anyhow::Result<()> {
        if self.report.rescaled_by.is_some() {
            folder.save_geometry(&self.map)?;
        } else {
            folder.save_json(&self.map)?;
        }
        save_rgb(&self.preview, preview)?;
        Ok(())
    }

    /// What a person reads.
    fn summary(&self, preview: &Path) -> String {
        let report = &self.report;
        let units = if self.map.metres_per_unit.is_some() { "m" } else { "map units" };
        let mut human = format!(
            "placed {} on keyframe {}: plane normal [{:.4}, {:.4}, {:.4}], d {:.4} {units}, RMS {:.4} {units} ({} of {} depth pixels), region of {} vertices, {:.3} {units}²\n\
             object at [{:.4}, {:.4}, {:.4}] {units}{}; preview {}",
            self.object.display(),
            report.keyframe,
            report.normal[0],
            report.normal[1],
            report.normal[2],
            report.d,
            report.rms,
            report.plane_inliers,
            report.depth_pixels,
            report.polygon_vertices,
            report.area,
            report.object_origin[0],
            report.object_origin[1],
            report.object_origin[2],
            report.rescaled_by.map_or(String::new(), |s| format!("; map rescaled by {s:.6} to metres")),
            preview.display(),
        );
        for w in &report.warnings {
            human.push_str(&format!("\nwarning: {w}"));
        }
        human
    }
}

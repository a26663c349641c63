//! `markerless export`: the sparse model of a workspace as a COLMAP model or a PLY file.

use std::path::PathBuf;

use anyhow::bail;
use markerless_sfm::{colmap, ply, Workspace};
use serde::Serialize;

use crate::output::Output;

/// Arguments of `export`.
#[derive(clap::Args)]
pub struct Args {
    /// Workspace folder written by `reconstruct` (reads `DIR/sparse/scene.bin`).
    dir: PathBuf,
    /// Write a COLMAP model (cameras, images, points3D) into this folder.
    #[arg(long, conflicts_with = "ply")]
    colmap: Option<PathBuf>,
    /// With --colmap: binary `.bin` files instead of text.
    #[arg(long, requires = "colmap", conflicts_with = "ply")]
    binary: bool,
    /// Write the points (and camera frusta) as a PLY file.
    #[arg(long)]
    ply: Option<PathBuf>,
    /// With --ply: frustum depth in model units (0: no frusta).
    #[arg(long, default_value_t = 0.0, requires = "ply", conflicts_with = "colmap")]
    frusta: f64,
}

/// What `export` prints (`--json`).
#[derive(Serialize)]
struct Summary {
    output: PathBuf,
    format: &'static str,
    registered_frames: usize,
    points: usize,
}

/// Loads the workspace model and writes the requested export.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    let scene = Workspace::at(&args.dir).load_sparse()?;
    let (output, format) = match (&args.colmap, &args.ply) {
        (Some(dir), None) => {
            let format = if args.binary { colmap::Format::Binary } else { colmap::Format::Text };
            colmap::export(&scene, dir, format)?;
            (dir.clone(), if args.binary { "colmap_binary" } else { "colmap_text" })
        }
        (None, Some(file)) => {
            if !(args.frusta.is_finite() && args.frusta >= 0.0) {
                bail!("--frusta {} must be a non-negative depth in model units", args.frusta);
            }
            ply::export(&scene, file, (args.frusta > 0.0).then_some(args.frusta))?;
            (file.clone(), "ply")
        }
        _ => bail!("give exactly one of --colmap OUT or --ply FILE"),
    };
    let summary =
        Summary { output, format, registered_frames: scene.num_registered(), points: scene.points.len() };
    let human = format!(
        "{} registered frames and {} points -> {} ({})",
        summary.registered_frames,
        summary.points,
        summary.output.display(),
        summary.format
    );
    out.emit(&summary, &human)
}

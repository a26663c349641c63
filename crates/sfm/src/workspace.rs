//! The workspace folder that CLI stages share (like a COLMAP project folder): `tracks.bin`,
//! `sparse/` (the model), `metric/` (the metric, gravity-aligned model) and the report files of
//! `volume`. Every stage reads and writes its files through here, so their names and contents are
//! defined once.
//!
//! Old and new results never mix: a stage first removes the outputs of every later stage (they
//! were made from what it replaces), then writes its own under a temporary name and renames it
//! into place, so a stage that fails leaves its predecessors' files and no later ones.

use std::path::{Path, PathBuf};

use markerless_track::{Tracks, TracksFileError};

use crate::{colmap, ModelFileError, Scene, SceneSummary};

/// A workspace folder.
#[derive(Debug, Clone)]
pub struct Workspace {
    dir: PathBuf,
}

/// Why a workspace file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum WorkspaceError {
    /// A folder or file could not be created or written.
    #[error("{path}: {source}; check that the folder is writable")]
    Io {
        /// The folder or file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// `tracks.bin` could not be read or written.
    #[error(transparent)]
    Tracks(#[from] TracksFileError),
    /// A model file could not be read or written.
    #[error(transparent)]
    Model(#[from] ModelFileError),
}

impl Workspace {
    /// The workspace at `dir`, which need not exist yet.
    pub fn at(dir: &Path) -> Self {
        Self { dir: dir.to_owned() }
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// `tracks.bin`: KLT tracks, keyframes and frame times.
    pub fn tracks_file(&self) -> PathBuf {
        self.dir.join("tracks.bin")
    }

    /// `sparse/`: the up-to-scale model.
    pub fn sparse_dir(&self) -> PathBuf {
        self.dir.join("sparse")
    }

    /// `sparse/scene.bin`: the model in the project's binary format.
    pub fn scene_file(&self) -> PathBuf {
        self.sparse_dir().join("scene.bin")
    }

    /// `metric/`: the metric, gravity-aligned model.
    pub fn metric_dir(&self) -> PathBuf {
        self.dir.join("metric")
    }

    /// The files of `volume`'s last stage (report and PLY files), in the folder.
    pub fn report_files(&self) -> [PathBuf; 4] {
        REPORT_FILES.map(|name| self.dir.join(name))
    }

    /// Fails unless the folder can be created or written, without creating it: an existing
    /// folder must take a new file, else its nearest existing ancestor must be a folder.
    pub fn check_writable(&self) -> Result<(), WorkspaceError> {
        let io = |path: &Path, source| WorkspaceError::Io { path: path.to_owned(), source };
        let mut dir = self.dir.as_path();
        loop {
            match std::fs::metadata(dir) {
                Ok(meta) if meta.is_dir() => break,
                Ok(_) => {
                    let e = std::io::Error::new(
                        std::io::ErrorKind::AlreadyExists,
                        "a file is in the way of the folder",
                    );
                    return Err(io(dir, e));
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::NotFound | std::io::ErrorKind::NotADirectory
                    ) =>
                {
                    match dir.parent() {
                        Some(parent) if !parent.as_os_str().is_empty() => dir = parent,
                        _ => return Ok(()),
                    }
                }
                Err(e) => return Err(io(dir, e)),
            }
        }
        let probe = dir.join(format!(".markerless-write-check-{}", std::process::id()));
        std::fs::File::create(&probe).map_err(|e| io(dir, e))?;
        std::fs::remove_file(&probe).map_err(|e| io(&probe, e))
    }

    /// Creates the folder (and its parents).
    pub fn create(&self) -> Result<(), WorkspaceError> {
        create_dir(&self.dir)
    }

    /// Writes `tracks.bin` (removing `sparse/`, `metric/` and the report files made from the
    /// old one); returns its path.
    pub fn save_tracks(&self, tracks: &Tracks) -> Result<PathBuf, WorkspaceError> {
        self.create()?;
        self.remove_after(Stage::Tracks)?;
        let path = self.tracks_file();
        let temporary = temporary(&path);
        tracks.save(&temporary)?;
        rename(&temporary, &path)?;
        Ok(path)
    }

    /// Reads `tracks.bin`.
    pub fn load_tracks(&self) -> Result<Tracks, WorkspaceError> {
        Ok(Tracks::load(&self.tracks_file())?)
    }

    /// Writes `sparse/` (`scene.bin`, `summary.json` and the COLMAP text model); returns the folder.
    /// Removes `metric/` and the report files made from the old model.
    pub fn save_sparse(&self, scene: &Scene) -> Result<PathBuf, WorkspaceError> {
        self.create()?;
        self.remove_after(Stage::Sparse)?;
        let sparse = self.sparse_dir();
        replace_dir(&sparse, |dir| {
            scene.save(&dir.join("scene.bin"))?;
            let summary = dir.join("summary.json");
            let text = serde_json::to_string_pretty(&SceneSummary::of(scene))
                .map_err(|e| WorkspaceError::Io { path: summary.clone(), source: e.into() })?;
            std::fs::write(&summary, text).map_err(|source| WorkspaceError::Io { path: summary, source })?;
            Ok(colmap::export(scene, dir, colmap::Format::Text)?)
        })?;
        Ok(sparse)
    }

    /// Writes `sparse/` for a model that was not built from `tracks.bin` (a photo set),
    /// removing an old `tracks.bin` so that no later stage mixes the two.
    pub fn save_untracked_sparse(&self, scene: &Scene) -> Result<PathBuf, WorkspaceError> {
        let tracks = self.tracks_file();
        remove(&tracks, std::fs::remove_file(&tracks))?;
        self.save_sparse(scene)
    }

    /// Reads `sparse/scene.bin`.
    pub fn load_sparse(&self) -> Result<Scene, WorkspaceError> {
        Ok(Scene::load(&self.scene_file())?)
    }

    /// Writes `metric/` (COLMAP text model with frames named by index, and `scene.bin`); returns
    /// the folder. Removes the report files made from the old one.
    pub fn save_metric(&self, scene: &Scene) -> Result<PathBuf, WorkspaceError> {
        self.create()?;
        self.remove_after(Stage::Metric)?;
        let metric = self.metric_dir();
        replace_dir(&metric, |dir| {
            colmap::export(scene, dir, colmap::Format::Text)?;
            Ok(scene.save(&dir.join("scene.bin"))?)
        })?;
        Ok(metric)
    }

    /// Removes the outputs of the stages after `stage`.
    fn remove_after(&self, stage: Stage) -> Result<(), WorkspaceError> {
        let mut dirs = Vec::new();
        if stage < Stage::Sparse {
            dirs.push(self.sparse_dir());
        }
        if stage < Stage::Metric {
            dirs.push(self.metric_dir());
        }
        for dir in dirs {
            remove(&dir, std::fs::remove_dir_all(&dir))?;
        }
        for file in self.report_files() {
            remove(&file, std::fs::remove_file(&file))?;
        }
        Ok(())
    }
}

/// The stages whose outputs a workspace holds, in the order they run.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Stage {
    Tracks,
    Sparse,
    Metric,
}

/// What `volume` writes after `metric/`.
const REPORT_FILES: [&str; 4] = ["report.json", "report.html", "points.ply", "pile.ply"];

/// The temporary name `path` is written under before it is renamed into place (`NAME.partial`
/// beside it), so that a reader sees the old file or the new one, never a part.
pub fn temporary(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_owned();
    name.push(".partial");
    path.with_file_name(name)
}

fn rename(from: &Path, to: &Path) -> Result<(), WorkspaceError> {
    std::fs::rename(from, to).map_err(|source| WorkspaceError::Io { path: to.to_owned(), source })
}

/// A removal that found nothing to remove is fine.
fn remove(path: &Path, result: std::io::Result<()>) -> Result<(), WorkspaceError> {
    match result {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(WorkspaceError::Io { path: path.to_owned(), source: e })
        }
        _ => Ok(()),
    }
}

/// Fills a fresh temporary folder with `write` and renames it to `dir`, replacing any old one.
fn replace_dir(
    dir: &Path,
    write: impl FnOnce(&Path) -> Result<(), WorkspaceError>,
) -> Result<(), WorkspaceError> {
    let partial = temporary(dir);
    remove(&partial, std::fs::remove_dir_all(&partial))?;
    create_dir(&partial)?;
    write(&partial)?;
    remove(dir, std::fs::remove_dir_all(dir))?;
    rename(&partial, dir)
}

fn create_dir(dir: &Path) -> Result<(), WorkspaceError> {
    std::fs::create_dir_all(dir).map_err(|source| WorkspaceError::Io { path: dir.to_owned(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_photo_model_removes_the_video_tracks_and_what_was_made_from_them() {
        let dir = tempfile::tempdir().unwrap();
        let ws = Workspace::at(dir.path());
        ws.create().unwrap();
        std::fs::write(ws.tracks_file(), b"old tracks").unwrap();
        std::fs::create_dir_all(ws.metric_dir()).unwrap();
        std::fs::write(dir.path().join("report.json"), b"{}").unwrap();
        let scene = Scene::default();
        ws.save_untracked_sparse(&scene).unwrap();
        assert!(!ws.tracks_file().exists(), "the video's tracks do not belong to the photo model");
        assert!(!ws.metric_dir().exists() && !dir.path().join("report.json").exists());
        assert!(ws.sparse_dir().join("scene.bin").is_file());
    }
}

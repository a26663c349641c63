//! The workspace folder that CLI stages share (like a COLMAP project folder): `tracks.bin`,
//! `sparse/` (the model), `metric/` (the metric, gravity-aligned model). Every stage reads and
//! writes its files through here, so their names and contents are defined once.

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

    /// Creates the folder (and its parents).
    pub fn create(&self) -> Result<(), WorkspaceError> {
        create_dir(&self.dir)
    }

    /// Writes `tracks.bin`; returns its path.
    pub fn save_tracks(&self, tracks: &Tracks) -> Result<PathBuf, WorkspaceError> {
        self.create()?;
        let path = self.tracks_file();
        tracks.save(&path)?;
        Ok(path)
    }

    /// Reads `tracks.bin`.
    pub fn load_tracks(&self) -> Result<Tracks, WorkspaceError> {
        Ok(Tracks::load(&self.tracks_file())?)
    }

    /// Writes `sparse/` (`scene.bin`, `summary.json` and the COLMAP text model); returns the folder.
    pub fn save_sparse(&self, scene: &Scene) -> Result<PathBuf, WorkspaceError> {
        let sparse = self.sparse_dir();
        create_dir(&sparse)?;
        scene.save(&self.scene_file())?;
        let summary = sparse.join("summary.json");
        let text = serde_json::to_string_pretty(&SceneSummary::of(scene))
            .map_err(|e| WorkspaceError::Io { path: summary.clone(), source: e.into() })?;
        std::fs::write(&summary, text).map_err(|source| WorkspaceError::Io { path: summary, source })?;
        colmap::export(scene, &sparse, colmap::Format::Text)?;
        Ok(sparse)
    }

    /// Reads `sparse/scene.bin`.
    pub fn load_sparse(&self) -> Result<Scene, WorkspaceError> {
        Ok(Scene::load(&self.scene_file())?)
    }

    /// Writes `metric/` (COLMAP text model with frames named by index, and `scene.bin`); returns
    /// the folder.
    pub fn save_metric(&self, scene: &Scene) -> Result<PathBuf, WorkspaceError> {
        let metric = self.metric_dir();
        create_dir(&metric)?;
        colmap::export(scene, &metric, colmap::Format::Text)?;
        scene.save(&metric.join("scene.bin"))?;
        Ok(metric)
    }
}

fn create_dir(dir: &Path) -> Result<(), WorkspaceError> {
    std::fs::create_dir_all(dir).map_err(|source| WorkspaceError::Io { path: dir.to_owned(), source })
}

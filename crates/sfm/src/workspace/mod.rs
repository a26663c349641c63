//! The workspace folder that CLI stages share (like a COLMAP project folder): `tracks.bin`,
//! `sparse/` (the model), `metric/` (the metric, gravity-aligned model) and the report files of
//! `volume`. Every stage reads and writes its files through here, so their names and contents are
//! defined once.
//!
//! Old and new results never mix: a stage first removes the outputs of every later stage (they
//! were made from what it replaces), then writes its own under a temporary name and renames it
//! into place, so a stage that fails leaves its predecessors' files and no later ones. Each stage
//! then records what made its files in `stages.json` (`record`), and reading a stage's files
//! first checks them, and the earlier stages' files they were made from, against that record.

mod record;

use std::path::{Path, PathBuf};

use markerless_track::{Tracks, TracksFileError};

use crate::{colmap, ModelFileError, Scene, SceneSummary};
use record::{hash_if_present, Entry, Record};
pub use record::{hash_path, InputFile, Inputs, RECORD_FILE};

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
    /// `stages.json` is not a record this build reads.
    #[error("{}: {reason}; it records what made each stage's files: use a fresh --out", path.display())]
    BadRecord {
        /// The record.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A stage's files were made from another version of an earlier stage's file.
    #[error(
        "{} was made from another {input} ({} is another run's or was edited since); run `markerless {rerun}` again or use a fresh --out",
        made.display(), file.display()
    )]
    MadeFromAnother {
        /// The later stage's file or folder.
        made: PathBuf,
        /// The earlier stage's file, as named in the workspace (e.g. `tracks.bin`).
        input: String,
        /// That file now.
        file: PathBuf,
        /// The command that makes the later stage again.
        rerun: &'static str,
    },
    /// A stage's file is not the one the stage recorded.
    #[error(
        "{} is not the file `markerless {rerun}` wrote here ({} records another hash: it was replaced or edited); run `markerless {rerun}` again or use a fresh --out",
        file.display(), record.display()
    )]
    Changed {
        /// The file.
        file: PathBuf,
        /// `stages.json`.
        record: PathBuf,
        /// The command that writes it again.
        rerun: &'static str,
    },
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

    /// `stages.json`: what made each stage's files.
    pub fn record_file(&self) -> PathBuf {
        self.dir.join(RECORD_FILE)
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

    /// Writes `tracks.bin` made from `inputs` (removing `sparse/`, `metric/` and the report
    /// files made from the old one) and starts a new record; returns its path.
    pub fn save_tracks(&self, tracks: &Tracks, inputs: &Inputs) -> Result<PathBuf, WorkspaceError> {
        self.create()?;
        self.remove_after(Stage::Tracks)?;
        let path = self.tracks_file();
        let temporary = temporary(&path);
        tracks.save(&temporary)?;
        rename(&temporary, &path)?;
        self.record(Stage::Tracks, inputs, Start::Anew)?;
        Ok(path)
    }

    /// Reads `tracks.bin`, checked against the record.
    pub fn load_tracks(&self) -> Result<Tracks, WorkspaceError> {
        self.check(Stage::Tracks)?;
        Ok(Tracks::load(&self.tracks_file())?)
    }

    /// Writes `sparse/` (`scene.bin`, `summary.json` and the COLMAP text model), made from
    /// `tracks.bin` and `inputs`; returns the folder. Removes `metric/` and the report files
    /// made from the old model.
    pub fn save_sparse(&self, scene: &Scene, inputs: &Inputs) -> Result<PathBuf, WorkspaceError> {
        self.write_sparse(scene)?;
        self.record(Stage::Sparse, inputs, Start::FromRecord)?;
        Ok(self.sparse_dir())
    }

    /// Writes `sparse/` and its summary and COLMAP files.
    fn write_sparse(&self, scene: &Scene) -> Result<(), WorkspaceError> {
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
        })
    }

    /// Writes `sparse/` for a model that was not built from `tracks.bin` (a photo set), made
    /// from `inputs`, removing an old `tracks.bin` so that no later stage mixes the two; starts a
    /// new record.
    pub fn save_untracked_sparse(&self, scene: &Scene, inputs: &Inputs) -> Result<PathBuf, WorkspaceError> {
        let tracks = self.tracks_file();
        remove(&tracks, std::fs::remove_file(&tracks))?;
        self.write_sparse(scene)?;
        self.record(Stage::Sparse, inputs, Start::Anew)?;
        Ok(self.sparse_dir())
    }

    /// Reads `sparse/scene.bin`, checked (with the `tracks.bin` it was made from) against the
    /// record.
    pub fn load_sparse(&self) -> Result<Scene, WorkspaceError> {
        self.check(Stage::Sparse)?;
        Ok(Scene::load(&self.scene_file())?)
    }

    /// Writes `metric/` (COLMAP text model with frames named by index, and `scene.bin`), made
    /// from `sparse/scene.bin` and `inputs`; returns the folder. Removes the report files made
    /// from the old one.
    pub fn save_metric(&self, scene: &Scene, inputs: &Inputs) -> Result<PathBuf, WorkspaceError> {
        self.create()?;
        self.remove_after(Stage::Metric)?;
        let metric = self.metric_dir();
        replace_dir(&metric, |dir| {
            colmap::export(scene, dir, colmap::Format::Text)?;
            Ok(scene.save(&dir.join("scene.bin"))?)
        })?;
        self.record(Stage::Metric, inputs, Start::FromRecord)?;
        Ok(metric)
    }

    /// Records the report files, just written into the folder, as made from `metric/scene.bin`
    /// and `inputs`.
    pub fn record_report(&self, inputs: &Inputs) -> Result<(), WorkspaceError> {
        self.record(Stage::Report, inputs, Start::FromRecord)
    }

    /// Enters `stage` into the record (dropping the later stages' entries) with the hashes of
    /// the earlier stage's files it was made from and of its own, and writes the record.
    fn record(&self, stage: Stage, inputs: &Inputs, start: Start) -> Result<(), WorkspaceError> {
        let mut record = match start {
            Start::Anew => Record::default(),
            Start::FromRecord => Record::read(&self.record_file())?.unwrap_or_default(),
        };
        let hashes = |names: &[&str]| -> Result<_, WorkspaceError> {
            let mut hashes = std::collections::BTreeMap::new();
            for name in names {
                if let Some(hash) = hash_if_present(&self.dir.join(name))? {
                    hashes.insert((*name).to_owned(), hash);
                }
            }
            Ok(hashes)
        };
        let entry = Entry {
            made_from: hashes(stage.made_from())?,
            inputs: inputs.clone(),
            outputs: hashes(stage.outputs())?,
        };
        let stages = &mut record.stages;
        for later in Stage::ALL.into_iter().filter(|s| *s > stage) {
            *later.entry(stages) = None;
        }
        *stage.entry(stages) = Some(entry);
        record.write(&self.record_file())
    }

    /// Checks the files of `stage` and of every earlier stage against the record, latest first:
    /// each recorded output must be the file now there, and so must each earlier stage's file it
    /// was made from. A stage without an entry, or a workspace without `stages.json` (written
    /// before records were kept), is read as it is; so is a recorded file that is now missing
    /// (reading it fails).
    fn check(&self, stage: Stage) -> Result<(), WorkspaceError> {
        let Some(mut record) = Record::read(&self.record_file())? else { return Ok(()) };
        // A file an entry names twice (a stage's output, the next one's input) is read once.
        let mut known = std::collections::BTreeMap::<String, Option<String>>::new();
        let mut differs = |name: &str, hash: &str| -> Result<bool, WorkspaceError> {
            if !known.contains_key(name) {
                known.insert(name.to_owned(), hash_if_present(&self.dir.join(name))?);
            }
            Ok(known[name].as_ref().is_some_and(|now| now != hash))
        };
        for s in Stage::ALL.into_iter().rev().filter(|s| *s <= stage) {
            let Some(entry) = s.entry(&mut record.stages).take() else { continue };
            for (name, hash) in &entry.made_from {
                if differs(name, hash)? {
                    return Err(WorkspaceError::MadeFromAnother {
                        made: self.dir.join(s.made()),
                        input: name.clone(),
                        file: self.dir.join(name),
                        rerun: s.command(),
                    });
                }
            }
            for (name, hash) in &entry.outputs {
                if differs(name, hash)? {
                    return Err(WorkspaceError::Changed {
                        file: self.dir.join(name),
                        record: self.record_file(),
                        rerun: s.command(),
                    });
                }
            }
        }
        Ok(())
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

/// Where a stage's entry goes: a new record (its inputs come from outside the workspace), or
/// the one there.
#[derive(Clone, Copy)]
enum Start {
    Anew,
    FromRecord,
}

/// The stages whose outputs a workspace holds, in the order they run.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Stage {
    Tracks,
    Sparse,
    Metric,
    Report,
}

impl Stage {
    const ALL: [Stage; 4] = [Stage::Tracks, Stage::Sparse, Stage::Metric, Stage::Report];

    /// Its entry in the record.
    fn entry(self, stages: &mut record::Stages) -> &mut Option<Entry> {
        match self {
            Stage::Tracks => &mut stages.tracks,
            Stage::Sparse => &mut stages.sparse,
            Stage::Metric => &mut stages.metric,
            Stage::Report => &mut stages.report,
        }
    }

    /// What it makes, as messages name it.
    fn made(self) -> &'static str {
        match self {
            Stage::Tracks => "tracks.bin",
            Stage::Sparse => "sparse/",
            Stage::Metric => "metric/",
            Stage::Report => "report.json",
        }
    }

    /// Its files that are read later (or, for the report, read by people).
    fn outputs(self) -> &'static [&'static str] {
        match self {
            Stage::Tracks => &["tracks.bin"],
            Stage::Sparse => &["sparse/scene.bin"],
            Stage::Metric => &["metric/scene.bin"],
            Stage::Report => &REPORT_FILES,
        }
    }

    /// The earlier stage's files it is made from.
    fn made_from(self) -> &'static [&'static str] {
        match self {
            Stage::Tracks => &[],
            Stage::Sparse => Stage::Tracks.outputs(),
            Stage::Metric => Stage::Sparse.outputs(),
            Stage::Report => Stage::Metric.outputs(),
        }
    }

    /// The command that makes it again.
    fn command(self) -> &'static str {
        match self {
            Stage::Tracks => "track",
            Stage::Sparse => "reconstruct",
            Stage::Metric => "scale",
            Stage::Report => "volume",
        }
    }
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
        ws.save_untracked_sparse(&scene, &Inputs::default()).unwrap();
        assert!(!ws.tracks_file().exists(), "the video's tracks do not belong to the photo model");
        assert!(!ws.metric_dir().exists() && !dir.path().join("report.json").exists());
        assert!(ws.sparse_dir().join("scene.bin").is_file());
    }

    #[test]
    fn a_stage_made_from_another_runs_file_is_refused_and_an_unrecorded_one_read() {
        let dir = tempfile::tempdir().unwrap();
        let ws = Workspace::at(dir.path());
        let tracks = Tracks { width: 64, height: 48, timestamps: vec![0.0, 0.1], ..Tracks::default() };
        let mut inputs = Inputs::default();
        inputs.setting("max_corners", 10);
        ws.save_tracks(&tracks, &inputs).unwrap();
        ws.save_sparse(&Scene::default(), &Inputs::default()).unwrap();
        ws.load_sparse().unwrap();

        let other = Tracks { timestamps: vec![0.0, 0.2], ..tracks.clone() };
        other.save(&ws.tracks_file()).unwrap();
        let err = ws.load_sparse().unwrap_err();
        assert!(
            matches!(&err, WorkspaceError::MadeFromAnother { input, .. } if input == "tracks.bin"),
            "{err}"
        );
        assert!(err.to_string().contains("sparse/ was made from another tracks.bin"), "{err}");
        assert!(matches!(ws.load_tracks(), Err(WorkspaceError::Changed { .. })));

        tracks.save(&ws.tracks_file()).unwrap();
        ws.load_sparse().unwrap();
        let mut scene = Scene::default();
        scene.cameras.push(markerless_geom::Camera::pinhole(64, 48, 60.0, 60.0, 31.5, 23.5).unwrap());
        scene.save(&ws.scene_file()).unwrap();
        let err = ws.load_sparse().unwrap_err().to_string();
        assert!(err.contains("scene.bin is not the file `markerless reconstruct` wrote"), "{err}");

        // A workspace from before the record is read as it is.
        std::fs::remove_file(ws.record_file()).unwrap();
        assert_eq!(ws.load_sparse().unwrap(), scene);
    }
}

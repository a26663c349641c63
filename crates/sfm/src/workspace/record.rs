//! `stages.json`: what made each stage's files, so that the files of another run, or an edited
//! one, are recognised before a later stage reads them.
//!
//! One entry per stage that wrote into the workspace (`tracks`, `sparse`, `metric`, `report`):
//! the hashes of the files it wrote that are read later (`outputs`), of the earlier stage's file
//! it was made from (`made_from`), of each file from outside with the path given (`inputs`:
//! video, camera.json, frames.csv, IMU log, photos) and the settings that change its result.
//! Every hash is FNV-1a 64, 16 hex digits; it recognises a replaced or edited file, it is no
//! seal against forgery.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use markerless_container::Fnv1a64;
use serde::{Deserialize, Serialize};

use super::WorkspaceError;
use crate::MapperOptions;

/// The record's file name in the workspace.
pub const RECORD_FILE: &str = "stages.json";

/// The record layout this build writes and reads.
const VERSION: u32 = 1;

/// An input file from outside the workspace: the path as given and its hash.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputFile {
    /// The path as the user gave it.
    pub path: PathBuf,
    /// FNV-1a 64 of its bytes (a folder: of its files, see [`hash_path`]), 16 hex digits.
    pub fnv1a64: String,
}

/// What a stage was made from outside the workspace: its input files and its settings.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Inputs {
    /// Input files by role (`video`, `camera.json`, `frames.csv`, `imu`, `images`).
    #[serde(rename = "inputs")]
    pub files: BTreeMap<String, InputFile>,
    /// The settings that change the stage's result, by flag name.
    pub settings: BTreeMap<String, serde_json::Value>,
}

impl Inputs {
    /// Adds the input file (or folder) `path` as `role`, hashed.
    pub fn file(&mut self, role: &str, path: &Path) -> Result<(), WorkspaceError> {
        let fnv1a64 = hash_path(path)?;
        self.files.insert(role.to_owned(), InputFile { path: path.to_owned(), fnv1a64 });
        Ok(())
    }

    /// Adds a setting (a value that cannot be JSON is recorded as `null`).
    pub fn setting(&mut self, name: &str, value: impl Serialize) {
        self.settings.insert(name.to_owned(), serde_json::to_value(value).unwrap_or_default());
    }

    /// Adds the mapper settings a user sets: `seed`, `all_frames` and `refine_intrinsics`.
    pub fn mapper(&mut self, options: &MapperOptions) {
        self.setting("seed", options.seed);
        self.setting("all_frames", options.register_non_keyframes);
        let r = options.refine_intrinsics;
        let refined: Vec<&str> =
            [(r.focal, "focal"), (r.principal_point, "principal-point"), (r.distortion, "distortion")]
                .into_iter()
                .filter_map(|(on, name)| on.then_some(name))
                .collect();
        self.setting("refine_intrinsics", refined);
    }
}

/// One stage's entry.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// Hashes of the earlier stage's files it read, by path in the workspace.
    pub made_from: BTreeMap<String, String>,
    /// Its input files and settings.
    #[serde(flatten)]
    pub inputs: Inputs,
    /// Hashes of the files it wrote that are read later, by path in the workspace.
    pub outputs: BTreeMap<String, String>,
}

/// The entries, in the order the stages run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Stages {
    /// `tracks.bin`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracks: Option<Entry>,
    /// `sparse/`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sparse: Option<Entry>,
    /// `metric/`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metric: Option<Entry>,
    /// The report files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub report: Option<Entry>,
}

/// The whole `stages.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Record {
    /// Layout version, 1.
    pub version: u32,
    /// The hash of every entry, `"fnv1a64"`.
    pub hash: String,
    /// One entry per recorded stage.
    pub stages: Stages,
}

impl Default for Record {
    fn default() -> Self {
        Self { version: VERSION, hash: "fnv1a64".into(), stages: Stages::default() }
    }
}

impl Record {
    /// Reads `path`; `None` when there is none (a workspace written before records were kept).
    pub fn read(path: &Path) -> Result<Option<Record>, WorkspaceError> {
        let bad = |reason: String| WorkspaceError::BadRecord { path: path.to_owned(), reason };
        let bytes = match std::fs::read(path) {
            Ok(bytes) => bytes,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(WorkspaceError::Io { path: path.to_owned(), source }),
        };
        let record: Record = serde_json::from_slice(&bytes).map_err(|e| bad(e.to_string()))?;
        if record.version != VERSION || record.hash != "fnv1a64" {
            return Err(bad(format!(
                "version {} with hash {:?} (this build reads version {VERSION}, fnv1a64)",
                record.version, record.hash
            )));
        }
        Ok(Some(record))
    }

    /// Writes the record to `path` under a temporary name, then renames it into place.
    pub fn write(&self, path: &Path) -> Result<(), WorkspaceError> {
        let io = |source| WorkspaceError::Io { path: path.to_owned(), source };
        let text = serde_json::to_string_pretty(self).map_err(|e| io(e.into()))? + "\n";
        let temporary = super::temporary(path);
        std::fs::write(&temporary, text).map_err(io)?;
        std::fs::rename(&temporary, path).map_err(io)
    }
}

/// FNV-1a 64 of a file's bytes as 16 hex digits; of a folder, of each file directly in it in
/// name order: its name, a zero byte, its length (u64, little-endian) and its bytes.
pub fn hash_path(path: &Path) -> Result<String, WorkspaceError> {
    let io = |path: &Path, source| WorkspaceError::Io { path: path.to_owned(), source };
    let mut hash = Fnv1a64::default();
    if path.is_dir() {
        let mut files = Vec::new();
        for entry in std::fs::read_dir(path).map_err(|e| io(path, e))? {
            let file = entry.map_err(|e| io(path, e))?.path();
            if file.is_file() {
                files.push(file);
            }
        }
        files.sort();
        for file in files {
            let name = file.file_name().unwrap_or_default().as_encoded_bytes().to_vec();
            let len = std::fs::metadata(&file).map_err(|e| io(&file, e))?.len();
            hash.update(&name);
            hash.update(&[0]);
            hash.update(&len.to_le_bytes());
            feed(&mut hash, &file).map_err(|e| io(&file, e))?;
        }
    } else {
        feed(&mut hash, path).map_err(|e| io(path, e))?;
    }
    Ok(format!("{:016x}", hash.finish()))
}

/// The hash of `path`, `None` when there is no such file.
pub fn hash_if_present(path: &Path) -> Result<Option<String>, WorkspaceError> {
    match hash_path(path) {
        Err(WorkspaceError::Io { source, .. }) if source.kind() == std::io::ErrorKind::NotFound => Ok(None),
        other => other.map(Some),
    }
}

/// Feeds the bytes of the file `path` to `hash`, 1 MiB at a time.
fn feed(hash: &mut Fnv1a64, path: &Path) -> std::io::Result<()> {
    let mut file = std::fs::File::open(path)?;
    let mut buffer = vec![0; 1 << 20];
    loop {
        match file.read(&mut buffer)? {
            0 => return Ok(()),
            n => hash.update(&buffer[..n]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_hashes_to_the_fnv1a64_of_its_bytes_and_a_folder_to_its_files() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("a.txt");
        std::fs::write(&file, b"foobar").unwrap();
        assert_eq!(hash_path(&file).unwrap(), "85944171f73967e8");
        let folder = dir.path().join("frames");
        std::fs::create_dir(&folder).unwrap();
        std::fs::write(folder.join("1.png"), b"one").unwrap();
        let before = hash_path(&folder).unwrap();
        std::fs::write(folder.join("1.png"), b"One").unwrap();
        assert_ne!(hash_path(&folder).unwrap(), before, "a changed frame changes the folder's hash");
        assert_eq!(hash_if_present(&dir.path().join("none")).unwrap(), None);
    }

    #[test]
    fn a_record_reads_back_and_another_version_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(RECORD_FILE);
        assert_eq!(Record::read(&path).unwrap(), None);
        let mut record = Record::default();
        let mut inputs = Inputs::default();
        inputs.setting("max_corners", 1100);
        record.stages.tracks = Some(Entry { inputs, ..Entry::default() });
        record.write(&path).unwrap();
        assert_eq!(Record::read(&path).unwrap(), Some(record));
        std::fs::write(&path, r#"{"version": 2, "hash": "fnv1a64", "stages": {}}"#).unwrap();
        let err = Record::read(&path).unwrap_err().to_string();
        assert!(err.contains("stages.json") && err.contains("version 2"), "{err}");
    }
}

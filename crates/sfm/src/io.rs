//! Shared pieces of the model readers and writers: the file error type and a little-endian
//! byte cursor.

use std::path::{Path, PathBuf};

use crate::scene::SceneError;

/// Why a model file could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum ModelFileError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A binary file is damaged, truncated or of an unknown version.
    #[error("{path}: corrupt model file: {reason}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the offset or field.
        reason: String,
    },
    /// A text file has a malformed line.
    #[error("{path}:{line}: {reason}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// The model is not consistent (dangling ids, non-finite values) or not representable.
    #[error("{path}: {source}")]
    Invalid {
        /// The file or folder.
        path: PathBuf,
        /// The inconsistency.
        source: SceneError,
    },
}

impl ModelFileError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io { path: path.to_owned(), source }
    }

    pub(crate) fn invalid(path: &Path, reason: impl Into<String>) -> Self {
        Self::Invalid { path: path.to_owned(), source: SceneError(reason.into()) }
    }
}

/// Reads a whole file, naming it in the error.
pub(crate) fn read(path: &Path) -> Result<Vec<u8>, ModelFileError> {
    std::fs::read(path).map_err(|e| ModelFileError::io(path, e))
}

/// Writes a whole file, naming it in the error.
pub(crate) fn write(path: &Path, bytes: &[u8]) -> Result<(), ModelFileError> {
    std::fs::write(path, bytes).map_err(|e| ModelFileError::io(path, e))
}

/// FNV-1a 64-bit hash.
pub(crate) fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

/// Little-endian cursor whose errors say what was being read and where.
pub(crate) struct ByteReader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

macro_rules! read_le {
    ($name:ident, $t:ty) => {
        pub(crate) fn $name(&mut self, what: &str) -> Result<$t, String> {
            let b = self.take(std::mem::size_of::<$t>(), what)?;
            Ok(<$t>::from_le_bytes(b.try_into().expect("sized slice")))
        }
    };
}

impl<'a> ByteReader<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, pos: 0 }
    }

    pub(crate) fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        if self.bytes.len() - self.pos < n {
            return Err(format!("truncated at byte {} while reading {what}", self.pos));
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    /// Fails unless `n` more bytes remain (guards allocations sized by a count field).
    pub(crate) fn ensure(&self, n: usize, what: &str) -> Result<(), String> {
        if self.bytes.len() - self.pos < n {
            return Err(format!(
                "truncated: {what} needs {n} bytes but only {} remain",
                self.bytes.len() - self.pos
            ));
        }
        Ok(())
    }

    pub(crate) fn remaining(&self) -> usize {
        self.bytes.len() - self.pos
    }

    /// A NUL-terminated UTF-8 string.
    pub(crate) fn cstr(&mut self, what: &str) -> Result<String, String> {
        let rest = &self.bytes[self.pos..];
        let n = rest.iter().position(|&b| b == 0).ok_or_else(|| format!("{what} is not NUL-terminated"))?;
        let s = std::str::from_utf8(&rest[..n]).map_err(|_| format!("{what} is not UTF-8"))?.to_owned();
        self.pos += n + 1;
        Ok(s)
    }

    read_le!(u8, u8);
    read_le!(u32, u32);
    read_le!(i32, i32);
    read_le!(u64, u64);
    read_le!(f64, f64);
}

/// A unit quaternion from stored `[w, x, y, z]`: kept bit for bit when already unit length
/// (within 1e-9), else normalized; fails on zero or non-finite values.
pub(crate) fn unit_quaternion(q: &[f64; 4]) -> Result<nalgebra::UnitQuaternion<f64>, String> {
    let normalized = markerless_geom::quat_from_wxyz(q).map_err(|e| e.to_string())?;
    let raw = nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]);
    Ok(if (raw.norm() - 1.0).abs() < 1e-9 {
        nalgebra::UnitQuaternion::new_unchecked(raw)
    } else {
        normalized
    })
}

//! Track results and their compact binary file `tracks.bin`.
//!
//! # `tracks.bin`, version 1
//! All numbers little-endian.
//!
//! | field | type | meaning |
//! |---|---|---|
//! | magic | 8 bytes | `MLTRACKS` |
//! | version | u32 | 1 |
//! | width, height | u32, u32 | frame size, pixels |
//! | n_frames | u32 | frames pushed |
//! | n_keyframes | u32 | |
//! | n_tracks | u32 | |
//! | timestamps | n_frames × f64 | frame times, seconds |
//! | keyframes | n_keyframes × u32 | keyframe frame indices, strictly increasing |
//! | tracks | n_tracks × track | see below |
//! | checksum | u64 | FNV-1a 64 of every preceding byte |
//!
//! A track is `id: u64`, `n_obs: u32`, then `n_obs × (frame: u32, x: f32, y: f32)` with frames
//! strictly increasing and `x, y` the pixel position (pixel centres at integers). Ids are unique.
//! Readers reject a wrong magic, an unknown version, a checksum mismatch, a truncated or
//! over-long file and any field that breaks these rules, naming what was wrong.

use std::path::{Path, PathBuf};

/// One sighting of a track: frame index and pixel position (pixel centres at integers).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    /// Frame index from 0.
    pub frame: u32,
    /// Column, pixels.
    pub x: f32,
    /// Row, pixels.
    pub y: f32,
}

/// A feature followed over consecutive frames.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// Unique id within its [`Tracks`].
    pub id: u64,
    /// Sightings in increasing frame order.
    pub observations: Vec<Observation>,
}

/// Every track of a video and its keyframes.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Tracks {
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// Frame timestamps, seconds, one per frame.
    pub timestamps: Vec<f64>,
    /// Keyframe indices, increasing.
    pub keyframes: Vec<u32>,
    /// All tracks, including ones that ended.
    pub tracks: Vec<Track>,
}

/// `tracks.bin` could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum TracksFileError {
    /// The file system failed.
    #[error("{path}: {source}")]
    Io {
        /// File concerned.
        path: PathBuf,
        /// Underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a valid `tracks.bin`.
    #[error("{path}: not a valid tracks.bin: {reason}; re-run `markerless track` to regenerate it")]
    Corrupt {
        /// File concerned.
        path: PathBuf,
        /// What was wrong.
        reason: String,
    },
    /// The tracks break the format's rules and cannot be written.
    #[error("cannot write tracks: {0}")]
    Invalid(String),
}

const MAGIC: &[u8; 8] = b"MLTRACKS";
const VERSION: u32 = 1;

/// FNV-1a 64-bit hash.
fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

impl Tracks {
    /// Mean number of observations per track (0 without tracks).
    pub fn mean_track_length(&self) -> f64 {
        if self.tracks.is_empty() {
            return 0.0;
        }
        self.tracks.iter().map(|t| t.observations.len()).sum::<usize>() as f64 / self.tracks.len() as f64
    }

    /// Checks the format's rules: unique ids, frames increasing and below the frame count,
    /// finite positions, increasing keyframes, one timestamp per frame.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.timestamps.len();
        u32::try_from(n).map_err(|_| format!("{n} frames exceed the u32 range"))?;
        u32::try_from(self.tracks.len()).map_err(|_| "too many tracks for u32".to_string())?;
        if let Some(i) = self.timestamps.iter().position(|t| !t.is_finite()) {
            return Err(format!("timestamp of frame {i} is not finite"));
        }
        if let Some(w) = self.keyframes.windows(2).find(|w| w[0] >= w[1]) {
            return Err(format!("keyframes not strictly increasing ({} then {})", w[0], w[1]));
        }
        if let Some(&k) = self.keyframes.iter().find(|&&k| k as usize >= n) {
            return Err(format!("keyframe {k} is not below the frame count {n}"));
        }
        let mut ids: Vec<u64> = self.tracks.iter().map(|t| t.id).collect();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(format!("track id {} appears twice", w[0]));
        }
        for t in &self.tracks {
            u32::try_from(t.observations.len()).map_err(|_| format!("track {} is too long", t.id))?;
            if let Some(w) = t.observations.windows(2).find(|w| w[0].frame >= w[1].frame) {
                return Err(format!(
                    "track {}: frames not increasing ({} then {})",
                    t.id, w[0].frame, w[1].frame
                ));
            }
            for o in &t.observations {
                if o.frame as usize >= n {
                    return Err(format!(
                        "track {}: frame {} is not below the frame count {n}",
                        t.id, o.frame
                    ));
                }
                if !(o.x.is_finite() && o.y.is_finite()) {
                    return Err(format!("track {}: position at frame {} is not finite", t.id, o.frame));
                }
            }
        }
        Ok(())
    }

    /// Encodes the tracks as `tracks.bin` bytes (format in the module doc).
    pub fn to_bytes(&self) -> Result<Vec<u8>, TracksFileError> {
        self.validate().map_err(TracksFileError::Invalid)?;
        let n_obs: usize = self.tracks.iter().map(|t| t.observations.len()).sum();
        let mut b = Vec::with_capacity(40 + 8 * self.timestamps.len() + 12 * self.tracks.len() + 12 * n_obs);
        b.extend_from_slice(MAGIC);
        for v in [
            VERSION,
            self.width,
            self.height,
            self.timestamps.len() as u32,
            self.keyframes.len() as u32,
            self.tracks.len() as u32,
        ] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        self.timestamps.iter().for_each(|t| b.extend_from_slice(&t.to_le_bytes()));
        self.keyframes.iter().for_each(|k| b.extend_from_slice(&k.to_le_bytes()));
        for t in &self.tracks {
            b.extend_from_slice(&t.id.to_le_bytes());
            b.extend_from_slice(&(t.observations.len() as u32).to_le_bytes());
            for o in &t.observations {
                b.extend_from_slice(&o.frame.to_le_bytes());
                b.extend_from_slice(&o.x.to_le_bytes());
                b.extend_from_slice(&o.y.to_le_bytes());
            }
        }
        let sum = fnv1a64(&b);
        b.extend_from_slice(&sum.to_le_bytes());
        Ok(b)
    }

    /// Decodes `tracks.bin` bytes; `path` only names the source in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, TracksFileError> {
        let corrupt = |reason: String| TracksFileError::Corrupt { path: path.to_owned(), reason };
        if bytes.len() < MAGIC.len() + 4 || &bytes[..8] != MAGIC {
            return Err(corrupt("missing the MLTRACKS magic at the start".into()));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if version != VERSION {
            return Err(corrupt(format!("unsupported version {version} (this build reads {VERSION})")));
        }
        if bytes.len() < 8 + 24 + 8 {
            return Err(corrupt(format!("truncated: {} bytes is shorter than the header", bytes.len())));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 8);
        let stored = u64::from_le_bytes(tail.try_into().expect("8 bytes"));
        if fnv1a64(body) != stored {
            return Err(corrupt("checksum mismatch (file truncated or damaged)".into()));
        }
        let mut r = Reader { bytes: body, pos: 12 };
        let width = r.u32().map_err(&corrupt)?;
        let height = r.u32().map_err(&corrupt)?;
        let n_frames = r.u32().map_err(&corrupt)? as usize;
        let n_kf = r.u32().map_err(&corrupt)? as usize;
        let n_tracks = r.u32().map_err(&corrupt)? as usize;
        r.ensure(n_frames * 8 + n_kf * 4 + n_tracks * 12).map_err(&corrupt)?;
        let timestamps = (0..n_frames).map(|_| r.f64()).collect::<Result<Vec<_>, _>>().map_err(&corrupt)?;
        let keyframes = (0..n_kf).map(|_| r.u32()).collect::<Result<Vec<_>, _>>().map_err(&corrupt)?;
        let mut tracks = Vec::with_capacity(n_tracks);
        for _ in 0..n_tracks {
            let id = r.u64().map_err(&corrupt)?;
            let n_obs = r.u32().map_err(&corrupt)? as usize;
            r.ensure(n_obs * 12).map_err(&corrupt)?;
            let observations = (0..n_obs)
                .map(|_| Ok(Observation { frame: r.u32()?, x: r.f32()?, y: r.f32()? }))
                .collect::<Result<Vec<_>, String>>()
                .map_err(&corrupt)?;
            tracks.push(Track { id, observations });
        }
        if r.pos != body.len() {
            return Err(corrupt(format!("{} unexpected bytes after the last track", body.len() - r.pos)));
        }
        let out = Self { width, height, timestamps, keyframes, tracks };
        out.validate().map_err(corrupt)?;
        Ok(out)
    }

    /// Writes `tracks.bin` to `path`.
    pub fn save(&self, path: &Path) -> Result<(), TracksFileError> {
        let bytes = self.to_bytes()?;
        std::fs::write(path, bytes).map_err(|source| TracksFileError::Io { path: path.to_owned(), source })
    }

    /// Reads `tracks.bin` from `path`.
    pub fn load(path: &Path) -> Result<Self, TracksFileError> {
        let bytes =
            std::fs::read(path).map_err(|source| TracksFileError::Io { path: path.to_owned(), source })?;
        Self::from_bytes(&bytes, path)
    }
}

/// Little-endian cursor over the checksummed body.
struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    fn ensure(&self, n: usize) -> Result<(), String> {
        if self.bytes.len() - self.pos < n {
            return Err(format!("truncated at byte {}: {n} more bytes needed", self.pos));
        }
        Ok(())
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], String> {
        self.ensure(N)?;
        let out = self.bytes[self.pos..self.pos + N].try_into().expect("N bytes");
        self.pos += N;
        Ok(out)
    }

    fn u32(&mut self) -> Result<u32, String> {
        self.take().map(u32::from_le_bytes)
    }

    fn u64(&mut self) -> Result<u64, String> {
        self.take().map(u64::from_le_bytes)
    }

    fn f32(&mut self) -> Result<f32, String> {
        self.take().map(f32::from_le_bytes)
    }

    fn f64(&mut self) -> Result<f64, String> {
        self.take().map(f64::from_le_bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Tracks {
        Tracks {
            width: 64,
            height: 48,
            timestamps: vec![0.0, 0.04, 0.08],
            keyframes: vec![0, 2],
            tracks: vec![
                Track {
                    id: 7,
                    observations: vec![
                        Observation { frame: 0, x: 1.5, y: 2.25 },
                        Observation { frame: 1, x: 1.75, y: 2.5 },
                    ],
                },
                Track { id: 9, observations: vec![Observation { frame: 2, x: 60.0, y: 40.125 }] },
            ],
        }
    }

    #[test]
    fn round_trip_is_exact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("tracks.bin");
        let t = sample();
        t.save(&path).unwrap();
        assert_eq!(Tracks::load(&path).unwrap(), t);
        assert!((t.mean_track_length() - 1.5).abs() < 1e-12);
        assert_eq!(
            Tracks::from_bytes(&Tracks::default().to_bytes().unwrap(), &path).unwrap(),
            Tracks::default()
        );
    }

    #[test]
    fn corrupt_files_are_rejected_with_a_reason() {
        let p = Path::new("tracks.bin");
        let good = sample().to_bytes().unwrap();
        let reason = |bytes: &[u8]| match Tracks::from_bytes(bytes, p) {
            Err(TracksFileError::Corrupt { reason, .. }) => reason,
            other => panic!("expected a corrupt-file error, got {other:?}"),
        };
        assert!(reason(b"PNG\x00junkjunk").contains("magic"));
        assert!(reason(&good[..good.len() - 3]).contains("checksum"));
        let mut flipped = good.clone();
        flipped[50] ^= 0x10;
        assert!(reason(&flipped).contains("checksum"));
        let mut v2 = good.clone();
        v2[8] = 2;
        assert!(reason(&v2).contains("version 2"));
        // A self-consistent checksum over a body that breaks the rules: keyframe 5 of 3 frames.
        let mut bad = sample();
        bad.keyframes = vec![0, 5];
        let mut body = {
            let mut ok = sample().to_bytes().unwrap();
            ok.truncate(ok.len() - 8);
            ok
        };
        let kf_at = 8 + 24 + 3 * 8 + 4;
        body[kf_at..kf_at + 4].copy_from_slice(&5u32.to_le_bytes());
        let sum = fnv1a64(&body);
        body.extend_from_slice(&sum.to_le_bytes());
        assert!(reason(&body).contains("keyframe 5"));
        assert!(matches!(bad.to_bytes(), Err(TracksFileError::Invalid(_))));
        let err = Tracks::load(Path::new("/nonexistent/tracks.bin")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/tracks.bin"));
    }
}

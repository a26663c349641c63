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

use markerless_container::{ContainerError, Format, Reader};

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
    /// The file was written in another version of the format.
    #[error("{path}: {source}")]
    Version {
        /// File concerned.
        path: PathBuf,
        /// The version found and what to do.
        #[source]
        source: ContainerError,
    },
    /// The file is not a valid `tracks.bin`.
    #[error("{path}: not a valid tracks.bin: {reason}; re-run `markerless track` to regenerate it")]
    Corrupt {
        /// File concerned.
        path: PathBuf,
        /// What was wrong.
        reason: TracksCorruption,
    },
    /// The tracks break the format's rules and cannot be written.
    #[error("cannot write tracks: {0}")]
    Invalid(#[from] TracksRuleError),
}

/// What is wrong inside a damaged `tracks.bin`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TracksCorruption {
    /// The container (magic, checksum, lengths) is damaged.
    #[error(transparent)]
    Container(#[from] ContainerError),
    /// The content breaks a rule of the format.
    #[error(transparent)]
    Rule(#[from] TracksRuleError),
}

/// A rule of the `tracks.bin` format that [`Tracks`] break.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TracksRuleError {
    /// More frames than a u32 counts.
    #[error("{0} frames exceed the u32 range")]
    TooManyFrames(usize),
    /// More tracks than a u32 counts.
    #[error("{0} tracks exceed the u32 range")]
    TooManyTracks(usize),
    /// A timestamp is NaN or infinite.
    #[error("timestamp of frame {0} is not finite")]
    NonFiniteTimestamp(usize),
    /// Two keyframes out of order.
    #[error("keyframes not strictly increasing ({first} then {then})")]
    KeyframeOrder {
        /// Earlier keyframe.
        first: u32,
        /// The one after it.
        then: u32,
    },
    /// A keyframe index past the last frame.
    #[error("keyframe {keyframe} is not below the frame count {frames}")]
    KeyframeRange {
        /// Keyframe index.
        keyframe: u32,
        /// Frames in the file.
        frames: usize,
    },
    /// Two tracks share an id.
    #[error("track id {0} appears twice")]
    DuplicateId(u64),
    /// A track with more observations than a u32 counts.
    #[error("track {0} is too long")]
    TrackTooLong(u64),
    /// Two observations of a track out of frame order.
    #[error("track {track}: frames not increasing ({first} then {then})")]
    ObservationOrder {
        /// Track id.
        track: u64,
        /// Earlier frame.
        first: u32,
        /// The one after it.
        then: u32,
    },
    /// An observation in a frame past the last one.
    #[error("track {track}: frame {frame} is not below the frame count {frames}")]
    ObservationRange {
        /// Track id.
        track: u64,
        /// Frame of the observation.
        frame: u32,
        /// Frames in the file.
        frames: usize,
    },
    /// An observation at a NaN or infinite position.
    #[error("track {track}: position at frame {frame} is not finite")]
    NonFinitePosition {
        /// Track id.
        track: u64,
        /// Frame of the observation.
        frame: u32,
    },
}

/// The `tracks.bin` container.
const FORMAT: Format =
    Format { name: "tracks.bin", magic: b"MLTRACKS", version: 1, remedy: "re-run `markerless track`" };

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
    pub fn validate(&self) -> Result<(), TracksRuleError> {
        use TracksRuleError as E;
        let n = self.timestamps.len();
        u32::try_from(n).map_err(|_| E::TooManyFrames(n))?;
        u32::try_from(self.tracks.len()).map_err(|_| E::TooManyTracks(self.tracks.len()))?;
        if let Some(i) = self.timestamps.iter().position(|t| !t.is_finite()) {
            return Err(E::NonFiniteTimestamp(i));
        }
        if let Some(w) = self.keyframes.windows(2).find(|w| w[0] >= w[1]) {
            return Err(E::KeyframeOrder { first: w[0], then: w[1] });
        }
        if let Some(&k) = self.keyframes.iter().find(|&&k| k as usize >= n) {
            return Err(E::KeyframeRange { keyframe: k, frames: n });
        }
        let mut ids: Vec<u64> = self.tracks.iter().map(|t| t.id).collect();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(E::DuplicateId(w[0]));
        }
        for t in &self.tracks {
            u32::try_from(t.observations.len()).map_err(|_| E::TrackTooLong(t.id))?;
            if let Some(w) = t.observations.windows(2).find(|w| w[0].frame >= w[1].frame) {
                return Err(E::ObservationOrder { track: t.id, first: w[0].frame, then: w[1].frame });
            }
            for o in &t.observations {
                if o.frame as usize >= n {
                    return Err(E::ObservationRange { track: t.id, frame: o.frame, frames: n });
                }
                if !(o.x.is_finite() && o.y.is_finite()) {
                    return Err(E::NonFinitePosition { track: t.id, frame: o.frame });
                }
            }
        }
        Ok(())
    }

    /// Encodes the tracks as `tracks.bin` bytes (format in the module doc).
    pub fn to_bytes(&self) -> Result<Vec<u8>, TracksFileError> {
        self.validate()?;
        let n_obs: usize = self.tracks.iter().map(|t| t.observations.len()).sum();
        let mut w = FORMAT.writer(20 + 8 * self.timestamps.len() + 12 * self.tracks.len() + 12 * n_obs);
        for v in [
            self.width,
            self.height,
            self.timestamps.len() as u32,
            self.keyframes.len() as u32,
            self.tracks.len() as u32,
        ] {
            w.u32(v);
        }
        self.timestamps.iter().for_each(|&t| w.f64(t));
        self.keyframes.iter().for_each(|&k| w.u32(k));
        for t in &self.tracks {
            w.u64(t.id);
            w.u32(t.observations.len() as u32);
            for o in &t.observations {
                w.u32(o.frame);
                w.f32(o.x);
                w.f32(o.y);
            }
        }
        Ok(w.finish())
    }

    /// Decodes `tracks.bin` bytes; `path` only names the source in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, TracksFileError> {
        let out = FORMAT.open(bytes).map_err(TracksCorruption::from).and_then(|mut r| Ok(decode(&mut r)?));
        let out = out.and_then(|t| {
            t.validate()?;
            Ok(t)
        });
        out.map_err(|reason| match reason {
            TracksCorruption::Container(source @ ContainerError::UnsupportedVersion { .. }) => {
                TracksFileError::Version { path: path.to_owned(), source }
            }
            reason => TracksFileError::Corrupt { path: path.to_owned(), reason },
        })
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

/// The body after the header: counts, timestamps, keyframes, tracks.
fn decode(r: &mut Reader) -> Result<Tracks, ContainerError> {
    let width = r.u32("width")?;
    let height = r.u32("height")?;
    let n_frames = r.u32("frame count")? as usize;
    let n_kf = r.u32("keyframe count")? as usize;
    let n_tracks = r.u32("track count")? as usize;
    r.ensure_items(n_frames, 8, "the timestamps")?;
    let timestamps = (0..n_frames).map(|_| r.f64("timestamp")).collect::<Result<Vec<_>, _>>()?;
    r.ensure_items(n_kf, 4, "the keyframes")?;
    let keyframes = (0..n_kf).map(|_| r.u32("keyframe")).collect::<Result<Vec<_>, _>>()?;
    r.ensure_items(n_tracks, 12, "the tracks")?;
    let mut tracks = Vec::with_capacity(n_tracks);
    for _ in 0..n_tracks {
        let id = r.u64("track id")?;
        let n_obs = r.count_u32(12, "observation count")?;
        let observations = (0..n_obs)
            .map(|_| Ok(Observation { frame: r.u32("frame")?, x: r.f32("x")?, y: r.f32("y")? }))
            .collect::<Result<Vec<_>, ContainerError>>()?;
        tracks.push(Track { id, observations });
    }
    r.finish("the last track")?;
    Ok(Tracks { width, height, timestamps, keyframes, tracks })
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
            Err(TracksFileError::Corrupt { reason, .. }) => reason.to_string(),
            Err(e @ TracksFileError::Version { .. }) => e.to_string(),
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
        let sum = markerless_container::fnv1a64(&body);
        body.extend_from_slice(&sum.to_le_bytes());
        assert!(reason(&body).contains("keyframe 5"));
        assert!(matches!(
            bad.to_bytes(),
            Err(TracksFileError::Invalid(TracksRuleError::KeyframeRange { keyframe: 5, frames: 3 }))
        ));
        let err = Tracks::load(Path::new("/nonexistent/tracks.bin")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/tracks.bin"));
    }
}

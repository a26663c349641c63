//! Mapping of an unordered photo set: feature tracks over the photos in, next-best-view
//! registration through the same mapper as video.

use std::time::Instant;

use markerless_geom::Camera;
use nalgebra::Vector2;

use super::order::RegistrationOrder;
use super::state::Map;
use super::{map_views, MapError, MapReport, MapperOptions};
use crate::scene::Scene;

/// Feature tracks over a set of photos, all taken with one camera.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PhotoTracks {
    /// Image names (file names), one per photo; a photo's index is its position here.
    pub names: Vec<String>,
    /// Per track, its `(photo index, pixel)` observations in increasing photo order, at most
    /// one per photo; pixels with `(0, 0)` at the centre of the top-left pixel.
    pub tracks: Vec<Vec<(u32, Vector2<f64>)>>,
    /// Per track, the colour of its point (RGB).
    pub colours: Vec<[u8; 3]>,
}

/// A rule that [`PhotoTracks`] break.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PhotoTracksError {
    /// Not one colour per track.
    #[error("{colours} colours for {tracks} tracks")]
    Colours {
        /// Colours given.
        colours: usize,
        /// Tracks given.
        tracks: usize,
    },
    /// A track observes a photo that does not exist.
    #[error("track {track} observes photo {photo} of {photos}")]
    PhotoRange {
        /// Track index.
        track: usize,
        /// Photo index observed.
        photo: u32,
        /// Photos named.
        photos: usize,
    },
    /// A track's observations are not in increasing photo order.
    #[error("track {track}: photos not increasing ({first} then {then})")]
    Order {
        /// Track index.
        track: usize,
        /// Earlier photo.
        first: u32,
        /// The one after it.
        then: u32,
    },
    /// A track has a NaN or infinite pixel.
    #[error("track {track}: non-finite pixel ({x}, {y})")]
    NonFinite {
        /// Track index.
        track: usize,
        /// Column, pixels.
        x: f64,
        /// Row, pixels.
        y: f64,
    },
}

impl PhotoTracks {
    /// Checks that indices are in range, observations strictly increase by photo, and each
    /// track has a colour.
    pub fn validate(&self) -> Result<(), PhotoTracksError> {
        if self.colours.len() != self.tracks.len() {
            return Err(PhotoTracksError::Colours { colours: self.colours.len(), tracks: self.tracks.len() });
        }
        let n = self.names.len();
        for (t, track) in self.tracks.iter().enumerate() {
            if let Some(&(v, _)) = track.iter().find(|(v, _)| *v as usize >= n) {
                return Err(PhotoTracksError::PhotoRange { track: t, photo: v, photos: n });
            }
            if let Some(w) = track.windows(2).find(|w| w[0].0 >= w[1].0) {
                return Err(PhotoTracksError::Order { track: t, first: w[0].0, then: w[1].0 });
            }
            if let Some((_, p)) = track.iter().find(|(_, p)| !(p.x.is_finite() && p.y.is_finite())) {
                return Err(PhotoTracksError::NonFinite { track: t, x: p.x, y: p.y });
            }
        }
        Ok(())
    }
}

/// Builds a model from `photos` seen by `camera`, registering them by the next-best-view rule
/// from the pair with the most shared tracks that passes the initial-pair checks. Scene frame
/// `i` is photo `i`, named as in `photos.names`.
pub fn map_photos(
    photos: &PhotoTracks,
    camera: &Camera,
    opts: &MapperOptions,
) -> Result<(Scene, MapReport), MapError> {
    let start = Instant::now();
    photos.validate().map_err(|e| MapError::InvalidTracks(e.to_string()))?;
    let views = photos.names.iter().enumerate().map(|(i, name)| (i as u32, name.clone())).collect();
    let map = Map::from_observations(camera, views, &photos.tracks, photos.colours.clone());
    map_views(map, RegistrationOrder::NextBestView, None, opts, start)
}

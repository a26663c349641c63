//! Typed errors of feature extraction and matching.

/// Why features could not be extracted or matched.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeatureError {
    /// A parameter is outside its valid range.
    #[error("parameter `{name}` = {value}: {requirement}")]
    BadParameter {
        /// Parameter name.
        name: &'static str,
        /// Value given.
        value: f64,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// The image holds a NaN or infinite intensity.
    #[error("image pixel ({x}, {y}) is {value}: intensities must be finite (0–255); fix the image source")]
    NonFinitePixel {
        /// Column.
        x: usize,
        /// Row.
        y: usize,
        /// Offending value.
        value: f32,
    },
    /// A descriptor buffer is not a whole number of descriptors.
    #[error("{which} descriptors hold {len} values, not a multiple of the descriptor length {dim}")]
    DescriptorLength {
        /// `"query"`, `"train"` or `"training"` (a codebook's).
        which: &'static str,
        /// Values supplied.
        len: usize,
        /// Values per descriptor.
        dim: usize,
    },
    /// k-means was asked for more clusters than there are descriptors.
    #[error(
        "{have} training descriptors for {clusters} clusters: use fewer clusters or more images/features"
    )]
    TooFewDescriptors {
        /// Descriptors available.
        have: usize,
        /// Clusters requested.
        clusters: usize,
    },
    /// One image's descriptor buffer is not a whole number of descriptors.
    #[error("image {image}: {len} descriptor values, not a multiple of the codebook's descriptor length {dim}; extract all images with one detector")]
    ImageDescriptorLength {
        /// Index of the image.
        image: usize,
        /// Values supplied.
        len: usize,
        /// Values per descriptor.
        dim: usize,
    },
    /// An image has no descriptors, so it has no global vector.
    #[error("image {image} has no descriptors: drop it from retrieval or lower the detector threshold")]
    NoDescriptors {
        /// Index of the image.
        image: usize,
    },
    /// A descriptor or global vector holds a NaN or infinite value.
    #[error("descriptor {index} of image {image:?} is not finite: check the feature extractor")]
    NonFiniteDescriptor {
        /// Index of the image (`None`: the pooled training set).
        image: Option<usize>,
        /// Index of the descriptor (of the value, for a global vector).
        index: usize,
    },
    /// Global vectors of different lengths cannot be compared.
    #[error("global vector of image {image} has {len} values but image 0 has {expected}: compute all with one codebook")]
    GlobalLength {
        /// Index of the image.
        image: usize,
        /// Its length.
        len: usize,
        /// Length of image 0's vector.
        expected: usize,
    },
    /// Paired keypoint lists of different lengths.
    #[error("{left} points in image 1 but {right} in image 2: correspondences must be paired")]
    LengthMismatch {
        /// Count in image 1.
        left: usize,
        /// Count in image 2.
        right: usize,
    },
    /// A pixel lies where its camera model cannot unproject it.
    #[error("point {index} of image {image} at ({x}, {y}) px cannot be unprojected by its camera model; drop it or check the camera file")]
    Unprojectable {
        /// 1 or 2.
        image: u8,
        /// Index of the correspondence.
        index: usize,
        /// Column, pixels.
        x: f64,
        /// Row, pixels.
        y: f64,
    },
    /// The geometry core rejected the input.
    #[error("geometric verification: {0}")]
    Geometry(#[from] markerless_geom::GeomError),
}

/// Checks that every intensity of `img` is finite.
pub(crate) fn check_finite(img: &markerless_image::GrayF32Image) -> Result<(), FeatureError> {
    let w = img.width().max(1);
    // Branch-free scan of blocks first (it vectorises); the position only on failure.
    if img.as_slice().chunks(256).all(|c| c.iter().fold(true, |ok, v| ok & v.is_finite())) {
        return Ok(());
    }
    match img.as_slice().iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(FeatureError::NonFinitePixel { x: i % w, y: i / w, value: img.as_slice()[i] }),
    }
}

/// Checks `value` against `ok`, naming the parameter on failure.
pub(crate) fn check_param(
    name: &'static str,
    value: f64,
    ok: bool,
    requirement: &'static str,
) -> Result<(), FeatureError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(FeatureError::BadParameter { name, value, requirement })
    }
}

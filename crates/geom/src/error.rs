//! Typed errors of the geometric estimators.

/// Why a geometric estimate could not be computed from the given input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeomError {
    /// Fewer correspondences than the method needs.
    #[error("{method} needs at least {needed} correspondences, got {got}")]
    TooFewPoints {
        /// Method name.
        method: &'static str,
        /// Minimum count.
        needed: usize,
        /// Supplied count.
        got: usize,
    },
    /// Paired inputs of different lengths.
    #[error("{method}: paired inputs differ in length ({left} vs {right})")]
    LengthMismatch {
        /// Method name.
        method: &'static str,
        /// Length of the first input.
        left: usize,
        /// Length of the second input.
        right: usize,
    },
    /// An input value is NaN or infinite.
    #[error("{method}: input {index} is NaN or infinite")]
    NonFinite {
        /// Method name.
        method: &'static str,
        /// Index of the offending element.
        index: usize,
    },
    /// The configuration does not determine the model (collinear, coincident, coplanar
    /// where forbidden, parallel rays, zero-length quaternion, ...).
    #[error("{method}: degenerate input: {reason}")]
    Degenerate {
        /// Method name.
        method: &'static str,
        /// What is degenerate.
        reason: &'static str,
    },
    /// The two cameras share their centre, so depth is unobservable.
    #[error("{method}: zero baseline between the cameras")]
    ZeroBaseline {
        /// Method name.
        method: &'static str,
    },
    /// A triangulated point lies at infinity (parallel rays) or behind a camera.
    #[error("{method}: point at infinity or behind a camera")]
    PointAtInfinity {
        /// Method name.
        method: &'static str,
    },
    /// An invalid parameter (threshold, probability, iteration count...).
    #[error("{method}: invalid parameter `{name}`: {requirement}")]
    InvalidParameter {
        /// Method name.
        method: &'static str,
        /// Parameter name.
        name: &'static str,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// No model satisfied the constraints (e.g. RANSAC found no consensus).
    #[error("{method}: no valid solution")]
    NoSolution {
        /// Method name.
        method: &'static str,
    },
}

/// Fails with [`GeomError::NonFinite`] when any vector holds NaN or infinity.
pub(crate) fn check_finite<'a, const D: usize>(
    method: &'static str,
    points: impl IntoIterator<Item = &'a nalgebra::SVector<f64, D>>,
) -> Result<(), GeomError> {
    for (index, p) in points.into_iter().enumerate() {
        if !p.iter().all(|v| v.is_finite()) {
            return Err(GeomError::NonFinite { method, index });
        }
    }
    Ok(())
}

/// Fails unless the two paired inputs have equal length of at least `needed`.
pub(crate) fn check_pairs(
    method: &'static str,
    left: usize,
    right: usize,
    needed: usize,
) -> Result<(), GeomError> {
    if left != right {
        return Err(GeomError::LengthMismatch { method, left, right });
    }
    if left < needed {
        return Err(GeomError::TooFewPoints { method, needed, got: left });
    }
    Ok(())
}

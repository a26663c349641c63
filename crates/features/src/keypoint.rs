//! The keypoint type shared by the detectors.

/// A detected feature in input-image pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Keypoint {
    /// Column of the centre, pixels (0 = centre of the left column).
    pub x: f32,
    /// Row of the centre, pixels (0 = centre of the top row).
    pub y: f32,
    /// Diameter of the meaningful neighbourhood, pixels (OpenCV's `KeyPoint::size`).
    pub size: f32,
    /// Orientation, radians in `[0, 2π)` from +x towards +y.
    pub angle: f32,
    /// Detector response (DoG contrast for SIFT in 0–1 intensity units, Harris score for ORB).
    pub response: f32,
    /// Pyramid level: SIFT octave (−1 for the upsampled one) or ORB level.
    pub octave: i32,
}

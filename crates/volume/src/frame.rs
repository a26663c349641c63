//! A gravity-aligned frame: horizontal axes `e1`, `e2` and `up`, all unit and orthogonal.

use nalgebra::{Point3, Vector3};

/// World ↔ (a, b, h) coordinates: `a`, `b` horizontal metres, `h` height along `up` (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GravityFrame {
    /// First horizontal axis (world).
    pub e1: Vector3<f64>,
    /// Second horizontal axis (world), `up × e1`.
    pub e2: Vector3<f64>,
    /// Unit vector opposite to gravity (world).
    pub up: Vector3<f64>,
}

impl GravityFrame {
    /// The frame for a unit `up`; `e1` is world x projected on the horizontal (or world y when
    /// up is near x), so for up = +z it is the identity.
    pub fn new(up: Vector3<f64>) -> Self {
        let up = up.normalize();
        let seed = if up.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        let e1 = (seed - up * up.dot(&seed)).normalize();
        let e2 = up.cross(&e1);
        Self { e1, e2, up }
    }

    /// Local `[a, b, h]` (m) of a world point.
    pub fn to_local(&self, p: &Vector3<f64>) -> [f64; 3] {
        [p.dot(&self.e1), p.dot(&self.e2), p.dot(&self.up)]
    }

    /// World point of local `(a, b, h)` (m).
    pub fn to_world(&self, a: f64, b: f64, h: f64) -> Point3<f64> {
        Point3::from(self.e1 * a + self.e2 * b + self.up * h)
    }
}

//! Second-order forward-mode differentiation: values carried with exact first and second time
//! derivatives, so trajectories built from them give exact velocities, accelerations and rates.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// A value `v(t)` with its derivatives `d = v'(t)` and `dd = v''(t)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jet {
    /// Value.
    pub v: f64,
    /// First derivative with respect to time.
    pub d: f64,
    /// Second derivative with respect to time.
    pub dd: f64,
}

impl Jet {
    /// A constant (zero derivatives).
    pub const fn constant(v: f64) -> Self {
        Self { v, d: 0.0, dd: 0.0 }
    }

    /// The time variable itself at `t` (derivative 1).
    pub const fn time(t: f64) -> Self {
        Self { v: t, d: 1.0, dd: 0.0 }
    }

    /// sin of the jet.
    pub fn sin(self) -> Self {
        let (s, c) = self.v.sin_cos();
        Self { v: s, d: c * self.d, dd: -s * self.d * self.d + c * self.dd }
    }

    /// cos of the jet.
    pub fn cos(self) -> Self {
        let (s, c) = self.v.sin_cos();
        Self { v: c, d: -s * self.d, dd: -c * self.d * self.d - s * self.dd }
    }

    /// Square root (of a positive jet).
    pub fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        let d = self.d / (2.0 * s);
        Self { v: s, d, dd: (self.dd - 2.0 * d * d) / (2.0 * s) }
    }

    /// Four-quadrant arctangent of `self / x` (radians).
    pub fn atan2(self, x: Self) -> Self {
        let y = self;
        let den = x.v * x.v + y.v * y.v;
        let num = x.v * y.d - y.v * x.d;
        let num_d = x.v * y.dd - y.v * x.dd;
        let den_d = 2.0 * (x.v * x.d + y.v * y.d);
        Self { v: y.v.atan2(x.v), d: num / den, dd: (num_d * den - num * den_d) / (den * den) }
    }
}

impl Add for Jet {
    type Output = Jet;
    fn add(self, o: Jet) -> Jet {
        Jet { v: self.v + o.v, d: self.d + o.d, dd: self.dd + o.dd }
    }
}

impl Sub for Jet {
    type Output = Jet;
    fn sub(self, o: Jet) -> Jet {
        Jet { v: self.v - o.v, d: self.d - o.d, dd: self.dd - o.dd }
    }
}

impl Neg for Jet {
    type Output = Jet;
    fn neg(self) -> Jet {
        Jet { v: -self.v, d: -self.d, dd: -self.dd }
    }
}

impl Mul for Jet {
    type Output = Jet;
    fn mul(self, o: Jet) -> Jet {
        Jet {
            v: self.v * o.v,
            d: self.d * o.v + self.v * o.d,
            dd: self.dd * o.v + 2.0 * self.d * o.d + self.v * o.dd,
        }
    }
}

impl Div for Jet {
    type Output = Jet;
    fn div(self, o: Jet) -> Jet {
        let q = self.v / o.v;
        let qd = (self.d - q * o.d) / o.v;
        Jet { v: q, d: qd, dd: (self.dd - 2.0 * qd * o.d - q * o.dd) / o.v }
    }
}

impl Add<f64> for Jet {
    type Output = Jet;
    fn add(self, c: f64) -> Jet {
        Jet { v: self.v + c, ..self }
    }
}

impl Mul<f64> for Jet {
    type Output = Jet;
    fn mul(self, c: f64) -> Jet {
        Jet { v: self.v * c, d: self.d * c, dd: self.dd * c }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Compares a jet-valued function's derivatives with central finite differences.
    fn check(f: impl Fn(Jet) -> Jet, t: f64) {
        let h = 1e-4;
        let (a, b, c) = (f(Jet::time(t - h)).v, f(Jet::time(t)), f(Jet::time(t + h)).v);
        let d = (c - a) / (2.0 * h);
        let dd = (c - 2.0 * b.v + a) / (h * h);
        assert!((b.d - d).abs() < 1e-6 * (1.0 + d.abs()), "d {} vs {d}", b.d);
        assert!((b.dd - dd).abs() < 1e-4 * (1.0 + dd.abs()), "dd {} vs {dd}", b.dd);
    }

    #[test]
    fn derivatives_match_finite_differences() {
        for t in [-1.3, 0.2, 0.9, 2.5] {
            check(|x| (x * 2.0).sin() * x.cos() + x * x * 0.5, t);
            check(|x| (x * x + 1.5).sqrt() / (x.cos() + 3.0), t);
            check(|x| (x * 1.7).sin().atan2(x.cos() * 2.0 + 0.3), t);
            check(|x| -(x - Jet::constant(4.0)) * x.sin(), t);
        }
    }
}

//! The camera path: a person walking once around the pile holding a phone.
//!
//! Everything is an analytic function of time built from [`Jet`]s, so velocity, acceleration and
//! angular rate are exact. Time `t` is video time (s, 0 at the first frame); the path is defined
//! for all `t` (standing still before the walk starts and after it ends).

use std::f64::consts::{PI, TAU};

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::jet::Jet;

/// A sum of sines `Σ aₖ sin(2π fₖ t + φₖ)`.
#[derive(Debug, Clone, PartialEq)]
struct Sines(Vec<[f64; 3]>);

impl Sines {
    /// Random phases for the given (amplitude, frequency Hz) terms, frequencies jittered ±20 %.
    fn random(rng: &mut ChaCha8Rng, terms: &[(f64, f64)]) -> Self {
        Self(terms.iter().map(|&(a, f)| [a, f * rng.gen_range(0.8..1.2), rng.gen_range(0.0..TAU)]).collect())
    }

    fn at(&self, t: Jet) -> Jet {
        self.0.iter().fold(Jet::constant(0.0), |acc, &[a, f, p]| acc + (t * (TAU * f) + p).sin() * a)
    }
}

/// Walking speed profile: still, raised-cosine ramp up, constant, ramp down, still.
#[derive(Debug, Clone, PartialEq)]
struct Profile {
    /// Walk start and end (s).
    t0: f64,
    t1: f64,
    /// Ramp duration (s).
    ramp: f64,
}

impl Profile {
    /// Relative speed in [0, 1].
    fn speed(&self, t: Jet) -> Jet {
        let ramp = |u: Jet| (Jet::constant(1.0) - (u * (PI / self.ramp)).cos()) * 0.5;
        if t.v <= self.t0 || t.v >= self.t1 {
            Jet::constant(0.0)
        } else if t.v < self.t0 + self.ramp {
            ramp(t + -self.t0)
        } else if t.v > self.t1 - self.ramp {
            ramp(-(t + -self.t1))
        } else {
            Jet::constant(1.0)
        }
    }

    /// Distance travelled in speed-seconds: the integral of [`Profile::speed`] from −∞ to `t`.
    fn progress(&self, t: Jet) -> Jet {
        let ramped = |u: Jet| (u - (u * (PI / self.ramp)).sin() * (self.ramp / PI)) * 0.5;
        let total = self.total();
        if t.v <= self.t0 {
            Jet::constant(0.0)
        } else if t.v >= self.t1 {
            Jet::constant(total)
        } else if t.v < self.t0 + self.ramp {
            ramped(t + -self.t0)
        } else if t.v > self.t1 - self.ramp {
            -ramped(-(t + -self.t1)) + total
        } else {
            t + (self.ramp / 2.0 - self.t0 - self.ramp)
        }
    }

    fn total(&self) -> f64 {
        self.t1 - self.t0 - self.ramp
    }
}

/// Pose and exact motion of the camera at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraState {
    /// Camera pose: x_cam = R·X + t.
    pub cam_from_world: Isometry3<f64>,
    /// Camera centre velocity, world frame (m/s).
    pub velocity: Vector3<f64>,
    /// Camera centre acceleration, world frame (m/s²).
    pub acceleration: Vector3<f64>,
    /// Angular velocity of the camera in its own frame (rad/s).
    pub angular_velocity: Vector3<f64>,
}

/// A walk once around a pile.
#[derive(Debug, Clone, PartialEq)]
pub struct Walk {
    centre: [f64; 2],
    target_height: f64,
    radius: f64,
    eye_height: f64,
    start_angle: f64,
    /// Total angle walked (rad, signed: + is counter-clockwise seen from above).
    sweep: f64,
    profile: Profile,
    /// Path radius variation: relative amplitudes and phases of the 1st and 2nd harmonic in angle.
    wobble: [[f64; 2]; 2],
    step_frequency: f64,
    jitter_pos: [Sines; 3],
    jitter_angle: [Sines; 3],
}

type JetMatrix = [[Jet; 3]; 3];

fn matmul(a: &JetMatrix, b: &JetMatrix) -> JetMatrix {
    std::array::from_fn(|i| {
        std::array::from_fn(|j| (0..3).fold(Jet::constant(0.0), |acc, k| acc + a[i][k] * b[k][j]))
    })
}

/// Rotation about world z by `a`.
fn rot_z(a: Jet) -> JetMatrix {
    let (s, c, z, o) = (a.sin(), a.cos(), Jet::constant(0.0), Jet::constant(1.0));
    [[c, -s, z], [s, c, z], [z, z, o]]
}

/// Rotation about y by `a`.
fn rot_y(a: Jet) -> JetMatrix {
    let (s, c, z, o) = (a.sin(), a.cos(), Jet::constant(0.0), Jet::constant(1.0));
    [[c, z, s], [z, o, z], [-s, z, c]]
}

impl Walk {
    /// A random walk around a pile centred at `centre` with footprint radius `pile_radius` and
    /// height `pile_height` (m), over a clip of `seconds`.
    pub fn random(
        rng: &mut ChaCha8Rng,
        centre: [f64; 2],
        pile_radius: f64,
        pile_height: f64,
        seconds: f64,
    ) -> Self {
        let still = (0.15 * seconds).min(1.0);
        let t1 = seconds - (0.1 * seconds).min(0.5);
        let ramp = (0.25 * (t1 - still)).min(1.5);
        let direction = if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
        Self {
            centre,
            target_height: 0.35 * pile_height,
            radius: rng.gen_range(2.0..3.0) * pile_radius,
            eye_height: rng.gen_range(1.5..1.7),
            start_angle: rng.gen_range(0.0..TAU),
            sweep: direction * TAU * rng.gen_range(0.95..1.0),
            profile: Profile { t0: still, t1, ramp },
            wobble: [
                [rng.gen_range(0.0..0.06), rng.gen_range(0.0..TAU)],
                [rng.gen_range(0.0..0.03), rng.gen_range(0.0..TAU)],
            ],
            step_frequency: rng.gen_range(1.6..2.0),
            jitter_pos: std::array::from_fn(|_| {
                Sines::random(rng, &[(0.008, 0.3), (0.004, 0.9), (0.0015, 2.3)])
            }),
            jitter_angle: std::array::from_fn(|_| {
                Sines::random(
                    rng,
                    &[(0.6f64.to_radians(), 0.25), (0.3f64.to_radians(), 0.8), (0.12f64.to_radians(), 2.6)],
                )
            }),
        }
    }

    /// Mean distance of the path from the pile centre (m).
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Camera centre (world, m) as jets at time `t`.
    fn centre_at(&self, t: Jet) -> [Jet; 3] {
        let s = self.profile.speed(t);
        let theta = self.profile.progress(t) * (self.sweep / self.profile.total()) + self.start_angle;
        let w = self.wobble;
        let rho =
            ((theta + w[0][1]).sin() * w[0][0] + (theta * 2.0 + w[1][1]).sin() * w[1][0] + 1.0) * self.radius;
        // Walking: vertical bob at the step frequency, sideways sway at half of it.
        let step = t * (TAU * self.step_frequency);
        let bob = s * step.sin() * 0.012;
        let sway = s * (step * 0.5).sin() * 0.01;
        let j = &self.jitter_pos;
        [
            rho * theta.cos() + theta.cos() * sway + j[0].at(t) + self.centre[0],
            rho * theta.sin() + theta.sin() * sway + j[1].at(t) + self.centre[1],
            bob + j[2].at(t) + self.eye_height,
        ]
    }

    /// The camera's pose and exact motion at video time `t` (s).
    pub fn state(&self, t: f64) -> CameraState {
        let tj = Jet::time(t);
        let c = self.centre_at(tj);
        // Aim at the pile centre: yaw and downward pitch, plus hand jitter and roll.
        let j = &self.jitter_angle;
        let (dx, dy) = (c[0] * -1.0 + self.centre[0], c[1] * -1.0 + self.centre[1]);
        let dz = c[2] * -1.0 + self.target_height;
        let yaw = dy.atan2(dx) + j[0].at(tj);
        let pitch = (-dz).atan2((dx * dx + dy * dy).sqrt()) + j[1].at(tj);
        let roll = j[2].at(tj);
        // World-from-camera: camera looking along world +x has axes right = −y, down = −z.
        let (z, o) = (Jet::constant(0.0), Jet::constant(1.0));
        let base = [[z, z, o], [-o, z, z], [z, -o, z]];
        let r = matmul(&matmul(&matmul(&rot_z(yaw), &rot_y(pitch)), &base), &rot_z(roll));
        let value = Matrix3::from_fn(|i, k| r[i][k].v);
        let rate = Matrix3::from_fn(|i, k| r[i][k].d);
        // Body rate: [ω]× = Rᵀ Ṙ (exactly skew; average the pairs against rounding).
        let m = value.transpose() * rate;
        let omega = Vector3::new(m[(2, 1)] - m[(1, 2)], m[(0, 2)] - m[(2, 0)], m[(1, 0)] - m[(0, 1)]) * 0.5;
        let world_from_cam = Rotation3::from_matrix_unchecked(value);
        let cam_from_world_rot = UnitQuaternion::from_rotation_matrix(&world_from_cam.inverse());
        let centre = Vector3::new(c[0].v, c[1].v, c[2].v);
        CameraState {
            cam_from_world: Isometry3::from_parts(
                Translation3::from(-(cam_from_world_rot * centre)),
                cam_from_world_rot,
            ),
            velocity: Vector3::new(c[0].d, c[1].d, c[2].d),
            acceleration: Vector3::new(c[0].dd, c[1].dd, c[2].dd),
            angular_velocity: omega,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn walk() -> Walk {
        Walk::random(&mut ChaCha8Rng::seed_from_u64(7), [0.3, -0.2], 3.0, 1.5, 20.0)
    }

    #[test]
    fn rates_match_finite_differences_of_the_pose() {
        let w = walk();
        for t in [0.5, 1.3, 2.2, 7.0, 19.2] {
            let h = 1e-4;
            let (a, s, b) = (w.state(t - h), w.state(t), w.state(t + h));
            let centre = |s: &CameraState| s.cam_from_world.inverse().translation.vector;
            let v = (centre(&b) - centre(&a)) / (2.0 * h);
            let acc = (centre(&b) - 2.0 * centre(&s) + centre(&a)) / (h * h);
            assert!((v - s.velocity).norm() < 1e-6, "t={t}: v {v} vs {}", s.velocity);
            assert!((acc - s.acceleration).norm() < 1e-3, "t={t}: a {acc} vs {}", s.acceleration);
            // R_wc(t+h) ≈ R_wc(t) exp(h ω): the body rate in the camera frame.
            let rel = a.cam_from_world.rotation * b.cam_from_world.rotation.inverse();
            let omega = rel.scaled_axis() / (2.0 * h);
            assert!((omega - s.angular_velocity).norm() < 1e-6, "t={t}: ω {omega} vs {}", s.angular_velocity);
        }
    }

    #[test]
    fn walk_circles_the_pile_looking_at_it_and_ends_near_the_start() {
        let w = walk();
        let (start, end) = (w.state(0.0), w.state(20.0));
        let pos = |s: &CameraState| s.cam_from_world.inverse().translation.vector;
        assert!((pos(&start) - pos(&end)).norm() < 0.35 * w.radius() + 0.1);
        // Standing still for the first second: only hand jitter moves the camera.
        assert!(start.velocity.norm() < 0.1 && w.state(0.8).velocity.norm() < 0.1);
        let mut swept = 0.0;
        let mut last = f64::NAN;
        for k in 0..=200 {
            let s = w.state(k as f64 * 0.1);
            let p = pos(&s);
            let (dx, dy) = (p.x - 0.3, p.y + 0.2);
            assert!((1.5..1.75).contains(&p.z), "eye height {}", p.z);
            let r = dx.hypot(dy);
            assert!((r / w.radius() - 1.0).abs() < 0.1, "radius {r}");
            // The pile centre projects near the image centre.
            let c = s.cam_from_world * nalgebra::Point3::new(0.3, -0.2, 0.35 * 1.5);
            assert!(c.z > 0.0 && (c.x / c.z).abs() < 0.05 && (c.y / c.z).abs() < 0.05, "aim {c}");
            let a = dy.atan2(dx);
            if last.is_finite() {
                swept += (a - last + PI).rem_euclid(TAU) - PI;
            }
            last = a;
        }
        assert!((swept.abs() / TAU - 0.975).abs() < 0.03, "swept {swept}");
    }
}

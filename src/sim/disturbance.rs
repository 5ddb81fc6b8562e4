//! A robot that is not its model (DESIGN §11): the per-episode draw of its true parameters
//! ([`DrawnDisturbance`]) and what it believes of its pose ([`PoseEstimator`]).
//!
//! **The draw.** Each range of `[disturbance]` is drawn uniformly once per episode from
//! ChaCha8 stream [`DISTURBANCE_STREAM`] of the episode seed, in a fixed order (payload,
//! rolling friction, torque constant, resistance, battery resistance, wheel slip, then the
//! initial position error, two normals). A pinned range takes its value without a draw, so a
//! world without `[disturbance]` simulates the nominal robot bit for bit.
//!
//! **The estimate.** The tracker, the safety layer and the replanner see q̂, not q: q̂ is
//! dead-reckoned with the wheel odometry's velocity (the true velocity: the encoders measure
//! it well) and, with `[disturbance.localisation]`, corrected at each fix z = q + n,
//! n ~ N(0, σ²I), by q̂ ← q̂ + L·(z − q̂) with L = [`FIX_GAIN`]. Between fixes the error is held, so its
//! steady-state standard deviation per axis is σ·√(L/(2 − L)) (0.42·σ for L = 0.3). Each fix
//! also carries a heading error θ ~ N(0, σ_θ²), held until the next: the drive applies the
//! commanded force rotated by θ. The robot starts at q_0 + e_0 (e_0 ~ N(0, σ_0²I) per axis)
//! believing it is at q_0.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::motor::DcDrive;
use crate::geometry::Vec2;
use crate::world::{Disturbance, Localisation, Range};

/// ChaCha8 stream of the disturbance draw.
pub const DISTURBANCE_STREAM: u64 = (1 << 48) - 2;

/// ChaCha8 stream of the localisation noise.
pub const LOCALISATION_STREAM: u64 = (1 << 48) - 1;

/// Gain L of the position correction at a fix.
pub const FIX_GAIN: f64 = 0.3;

/// The robot of one episode, as drawn.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DrawnDisturbance {
    /// Payload (kg).
    pub payload_kg: f64,
    /// Factor on the Coulomb friction.
    pub rolling_friction_scale: f64,
    /// Factor on k_t.
    pub torque_constant_scale: f64,
    /// Factor on R.
    pub resistance_scale: f64,
    /// Battery internal resistance (Ω).
    pub battery_resistance_ohm: f64,
    /// Share of traction lost to slip.
    pub wheel_slip: f64,
    /// Initial position error (m).
    pub initial_error_m: [f64; 2],
}

impl DrawnDisturbance {
    /// The draw of `d` for episode `seed`.
    pub fn draw(d: &Disturbance, seed: u64) -> DrawnDisturbance {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(DISTURBANCE_STREAM);
        let mut pick = |r: Range| {
            if r.is_pinned() {
                r.lo
            } else {
                r.at(rng.random::<f64>())
            }
        };
        let payload_kg = pick(d.payload_kg);
        let rolling_friction_scale = pick(d.rolling_friction_scale);
        let torque_constant_scale = pick(d.torque_constant_scale);
        let resistance_scale = pick(d.resistance_scale);
        let battery_resistance_ohm = pick(d.battery_resistance_ohm);
        let wheel_slip = pick(d.wheel_slip);
        let s = d.initial_position_sigma_m;
        let initial_error_m = if s > 0.0 {
            let a: f64 = StandardNormal.sample(&mut rng);
            let b: f64 = StandardNormal.sample(&mut rng);
            [s * a, s * b]
        } else {
            [0.0, 0.0]
        };
        DrawnDisturbance {
            payload_kg,
            rolling_friction_scale,
            torque_constant_scale,
            resistance_scale,
            battery_resistance_ohm,
            wheel_slip,
            initial_error_m,
        }
    }

    /// The true drive: `nominal` with k_t, R, the Coulomb friction and the battery drawn.
    /// The nominal draw returns `nominal` unchanged.
    pub fn apply(&self, nominal: &DcDrive) -> DcDrive {
        DcDrive {
            torque_constant: nominal.torque_constant * self.torque_constant_scale,
            resistance_ohm: nominal.resistance_ohm * self.resistance_scale,
            coulomb_friction_n: nominal.coulomb_friction_n * self.rolling_friction_scale,
            battery_resistance_ohm: self.battery_resistance_ohm,
            ..*nominal
        }
    }

    /// The initial position error (m).
    pub fn initial_error(&self) -> Vec2 {
        Vec2::new(self.initial_error_m[0], self.initial_error_m[1])
    }
}

/// What the robot believes of its pose (module docs). With odometry the true velocity, the
/// estimate's error e = q̂ − q is constant between fixes, so the estimator holds e: a fix
/// sets e ← (1 − L)·e + L·n.
#[derive(Debug, Clone)]
pub struct PoseEstimator {
    loc: Option<(Localisation, ChaCha8Rng)>,
    /// q̂ − q (m).
    error: Vec2,
    /// Heading error of the last fix (rad).
    heading_error_rad: f64,
    next_fix_s: f64,
}

impl PoseEstimator {
    /// An estimator whose error starts at `error` (minus the initial position error), with
    /// `loc`'s fixes drawn from `seed`.
    pub fn new(loc: Option<Localisation>, error: Vec2, seed: u64) -> PoseEstimator {
        PoseEstimator {
            loc: loc.map(|l| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(LOCALISATION_STREAM);
                (l, rng)
            }),
            error,
            heading_error_rad: 0.0,
            next_fix_s: 0.0,
        }
    }

    /// The estimate at `t_s` of a robot truly at `q`, after a fix when one is due.
    pub fn observe(&mut self, t_s: f64, q: Vec2) -> Vec2 {
        if let Some((l, rng)) = self.loc.as_mut() {
            if t_s >= self.next_fix_s - 1e-12 {
                let nx: f64 = StandardNormal.sample(rng);
                let ny: f64 = StandardNormal.sample(rng);
                let nh: f64 = StandardNormal.sample(rng);
                let n = Vec2::new(nx, ny) * l.position_sigma_m;
                self.error = self.error * (1.0 - FIX_GAIN) + n * FIX_GAIN;
                self.heading_error_rad = nh * l.heading_sigma_rad;
                self.next_fix_s += 1.0 / l.rate_hz;
            }
        }
        if self.error == Vec2::zeros() {
            q
        } else {
            q + self.error
        }
    }

    /// The error of the estimate now (m).
    pub fn error(&self) -> Vec2 {
        self.error
    }

    /// The force the drive applies for a commanded `f`: rotated by the heading error.
    pub fn rotate(&self, f: Vec2) -> Vec2 {
        if self.heading_error_rad == 0.0 {
            return f;
        }
        let (s, c) = self.heading_error_rad.sin_cos();
        Vec2::new(c * f.x - s * f.y, s * f.x + c * f.y)
    }
}

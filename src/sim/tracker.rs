//! Trajectory tracking: a controller that turns the reference ([`crate::trajectory::Reference`])
//! and the robot's simulated state into a traction force.

use crate::geometry::Vec2;

/// Gains of the tracking controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerGains {
    /// Natural frequency ω_n of the closed position loop (rad/s).
    pub natural_frequency_rad_s: f64,
    /// Damping ratio ζ.
    pub damping_ratio: f64,
}

impl Default for TrackerGains {
    /// ω_n = 8 rad/s, ζ = 1 (critically damped), well below the physics rate.
    fn default() -> Self {
        TrackerGains {
            natural_frequency_rad_s: 8.0,
            damping_ratio: 1.0,
        }
    }
}

/// Feed-forward plus PD tracking: F = F_ff + m·(ω_n²·e + 2ζω_n·ė), where e = q_ref − q,
/// ė = v_ref − v, and F_ff = (f_c + b‖v_ref‖)·v_ref/‖v_ref‖ is the drive force that holds the
/// reference speed against friction. The controller sees only the simulated state (q, v).
#[derive(Debug, Clone, Copy)]
pub struct Tracker {
    mass_kg: f64,
    kp: f64,
    kd: f64,
    coulomb_n: f64,
    viscous_nspm: f64,
}

impl Tracker {
    /// A tracker for a robot of mass `mass_kg` with drive friction f_c and b.
    pub fn new(gains: TrackerGains, mass_kg: f64, coulomb_n: f64, viscous_nspm: f64) -> Tracker {
        let w = gains.natural_frequency_rad_s;
        Tracker {
            mass_kg,
            kp: mass_kg * w * w,
            kd: 2.0 * gains.damping_ratio * w * mass_kg,
            coulomb_n,
            viscous_nspm,
        }
    }

    /// [`Tracker::force`] plus the feed-forward m·a_ref of the reference's acceleration.
    pub fn force_with_acceleration(
        &self,
        q_ref: Vec2,
        v_ref: Vec2,
        a_ref: Vec2,
        q: Vec2,
        v: Vec2,
    ) -> Vec2 {
        self.force(q_ref, v_ref, q, v) + a_ref * self.mass_kg
    }

    /// The commanded traction force (N) for reference (q_ref, v_ref) and state (q, v).
    pub fn force(&self, q_ref: Vec2, v_ref: Vec2, q: Vec2, v: Vec2) -> Vec2 {
        let speed = v_ref.norm();
        let ff = if speed > 1e-9 {
            v_ref * ((self.coulomb_n + self.viscous_nspm * speed) / speed)
        } else {
            Vec2::zeros()
        };
        ff + (q_ref - q) * self.kp + (v_ref - v) * self.kd
    }
}

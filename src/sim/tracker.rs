//! Trajectory tracking: the plan as a time-parametrised reference, and a controller that turns
//! the reference and the robot's simulated state into a traction force.

use crate::geometry::Vec2;

/// The plan as a reference trajectory: waypoint q_k at time k·slot_s, straight lines at
/// constant speed in between (the path the energy model of eq. en_mot charges for), and the
/// last waypoint held afterwards.
#[derive(Debug, Clone)]
pub struct Reference {
    waypoints: Vec<Vec2>,
    slot_s: f64,
}

impl Reference {
    /// A reference through `waypoints` (at least one) with slots of `slot_s` (> 0).
    pub fn new(waypoints: &[Vec2], slot_s: f64) -> Reference {
        Reference {
            waypoints: waypoints.to_vec(),
            slot_s,
        }
    }

    /// Number of slots K (waypoints − 1).
    pub fn slots(&self) -> usize {
        self.waypoints.len().saturating_sub(1)
    }

    /// Duration K·slot_s (s).
    pub fn duration_s(&self) -> f64 {
        self.slots() as f64 * self.slot_s
    }

    /// The waypoints.
    pub fn waypoints(&self) -> &[Vec2] {
        &self.waypoints
    }

    /// Slot length (s).
    pub fn slot_s(&self) -> f64 {
        self.slot_s
    }

    /// Reference position and velocity at time `t_s`: linear interpolation between the
    /// waypoints of the slot containing `t_s` (the last slot includes its end).
    pub fn at(&self, t_s: f64) -> (Vec2, Vec2) {
        let k_max = self.slots();
        if k_max == 0 || t_s <= 0.0 {
            let v = if k_max == 0 {
                Vec2::zeros()
            } else {
                (self.waypoints[1] - self.waypoints[0]) / self.slot_s
            };
            return (self.waypoints[0], if t_s < 0.0 { Vec2::zeros() } else { v });
        }
        let s = t_s / self.slot_s;
        if s >= k_max as f64 {
            let last = self.waypoints[k_max];
            return (last, Vec2::zeros());
        }
        let k = (s.floor() as usize).min(k_max - 1);
        let u = s - k as f64;
        let (a, b) = (self.waypoints[k], self.waypoints[k + 1]);
        (a + (b - a) * u, (b - a) / self.slot_s)
    }
}

/// Gains of the tracking controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerGains {
    /// Natural frequency ω_n of the closed position loop (rad/s).
    pub natural_frequency_rad_s: f64,
    /// Damping ratio ζ.
    pub damping_ratio: f64,
}

impl Default for TrackerGains {
    /// ω_n = 8 rad/s, ζ = 1: a velocity step of 3 m/s costs about 0.14 m of peak error, and
    /// the loop stays well below the 200 Hz physics rate.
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
            kp: mass_kg * w * w,
            kd: 2.0 * gains.damping_ratio * w * mass_kg,
            coulomb_n,
            viscous_nspm,
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_interpolates_and_holds() {
        let r = Reference::new(&[Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.0)], 1.0);
        let (p, v) = r.at(0.25);
        assert!((p - Vec2::new(0.5, 0.0)).norm() < 1e-12);
        assert!((v - Vec2::new(2.0, 0.0)).norm() < 1e-12);
        let (p, v) = r.at(5.0);
        assert!((p - Vec2::new(2.0, 0.0)).norm() < 1e-12 && v.norm() == 0.0);
    }
}

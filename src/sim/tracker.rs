//! Trajectory tracking: the plan as a time-parametrised reference, and a controller that turns
//! the reference and the robot's simulated state into a traction force.

use crate::geometry::Vec2;

/// The plan as a reference trajectory, in one of two forms.
///
/// - **Linear** ([`Reference::new`]): waypoint q_k at time k·slot_s, straight lines at
///   constant speed in between (the path the energy model of eq. en_mot charges for), and the
///   last waypoint held afterwards. Its velocity jumps at every slot boundary, which no motor
///   can follow: the tracker pays for each jump in copper loss (issue 11 §3).
/// - **Blended** ([`Reference::blended`]): the same lines, with the velocity ramped linearly
///   over a window of `blend_s` centred on each interior slot boundary (a parabolic blend, as
///   in industrial trajectory generation), from the robot's velocity at the start, and down to
///   rest at the end. The velocity is continuous and the acceleration bounded
///   (|Δv|/blend_s). A symmetric blend leaves the lines' positions outside its window
///   untouched, so the reference is at q_k's line a window's half-width after each boundary;
///   at the boundary itself it cuts the corner by |Δv|·blend_s/8. The first and last segments
///   are driven at u = (d − v₀·τ)/(Δt − τ) and d/(Δt − τ) (τ = blend_s/2) so that the ramps
///   still reach q_1 and q_K on time.
#[derive(Debug, Clone)]
pub struct Reference {
    waypoints: Vec<Vec2>,
    slot_s: f64,
    /// The blended form's knots (t, velocity, position): velocity linear between knots.
    knots: Option<Vec<(f64, Vec2, Vec2)>>,
}

impl Reference {
    /// A reference through `waypoints` (at least one) with slots of `slot_s` (> 0).
    pub fn new(waypoints: &[Vec2], slot_s: f64) -> Reference {
        Reference {
            waypoints: waypoints.to_vec(),
            slot_s,
            knots: None,
        }
    }

    /// The blended reference through `waypoints` = q_j..q_K (at least two) at times
    /// t0_s + i·slot_s, starting at q_j with velocity `v0` and ending at rest at q_K, with
    /// blends of `blend_s` (0 < blend_s ≤ slot_s/2). The full waypoint list (for
    /// [`Reference::waypoints`] and the slot count) is `all`, of which `waypoints` is the tail.
    pub fn blended(all: &[Vec2], first: usize, v0: Vec2, slot_s: f64, blend_s: f64) -> Reference {
        debug_assert!(
            blend_s > 0.0 && blend_s <= 0.5 * slot_s && first + 1 < all.len(),
            "blend_s = {blend_s} must be in (0, slot_s/2] (validated as sim.blend_s)"
        );
        let wps = &all[first..];
        let t0 = first as f64 * slot_s;
        let tau = 0.5 * blend_s;
        let n = wps.len() - 1;
        let d = |j: usize| wps[j + 1] - wps[j];
        // Segment velocities: interior ones d/Δt; the first absorbs the ramp from v0, the last
        // the ramp to rest; a single segment both.
        let u: Vec<Vec2> = (0..n)
            .map(|j| match (j == 0, j + 1 == n) {
                (true, true) => (d(j) - v0 * tau) / (slot_s - 2.0 * tau),
                (true, false) => (d(j) - v0 * tau) / (slot_s - tau),
                (false, true) => d(j) / (slot_s - tau),
                (false, false) => d(j) / slot_s,
            })
            .collect();
        let mut kv: Vec<(f64, Vec2)> = vec![(t0, v0), (t0 + 2.0 * tau, u[0])];
        for j in 1..n {
            let tj = t0 + j as f64 * slot_s;
            kv.push((tj - tau, u[j - 1]));
            kv.push((tj + tau, u[j]));
        }
        let t_end = t0 + n as f64 * slot_s;
        kv.push((t_end - 2.0 * tau, u[n - 1]));
        kv.push((t_end, Vec2::zeros()));
        let mut knots = Vec::with_capacity(kv.len());
        let mut pos = wps[0];
        for (i, &(t, v)) in kv.iter().enumerate() {
            if i > 0 {
                let (tp, vp) = kv[i - 1];
                pos += (vp + v) * (0.5 * (t - tp));
            }
            knots.push((t, v, pos));
        }
        Reference {
            waypoints: all.to_vec(),
            slot_s,
            knots: Some(knots),
        }
    }

    /// Reference acceleration at `t_s` (m/s²; 0 for the linear form, whose velocity jumps).
    pub fn acceleration(&self, t_s: f64) -> Vec2 {
        let Some(knots) = &self.knots else {
            return Vec2::zeros();
        };
        match knot_interval(knots, t_s) {
            Some(i) => {
                let ((ta, va, _), (tb, vb, _)) = (knots[i], knots[i + 1]);
                if tb > ta {
                    (vb - va) / (tb - ta)
                } else {
                    Vec2::zeros()
                }
            }
            None => Vec2::zeros(),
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
        if let Some(knots) = &self.knots {
            let last = knots[knots.len() - 1];
            if t_s >= last.0 {
                return (self.waypoints[self.slots()], Vec2::zeros());
            }
            if t_s <= knots[0].0 {
                return (knots[0].2, knots[0].1);
            }
            let i = knot_interval(knots, t_s).expect("inside the knots");
            let ((ta, va, pa), (tb, vb, _)) = (knots[i], knots[i + 1]);
            let h = tb - ta;
            let s = t_s - ta;
            let a = if h > 0.0 {
                (vb - va) / h
            } else {
                Vec2::zeros()
            };
            return (pa + va * s + a * (0.5 * s * s), va + a * s);
        }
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

/// The index i with knots[i].t ≤ t < knots[i+1].t, if t is inside the knots.
fn knot_interval(knots: &[(f64, Vec2, Vec2)], t: f64) -> Option<usize> {
    if knots.len() < 2 || t < knots[0].0 || t >= knots[knots.len() - 1].0 {
        return None;
    }
    let i = knots.partition_point(|k| k.0 <= t);
    Some(i.saturating_sub(1).min(knots.len() - 2))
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

//! What the robot spends beyond eq. en_mot: the copper loss of its velocity
//! changes, as the blended reference ([`crate::trajectory::Reference::blended`]) makes them.
//!
//! **The model.** The reference drives segment j at the velocity u_j and ramps linearly from
//! u_{j−1} to u_j over a window of T_b = `sim.blend_s` (from the start velocity v₀ at the
//! start, to rest at the end). Over a ramp of constant acceleration a = Δu/T_b the drive adds
//! m·a to the steady force F_ss, so its power P0 + α‖F‖² + F·v exceeds the steady power by
//! α(2F_ss·m·â·a + m²‖a‖²) + m·a·v. Integrated over a ramp: m·a·v gives the change of kinetic
//! energy and 2α·m·F_ss·(d‖v‖/dt) the change of 2α·m·(f_c‖v‖ + b‖v‖²/2); both are differences
//! of a function of the speed, so over an episode from rest to rest they cancel. What is left
//! is α·m²·‖Δu‖²/T_b per ramp:
//!
//!   E_acc = β·Σ_{j=0..K} ‖u_j − u_{j−1}‖²,  β = α·m²/T_b,  u_{−1} = v₀, u_K = 0,
//!
//! with α = (c1 − b)/b² the drive's copper coefficient (DESIGN §4). Each u_j is affine in the
//! waypoints ([`trajectory`](crate::internals::trajectory): interior segments d_j/Δt; the first (d_0 − v₀τ)/(Δt − τ)
//! and the last d/(Δt − τ), τ = T_b/2), so E_acc is a convex
//! quadratic and P4 keeps its form. Neglected: braking harder than friction (lost at
//! `regen_efficiency` = 0; the planner avoids it by the same term), the ramps' effect on the
//! speed profile (c1·v² over a ramp against its mean), and the tracker's corrections.

use crate::geometry::Vec2;
use crate::trajectory::{ramp_window_s, SegmentRamps};
use crate::world::World;

/// The acceleration term of the planned energy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelerationCost {
    /// β = α·m²/T_b (J per (m/s)² of velocity change).
    pub beta: f64,
    /// τ = T_b/2 (s).
    pub tau_s: f64,
    /// The robot's velocity at q_0 (m/s): zero at the start of an episode, the true velocity
    /// for a replan.
    pub v0: Vec2,
}

/// One velocity change u_j − u_{j−1} as an affine function of the waypoints:
/// Σ coef·q_k + constant.
#[derive(Debug, Clone)]
pub struct Jump {
    /// (k, coefficient) on q_k.
    pub coefs: Vec<(usize, f64)>,
    /// The constant part (m/s).
    pub constant: Vec2,
}

impl AccelerationCost {
    /// The term for a world's robot and reference blend; `None` when `sim.blend_s` is 0 (the
    /// linear reference, whose velocity jumps no finite cost describes) or the drive has no
    /// copper loss.
    pub fn of_world(w: &World) -> Option<AccelerationCost> {
        let b = w.robot.drive.viscous_friction_nspm;
        let alpha = (w.robot.energy.c1 - b) / (b * b);
        let t_b = w.sim.blend_s;
        (t_b > 0.0 && alpha > 0.0).then(|| AccelerationCost {
            beta: alpha * w.robot.mass_kg * w.robot.mass_kg / t_b,
            tau_s: 0.5 * t_b,
            v0: Vec2::zeros(),
        })
    }

    /// The K + 1 velocity changes of a path of `k_slots` slots of `slot_s`.
    pub fn jumps(&self, k_slots: usize, slot_s: f64) -> Vec<Jump> {
        let tau = self.tau_s;
        // u_j = s_j·(q_{j+1} − q_j) − o_j with s_j = 1/den and o_j = v0·τ·s_j (SegmentRamps).
        let (s, o): (Vec<f64>, Vec<Vec2>) = (0..k_slots)
            .map(|j| {
                let ramps = SegmentRamps::of(j, k_slots);
                let s = 1.0 / ramps.denominator_s(slot_s, tau);
                let o = if ramps.from_v0 {
                    self.v0 * (tau * s)
                } else {
                    Vec2::zeros()
                };
                (s, o)
            })
            .unzip();
        let mut out = Vec::with_capacity(k_slots + 1);
        out.push(Jump {
            coefs: vec![(1, s[0]), (0, -s[0])],
            constant: -o[0] - self.v0,
        });
        for j in 1..k_slots {
            out.push(Jump {
                coefs: vec![(j + 1, s[j]), (j, -s[j] - s[j - 1]), (j - 1, s[j - 1])],
                constant: o[j - 1] - o[j],
            });
        }
        let l = k_slots - 1;
        out.push(Jump {
            coefs: vec![(k_slots, -s[l]), (l, s[l])],
            constant: o[l],
        });
        out
    }

    /// E_acc of `waypoints` (J).
    pub fn energy_j(&self, waypoints: &[Vec2], slot_s: f64) -> f64 {
        self.jump_energies_j(waypoints, slot_s).iter().sum()
    }

    /// β‖u_j − u_{j−1}‖² of each of the K + 1 velocity changes of `waypoints` (J; empty for
    /// fewer than two waypoints).
    pub fn jump_energies_j(&self, waypoints: &[Vec2], slot_s: f64) -> Vec<f64> {
        if waypoints.len() < 2 {
            return Vec::new();
        }
        self.jumps(waypoints.len() - 1, slot_s)
            .iter()
            .map(|j| {
                let d = j
                    .coefs
                    .iter()
                    .fold(j.constant, |acc, &(k, c)| acc + waypoints[k] * c);
                self.beta * d.norm_squared()
            })
            .collect()
    }

    /// The ramp window (start, end) of velocity change j of a path of `k_slots` slots starting
    /// at `t0_s` (s): the start ramp [t0, t0 + 2τ], the blend [t_j − τ, t_j + τ] of boundary
    /// j, and the ramp to rest [t_K − 2τ, t_K].
    pub fn window_s(&self, j: usize, k_slots: usize, t0_s: f64, slot_s: f64) -> (f64, f64) {
        ramp_window_s(j, k_slots, t0_s, slot_s, self.tau_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight line at constant speed v over K slots: the ramps are 0 → u_0 at the start
    /// (u_0 = d/(Δt − τ)), u_0 → v, v → u_{K−1} (= u_0) and u_{K−1} → 0 at the end.
    #[test]
    fn straight_line_pays_for_start_and_stop() {
        let (beta, tau, dt, d) = (3.0, 0.25, 1.0, 2.0);
        let a = AccelerationCost {
            beta,
            tau_s: tau,
            v0: Vec2::zeros(),
        };
        let wps: Vec<Vec2> = (0..=5).map(|k| Vec2::new(d * k as f64, 0.0)).collect();
        let u = d / (dt - tau);
        let v = d / dt;
        let want = beta * (u * u + (u - v).powi(2) + (v - u).powi(2) + u * u);
        let got = a.energy_j(&wps, dt);
        assert!((got - want).abs() < 1e-12 * want, "{got} vs {want}");
    }
}

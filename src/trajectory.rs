//! The reference trajectory: the plan as a function of time, in the form the tracker follows
//! ([`Reference`]) and, for the blended form, as an affine function of the waypoints
//! ([`Blend`], [`AffineInWaypoints`]) that the planner's promise and acceleration term take.
//!
//! **The blended reference.** Segment j of q_j..q_K is driven at velocity u_j, and the
//! velocity ramps linearly between u_{j−1} and u_j over a window of T_b = `sim.blend_s`
//! centred on boundary j (τ = T_b/2); it starts from v₀ over [t_0, t_0 + 2τ] and comes to rest
//! over [t_K − 2τ, t_K] ([`ramp_window_s`]). Interior segments are driven at d_j/Δt
//! (d_j = q_{j+1} − q_j); the first absorbs the ramp from v₀ and the last the ramp to rest, so
//! that the ramps still reach their waypoints on time ([`SegmentRamps`]):
//!
//!   u_j = (d_j − v₀·τ·[j = 0]) / (Δt − τ·([j = 0] + [j = K − 1])).
//!
//! This module depends on [`geometry`](crate::internals::geometry) only; `plan` and `sim` both build on it.

use crate::geometry::Vec2;

/// The ramps segment j of a blended reference of K segments absorbs: the start ramp from v₀
/// (j = 0) and the ramp to rest (j = K − 1); a single segment both.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SegmentRamps {
    /// Segment j = 0: it ramps up from the start velocity v₀.
    pub from_v0: bool,
    /// Segment j = K − 1: it ramps down to rest.
    pub to_rest: bool,
}

impl SegmentRamps {
    /// The ramps of segment `j` of `segments` (≥ 1).
    pub fn of(j: usize, segments: usize) -> SegmentRamps {
        SegmentRamps {
            from_v0: j == 0,
            to_rest: j + 1 == segments,
        }
    }

    /// The time the segment is driven at its velocity u_j, the denominator of u_j (s):
    /// Δt − τ per ramp it absorbs (`slot_s` = Δt, `tau_s` = τ).
    pub fn denominator_s(self, slot_s: f64, tau_s: f64) -> f64 {
        match (self.from_v0, self.to_rest) {
            (true, true) => slot_s - 2.0 * tau_s,
            (true, false) | (false, true) => slot_s - tau_s,
            (false, false) => slot_s,
        }
    }
}

/// The ramp window (start, end) of velocity change j (0 ≤ j ≤ K) of a blended reference of
/// `k_slots` = K segments starting at `t0_s` (s): the start ramp [t_0, t_0 + 2τ], the blend
/// [t_j − τ, t_j + τ] of boundary j, and the ramp to rest [t_K − 2τ, t_K].
pub fn ramp_window_s(j: usize, k_slots: usize, t0_s: f64, slot_s: f64, tau_s: f64) -> (f64, f64) {
    let tau = tau_s;
    let tj = t0_s + j as f64 * slot_s;
    if j == 0 {
        (t0_s, t0_s + 2.0 * tau)
    } else if j == k_slots {
        (tj - 2.0 * tau, tj)
    } else {
        (tj - tau, tj + tau)
    }
}

/// The plan as a reference trajectory, in one of two forms.
///
/// - **Linear** ([`Reference::new`]): waypoint q_k at time k·slot_s, straight lines at
///   constant speed in between (the path the energy model of eq. en_mot charges for), and the
///   last waypoint held afterwards. Its velocity jumps at every slot boundary, which no motor
///   can follow: the tracker pays for each jump in copper loss.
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
        // Segment velocities (SegmentRamps): u_j = (d_j − v₀·τ)/(Δt − τ·ramps) when segment j
        // absorbs the start ramp, d_j/(Δt − τ·ramps) otherwise.
        let u: Vec<Vec2> = (0..n)
            .map(|j| {
                let ramps = SegmentRamps::of(j, n);
                let den = ramps.denominator_s(slot_s, tau);
                if ramps.from_v0 {
                    (d(j) - v0 * tau) / den
                } else {
                    d(j) / den
                }
            })
            .collect();
        // Knots at the ends of each ramp window, the velocity before and after it.
        let mut kv: Vec<(f64, Vec2)> = Vec::with_capacity(2 * (n + 1));
        for j in 0..=n {
            let (start, end) = ramp_window_s(j, n, t0, slot_s, tau);
            kv.push((start, if j == 0 { v0 } else { u[j - 1] }));
            kv.push((end, if j == n { Vec2::zeros() } else { u[j] }));
        }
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

/// The velocity blend of the reference the robot tracks ([`Reference::blended`]), as the planner
/// sees it: in closed form per knot, affine in the waypoints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blend {
    /// Half the blend width, τ = `sim.blend_s`/2 (s).
    pub tau_s: f64,
    /// Slot length Δt (s).
    pub slot_s: f64,
    /// The velocity at q_0 (m/s; zero at an episode's start).
    pub v0: Vec2,
}

/// A point of the blended reference as an affine function of the path: Σ c_k·q_k + c_v·v₀,
/// with at most four waypoint terms (a sample of [`Blend::point_at`] depends on at most four
/// waypoints and the start velocity).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AffineInWaypoints {
    /// (k, c_k), the first `len` used.
    terms: [(usize, f64); 4],
    len: usize,
    /// c_v.
    v0_coefficient: f64,
}

impl AffineInWaypoints {
    /// The waypoint q_k itself.
    pub fn waypoint(k: usize) -> AffineInWaypoints {
        let mut l = AffineInWaypoints::default();
        l.terms[0] = (k, 1.0);
        l.len = 1;
        l
    }

    /// The start velocity v₀ itself.
    pub fn start_velocity() -> AffineInWaypoints {
        AffineInWaypoints {
            v0_coefficient: 1.0,
            ..AffineInWaypoints::default()
        }
    }

    /// The (k, c_k) terms on the waypoints.
    pub fn waypoint_terms(&self) -> &[(usize, f64)] {
        &self.terms[..self.len]
    }

    /// The coefficient c_v of the start velocity.
    pub fn v0_coefficient(&self) -> f64 {
        self.v0_coefficient
    }

    /// The point Σ c_k·q_k + c_v·v₀ for `waypoints` q_0..q_K and start velocity `v0`.
    pub fn eval(&self, waypoints: &[Vec2], v0: Vec2) -> Vec2 {
        self.waypoint_terms()
            .iter()
            .fold(v0 * self.v0_coefficient, |acc, &(k, c)| {
                acc + waypoints[k] * c
            })
    }

    /// The terms as a fixed array (the first [`AffineInWaypoints::waypoint_terms`]`.len()` used).
    pub fn terms_array(&self) -> [(usize, f64); 4] {
        self.terms
    }

    /// self + a·other.
    fn axpy(mut self, a: f64, other: &AffineInWaypoints) -> AffineInWaypoints {
        for &(k, c) in other.waypoint_terms() {
            match self.terms[..self.len].iter().position(|x| x.0 == k) {
                Some(i) => self.terms[i].1 += a * c,
                None => {
                    self.terms[self.len] = (k, a * c);
                    self.len += 1;
                }
            }
        }
        self.v0_coefficient += a * other.v0_coefficient;
        self
    }

    /// a·self.
    fn scale(mut self, a: f64) -> AffineInWaypoints {
        for x in &mut self.terms[..self.len] {
            x.1 *= a;
        }
        self.v0_coefficient *= a;
        self
    }
}

impl Blend {
    /// The control triangle of the blend at interior boundary `j` (1 ≤ j ≤ K − 1, K =
    /// `k_slots` ≥ 2): the reference's points at t_j − τ and t_j + τ and the waypoint q_j.
    /// Over [t_j − τ, t_j + τ] the velocity ramps linearly from u_{j−1} to u_j, so the
    /// reference is the quadratic Bézier curve with these control points (the middle one is
    /// (t_j − τ)'s point + τ·u_{j−1} = q_j) and lies inside the triangle. Outside the blend
    /// windows (and in the start ramp from rest and the ramp to rest) it runs along the
    /// straight segments. Needs τ ≤ Δt/4 (`sim.blend_s` ≤ `slot_s`/2, validated).
    pub fn corner(&self, k_slots: usize, j: usize) -> [AffineInWaypoints; 3] {
        let tj = j as f64 * self.slot_s;
        [
            self.point_at(k_slots, tj - self.tau_s),
            AffineInWaypoints::waypoint(j),
            self.point_at(k_slots, tj + self.tau_s),
        ]
    }

    /// The point of the blended reference through q_0..q_K (`k_slots` = K) at time `t`
    /// (0 ≤ t ≤ K·Δt), as an affine form: the knots of [`Reference::blended`], in closed form
    /// per knot interval.
    pub fn point_at(&self, k_slots: usize, t: f64) -> AffineInWaypoints {
        let (tau, dt) = (self.tau_s, self.slot_s);
        // u_j = s_j·(q_{j+1} − q_j) − o_j·v0 with s_j = 1/den, o_j = τ/den (SegmentRamps).
        let u = |j: usize| -> AffineInWaypoints {
            let ramps = SegmentRamps::of(j, k_slots);
            let den = ramps.denominator_s(dt, tau);
            let (s, o) = (1.0 / den, if ramps.from_v0 { tau / den } else { 0.0 });
            AffineInWaypoints::waypoint(j + 1)
                .scale(s)
                .axpy(-s, &AffineInWaypoints::waypoint(j))
                .axpy(-o, &AffineInWaypoints::start_velocity())
        };
        // The knot interval holding t: (T_a, V_a, P_a), (T_b, V_b).
        let kk = k_slots;
        let t_end = kk as f64 * dt;
        let zero = AffineInWaypoints::default();
        let (ta, va, pa, tb, vb) = if t < 2.0 * tau {
            let u0 = u(0);
            (
                0.0,
                AffineInWaypoints::start_velocity(),
                AffineInWaypoints::waypoint(0),
                2.0 * tau,
                u0,
            )
        } else if t >= t_end - 2.0 * tau {
            let ul = u(kk - 1);
            // P = q_K − u_{K−1}·τ at T = t_K − 2τ (the ramp to rest adds u·τ).
            let pa = AffineInWaypoints::waypoint(kk).axpy(-tau, &ul);
            (t_end - 2.0 * tau, ul, pa, t_end, zero)
        } else {
            // Between the ramps: on line j, or in the blend of boundary j.
            let j = ((t / dt).round() as usize).clamp(1, kk.max(1));
            let tj = j as f64 * dt;
            if kk >= 2 && j < kk && (t - tj).abs() < tau {
                let (ua, ub) = (u(j - 1), u(j));
                let pa = AffineInWaypoints::waypoint(j).axpy(-tau, &ua);
                (tj - tau, ua, pa, tj + tau, ub)
            } else {
                // On the line of segment m = ⌊t/Δt⌋: it passes through q_{m+1} at t_{m+1} for
                // m = 0 and through q_m at t_m otherwise; a constant velocity.
                let m = ((t / dt).floor() as usize).min(kk - 1);
                let um = u(m);
                let (anchor, t_anchor) = if kk == 1 {
                    (AffineInWaypoints::waypoint(1), dt - tau)
                } else if m == 0 {
                    (AffineInWaypoints::waypoint(1), dt)
                } else {
                    (AffineInWaypoints::waypoint(m), m as f64 * dt)
                };
                let pa = anchor.axpy(t - t_anchor, &um);
                (t, um, pa, t, um)
            }
        };
        let h = tb - ta;
        let s = t - ta;
        if h <= 0.0 {
            return pa;
        }
        pa.axpy(s, &va)
            .axpy(0.5 * s * s / h, &vb)
            .axpy(-0.5 * s * s / h, &va)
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

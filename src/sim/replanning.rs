//! Replanning at slot boundaries: what a [`Replanner`] sees ([`SlotState`]) and returns
//! ([`Replanned`]), and the plan in force that a replan changes (`PlanInForce`).

use super::episode::SimError;
use crate::geometry::Vec2;
use crate::trajectory::Reference;

/// The robot's state at a slot boundary t = k·Δt, as a [`Replanner`] sees it.
#[derive(Debug, Clone, Copy)]
pub struct SlotState<'a> {
    /// The slot boundary k (1 ≤ k < K).
    pub k: usize,
    /// k·Δt (s).
    pub t_s: f64,
    /// The robot's estimate of its position (m; the true one without localisation noise).
    pub position: Vec2,
    /// Distance from that estimate to where the plan in force puts the robot now (m): what
    /// the safety layer's stops and the disturbances cost (the deviation trigger).
    pub deviation_m: f64,
    /// True velocity (m/s).
    pub velocity: Vec2,
    /// Bits delivered so far, ∫₀^t r dt of the realised rate (bit).
    pub bits_delivered: f64,
    /// The plan in force, q_0..q_K (q_0..q_{k−1} as executed).
    pub waypoints: &'a [Vec2],
}

/// A new plan for the remaining slots, and the replanner's record of it.
#[derive(Debug, Clone)]
pub struct Replanned<R> {
    /// q_k..q_K (K − k + 1 points): the first is the robot's true position, the last the goal.
    pub waypoints: Vec<Vec2>,
    /// The replanner's record of the replan (kept in [`crate::sim::Episode::replans`]).
    pub record: R,
}

/// Decides at each slot boundary whether to change the remaining plan (receding horizon).
pub trait Replanner {
    /// What the replanner records of each replan (the episode keeps them in order).
    type Record;
    /// Called at every slot boundary 1 ≤ k < K, after the slot sample k. `None` keeps the plan.
    fn replan(&mut self, state: &SlotState<'_>) -> Option<Replanned<Self::Record>>;
}

/// Never replans.
impl Replanner for () {
    type Record = ();
    fn replan(&mut self, _state: &SlotState<'_>) -> Option<Replanned<()>> {
        None
    }
}

/// The plan in force: the waypoints q_0..q_K (those before the last replan as executed) and
/// the reference the tracker follows.
#[derive(Debug, Clone)]
pub(super) struct PlanInForce {
    /// q_0..q_K.
    pub waypoints: Vec<Vec2>,
    /// The reference through them (from the last replan's slot and velocity on).
    pub reference: Reference,
    slot_s: f64,
    blend_s: f64,
}

impl PlanInForce {
    /// The plan `waypoints` from rest, with slots of `slot_s` and blends of `blend_s` (0: the
    /// linear reference).
    pub fn new(waypoints: &[Vec2], slot_s: f64, blend_s: f64) -> PlanInForce {
        let reference = Self::reference(waypoints, 0, Vec2::zeros(), slot_s, blend_s);
        PlanInForce {
            waypoints: waypoints.to_vec(),
            reference,
            slot_s,
            blend_s,
        }
    }

    /// The reference from slot `first` on, from velocity `v0` (`sim.blend_s`; module docs of
    /// [`trajectory`](crate::internals::trajectory)).
    fn reference(wps: &[Vec2], first: usize, v0: Vec2, slot_s: f64, blend_s: f64) -> Reference {
        if blend_s > 0.0 {
            Reference::blended(wps, first, v0, slot_s, blend_s)
        } else {
            Reference::new(wps, slot_s)
        }
    }

    /// True when the blended reference is in force (its acceleration is fed forward).
    pub fn is_blended(&self) -> bool {
        self.blend_s > 0.0
    }

    /// True when the plan does not move in slot `k` → `k` + 1.
    pub fn is_waiting(&self, k: usize) -> bool {
        (self.waypoints[k + 1] - self.waypoints[k]).norm() < super::episode::WAITING_SLOT_M
    }

    /// Replaces q_k..q_K by `new` (checked: K − k + 1 finite points), the reference starting
    /// there at velocity `v`.
    pub fn replace_from(&mut self, k: usize, new: &[Vec2], v: Vec2) -> Result<(), SimError> {
        let k_slots = self.waypoints.len() - 1;
        if new.len() != k_slots - k + 1 || new.iter().any(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(SimError::Waypoints(format!(
                "the replan at slot {k} gave {} waypoints (want {}, all finite)",
                new.len(),
                k_slots - k + 1
            )));
        }
        self.waypoints.truncate(k);
        self.waypoints.extend_from_slice(new);
        self.reference = Self::reference(&self.waypoints, k, v, self.slot_s, self.blend_s);
        Ok(())
    }
}

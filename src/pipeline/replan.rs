//! Receding-horizon replanning: at slot boundaries the remaining slots are
//! re-solved from the robot's true position with the bit budget that is left, warm-started
//! from the plan in force ([`crate::plan::replan`]).
//!
//! **The budget.** The episode must deliver K·Δt·r_min bits. At boundary k, with B_k bits
//! delivered (the realised throughput integral so far), the remaining K − k slots must
//! average r_k = (K·Δt·r_min − B_k)/((K − k)·Δt); r_k ≤ 0 means the budget is met and the
//! re-solve only minimises energy. The promise, obstacle mode and chance constraint are the
//! initial plan's: with `--qos-confidence P` (LOS-aware) every re-solve keeps
//! P(remaining average ≥ r_k) ≥ P′ over the fading still to come, in the simulation's fading
//! blocks (the remaining slots' problem starts k·Δt into the episode,
//! [`crate::plan::Problem::time_origin_s`]); with the paper's margin
//! search, the margin δ found at t = 0 is added to r_k.
//!
//! **When.** [`ReplanMode::Slot`] re-solves at every boundary 1 ≤ k < K.
//! [`ReplanMode::Shortfall`] re-solves only when the plan in force no longer meets r_k by its
//! own promise (and chance value): when the realised bits fell behind what the plan assumed,
//! or when the robot is more than [`DEVIATION_TRIGGER_M`] from where the plan in force puts it
//! now (the deviation trigger: the safety layer stopped it, a disturbance slowed it), so that
//! the re-solve from where it is recovers the time lost.
//!
//! **What the re-solve does not know.** P4 is kinematic (eq. en_mot has no acceleration), so
//! the robot's velocity enters only through the tracker, which starts from it; the new
//! reference starts at the true position, so the tracking error restarts from zero.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::geometry::Vec2;
use crate::plan::chance::Chance;
use crate::plan::{replan, PlanOptions, Problem, Promise};
use crate::record::ReplanEvent;
use crate::sim::{Replanned, Replanner, SlotState};
use crate::stats::{clopper_pearson_lower_bound, Confidence};

/// When an episode replans.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, Hash)]
#[serde(rename_all = "lowercase")]
pub enum ReplanMode {
    /// Open loop: the initial plan is tracked to the end.
    #[default]
    Off,
    /// At every slot boundary.
    Slot,
    /// At a slot boundary where the plan in force no longer meets the bit budget left.
    Shortfall,
}

impl ReplanMode {
    /// `off`, `slot` or `shortfall`.
    pub fn name(self) -> &'static str {
        match self {
            ReplanMode::Off => "off",
            ReplanMode::Slot => "slot",
            ReplanMode::Shortfall => "shortfall",
        }
    }
}

/// How an episode replans: when, and with which chance constraint.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ReplanPolicy {
    /// When.
    pub mode: ReplanMode,
    /// The probability the re-solves keep for the remaining slots (`--replan-confidence`),
    /// when it is not the initial plan's `--qos-confidence`: a plan made on the mean and
    /// repaired with a margin only where it falls short.
    pub confidence: Option<crate::stats::Confidence>,
}

impl ReplanPolicy {
    /// Replanning in `mode` with the initial plan's own chance constraint.
    pub fn mode(mode: ReplanMode) -> ReplanPolicy {
        ReplanPolicy {
            mode,
            confidence: None,
        }
    }
}

/// One replan of an episode (`/events`, the summary's `replans`).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct ReplanRecord {
    /// The slot boundary k it was made at.
    pub k: usize,
    /// k·Δt (s).
    pub t_s: f64,
    /// The robot's position it started from (m).
    pub position: [f64; 2],
    /// The robot's speed then (m/s).
    pub speed_mps: f64,
    /// Bits delivered before it (bit).
    pub bits_delivered: f64,
    /// The rate the remaining slots must average, (K·Δt·r_min − bits delivered)/((K − k)·Δt)
    /// (bit/s; ≤ 0 when the budget is already met).
    pub rate_min_remaining_bps: f64,
    /// Why it was made (`slot`, or `shortfall` with the projected throughput).
    pub reason: String,
    /// Planned energy of the remaining slots under the new plan (J).
    pub energy_planned_j: f64,
    /// Its promised average over the remaining slots (bit/s).
    pub avg_rate_bps_promised: f64,
    /// True when the new plan meets the remaining budget by its promise; otherwise it is the
    /// best found (the largest promised rate).
    pub feasible: bool,
    /// How the re-solve went, for a person.
    pub message: String,
    /// Wall-clock time of the re-solve (ms; not deterministic, kept out of recordings).
    pub solve_ms: f64,
    /// Under a chance constraint: the P′ the re-solve was last planned for (raised where its
    /// time integral fell short, at most [`RESOLVE_ROUNDS`] times).
    pub planned_for: Option<f64>,
    /// Under a chance constraint: of [`RESOLVE_VERIFY_TRIALS`] independent fading draws of
    /// the remaining slots, at the new plan's path, how many met the remaining budget.
    pub verified_successes: Option<usize>,
    /// Their one-sided 95% Clopper–Pearson lower bound of the probability that the remaining
    /// slots meet the budget (at the planned path, the fading still to come).
    pub verified_lower_bound: Option<f64>,
}

/// The deviation trigger of [`ReplanMode::Shortfall`]: the robot's estimated position this
/// far from the plan in force's (m). Tracking on the static worlds stays within millimetres,
/// so it never fires there; a stop of the safety layer of about a third of a second at full
/// speed exceeds it (0.5 m fired at nearly every slot of the factory world, 23–25 re-solves an
/// episode).
pub const DEVIATION_TRIGGER_M: f64 = 1.0;

/// Independent fading draws a re-solve under the chance constraint is verified on: cheaper
/// than the initial plan's 1000. With all of them met the one-sided 95% Clopper–Pearson bound
/// is 0.05^(1/300) = 0.990; a bound ≥ 0.95 needs at least 291 of 300.
pub const RESOLVE_VERIFY_TRIALS: usize = 300;

/// Most re-solves at a raised P′ after a re-solve whose time integral fell short (the initial
/// plan allows [`crate::qos::INTEGRAL_ROUNDS`]).
pub const RESOLVE_ROUNDS: usize = 1;

impl ReplanEvent for ReplanRecord {
    fn slot(&self) -> usize {
        self.k
    }

    fn t_s(&self) -> f64 {
        self.t_s
    }

    fn feasible(&self) -> bool {
        self.feasible
    }

    fn message(&self, remaining_slots: usize) -> String {
        format!(
            "replan at slot {} ({}): {:.2} Gbit delivered, the remaining {} slot(s) must \
             average {:.3} Gbit/s; new plan {:.1} J, promised {:.3} Gbit/s{}: {}",
            self.k,
            self.reason,
            self.bits_delivered / 1e9,
            remaining_slots,
            self.rate_min_remaining_bps / 1e9,
            self.energy_planned_j,
            self.avg_rate_bps_promised / 1e9,
            if self.feasible {
                ""
            } else {
                " (best found, short of the budget)"
            },
            self.message
        ) + &match (self.verified_successes, self.verified_lower_bound) {
            (Some(s), Some(b)) => format!(
                "; verified {s}/{RESOLVE_VERIFY_TRIALS} independent draws of the remaining \
                 slots (95% lower bound {b:.4})"
            ),
            _ => String::new(),
        }
    }
}

/// The receding-horizon replanner of an episode.
#[derive(Debug, Clone)]
pub struct RecedingHorizon {
    mode: ReplanMode,
    problem: Problem,
    promise: Promise,
    options: PlanOptions,
    chance: Option<Chance>,
    margin_bps: f64,
    /// Under the chance constraint, how far in z the plan in force was raised above the
    /// target it was planned for (Φ⁻¹(P′) − Φ⁻¹(target) ≥ 0, less the surplus its time integral
    /// showed when it needed no raise): the next re-solve starts that far above its own target.
    raise_z: f64,
}

impl RecedingHorizon {
    /// Replans `problem` (the whole episode's) in `mode` with `promise` and `options` (the
    /// initial plan's, the chance constraint included), adding `margin_bps` to every remaining
    /// budget's rate (the paper's QoS margin; 0 otherwise).
    pub fn new(
        mode: ReplanMode,
        problem: Problem,
        promise: Promise,
        options: PlanOptions,
        margin_bps: f64,
    ) -> RecedingHorizon {
        let chance = options
            .chance_confidence
            .map(|pc| Chance::for_problem(&problem, pc.get()));
        RecedingHorizon {
            mode,
            chance,
            problem,
            promise,
            options,
            margin_bps,
            raise_z: 0.0,
        }
    }

    /// The replanner whose first re-solve starts `raise_z` above its own target in z: the raise
    /// the initial plan needed for its time integral, Φ⁻¹(its P′) − Φ⁻¹(its target) (0 or
    /// less, or NaN: at the target).
    pub fn starting_at(mut self, raise_z: f64) -> RecedingHorizon {
        self.raise_z = if raise_z > 0.0 { raise_z } else { 0.0 };
        self
    }

    /// The P′ a re-solve under `ch` starts at: Φ(z_ch + the carried raise). The time
    /// integral's shortfall depends mostly on the shadows the path crosses and on how many
    /// fading blocks are left, which change little from one boundary to the next, so the raise
    /// a plan needed is what its successor needs too, and starting there spares the re-solve
    /// at the raised P′ ([`RESOLVE_ROUNDS`]). The raise is carried in z, not as a P′, so that
    /// it means the same above targets of other levels (the initial plan's is set for 1 000
    /// verification trials, the re-solves' for 300; `--replan-confidence` may differ).
    fn start_confidence(&self, ch: &Chance) -> f64 {
        let p = crate::stats::normal_cdf(ch.z + self.raise_z);
        if self.raise_z > 0.0 && p > ch.confidence && p < 1.0 {
            p
        } else {
            ch.confidence
        }
    }

    /// The rate the remaining slots must average at boundary `k` after `bits` delivered
    /// (bit/s, margin included; ≤ 0 when the budget is met).
    pub fn remaining_rate_bps(&self, k: usize, bits: f64) -> f64 {
        let m = &self.problem.mission;
        let left = (m.timeslots - k) as f64 * m.slot_s;
        let need = m.rate_min_bps * m.timeslots as f64 * m.slot_s - bits;
        if need <= 0.0 {
            // The budget is met: no margin is owed on bits nobody needs.
            return need / left;
        }
        need / left + self.margin_bps
    }
}

impl RecedingHorizon {
    /// A re-solve `p` under the chance constraint `ch`, made at P′ = `first_at`, checked like
    /// the initial plan: its time integral in the simulation's fading blocks judged by
    /// `--chance-tail`, re-solved at a raised P′ at most [`RESOLVE_ROUNDS`] times. Returns the
    /// plan, the P′ it was last planned for and the raise the next re-solve starts from (none
    /// where `ch` holds no probability): this one's in z above `ch`'s target, less the surplus
    /// of its time integral's z over z′ where the first plan passed by more than the tail's
    /// resolution, at least 0. So the carried raise comes down once the shadow that needed it
    /// is behind the robot.
    fn raise_resolve(
        &self,
        sub: &Problem,
        promise: &Promise,
        ch: &Chance,
        p: crate::plan::Plan,
        first_at: f64,
    ) -> (crate::plan::Plan, Option<(Confidence, f64)>) {
        let (Ok(target), Ok(first_at)) =
            (Confidence::new(ch.confidence), Confidence::new(first_at))
        else {
            return (p, None);
        };
        // The last re-solve's time integral would only name itself in a message nobody reads.
        let rounds = crate::qos::RaiseRounds {
            first_at,
            max_rounds: RESOLVE_ROUNDS,
            judge_last: false,
        };
        let r = crate::qos::raise_for_time_integral(sub, promise, &self.options, target, p, rounds);
        let z_target = crate::stats::normal_quantile(target.get());
        let mut carry = crate::stats::normal_quantile(r.planned_for.get()) - z_target;
        if let (0, Some(z)) = (r.rounds, r.first_z) {
            let surplus = z - z_target;
            if surplus > crate::qos::tail_resolution_z(self.options.chance_tail, target.get()) {
                carry -= surplus;
            }
        }
        (r.plan, Some((r.planned_for, carry.max(0.0))))
    }

    /// The re-solve `p` (planned for P′ `planned_for`) verified on [`RESOLVE_VERIFY_TRIALS`]
    /// fading draws independent of the planner's pool, seeded with `seed`
    /// ([`resolve_verify_seed`]), those made ahead in `ahead`. Returns the plan, its P′ and the
    /// verification.
    fn verify_resolve(
        sub: &Problem,
        promise: &Promise,
        (p, planned_for): (crate::plan::Plan, Option<(Confidence, f64)>),
        seed: u64,
        ahead: crate::qos::DrawsAhead,
    ) -> (
        crate::plan::Plan,
        Option<f64>,
        Option<crate::qos::ChanceVerification>,
    ) {
        let Some((pf, _)) = planned_for else {
            return (p, None, None);
        };
        if p.waypoints.len() < 2 {
            return (p, Some(pf.get()), None);
        }
        let v = crate::qos::verify_chance_ahead(
            sub,
            promise,
            &p.waypoints,
            RESOLVE_VERIFY_TRIALS,
            seed,
            pf.get(),
            Some(ahead),
        );
        (p, Some(pf.get()), Some(v))
    }
}

/// The seed of the verification of the re-solve at boundary `k`.
fn resolve_verify_seed(k: usize) -> u64 {
    crate::qos::VERIFY_SEED ^ (k as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15)
}

impl RecedingHorizon {
    /// The re-solve under the chance constraint `ch`, made at [`Self::start_confidence`];
    /// where no plan meets it there, made again at `ch`'s own P′. Returns the plan and the P′
    /// it was made at.
    fn resolve_chance(
        &self,
        sub: &Problem,
        promise: Promise,
        ch: &Chance,
        warm: &[Vec2],
    ) -> (crate::plan::Plan, f64) {
        let start = self.start_confidence(ch);
        if start > ch.confidence {
            if let Ok(pc) = Confidence::new(start) {
                let opts = PlanOptions {
                    chance_confidence: Some(pc),
                    ..self.options.clone()
                };
                let p = replan(sub, promise, &opts, Some(&ch.at_confidence(start)), warm);
                if p.feasible() {
                    return (p, start);
                }
            }
        }
        (
            replan(sub, promise, &self.options, Some(ch), warm),
            ch.confidence,
        )
    }
}

impl RecedingHorizon {
    /// Moves the inner waypoints of a re-solve at least [`WALL_DISTANCE_M`] plus the robot's
    /// planning radius inside the room. A re-solve short of its budget can fall back on a graph
    /// walk (whose grid keeps only the bare radius from the walls) that parks the robot against
    /// the wall under the AP; the disturbed robot then touched it. The box is convex, so the
    /// projection never lengthens a step (D_max holds); it leaves P4's own solutions, which keep
    /// the same distance, unchanged.
    fn keep_off_walls(&self, wps: &mut [Vec2]) {
        let r = crate::world::planning_radius_m(self.problem.robot.radius_m) + WALL_DISTANCE_M;
        let [w, d] = self.problem.room_m;
        let n = wps.len();
        if n < 3 || w <= 2.0 * r || d <= 2.0 * r {
            return;
        }
        for q in &mut wps[1..n - 1] {
            q.x = q.x.clamp(r, w - r);
            q.y = q.y.clamp(r, d - r);
        }
    }
}

/// The distance beyond the planning radius a re-solve's waypoints keep from the walls (m):
/// P4's own wall margin.
pub const WALL_DISTANCE_M: f64 = crate::plan::WALL_MARGIN_M;

impl Replanner for RecedingHorizon {
    type Record = ReplanRecord;
    fn replan(&mut self, st: &SlotState<'_>) -> Option<Replanned<ReplanRecord>> {
        if self.mode == ReplanMode::Off {
            return None;
        }
        let t0 = Instant::now();
        let k = st.k;
        let k_left = self.problem.mission.timeslots - k;
        let r_left = self.remaining_rate_bps(k, st.bits_delivered);
        let sub = self
            .problem
            .remaining(st.position, st.velocity, k_left, r_left.max(0.0));
        // The promise of the remaining slots samples the reference the robot will track from
        // here: starting at its velocity.
        let promise = self.promise.with_start_velocity(st.velocity);
        let warm: Vec<Vec2> = std::iter::once(st.position)
            .chain(st.waypoints[k + 1..].iter().copied())
            .collect();
        let reason = match self.mode {
            ReplanMode::Off => return None,
            ReplanMode::Slot => "slot".to_string(),
            ReplanMode::Shortfall if st.deviation_m > DEVIATION_TRIGGER_M => format!(
                "deviation: the robot is {:.2} m from the plan in force",
                st.deviation_m
            ),
            ReplanMode::Shortfall => {
                if crate::plan::meets_rate_min(&sub, &promise, self.chance.as_ref(), &warm) {
                    return None;
                }
                format!(
                    "shortfall: the plan in force promises {:.3} Gbit/s over the remaining \
                     slots, {:.3} needed",
                    crate::plan::PathAverage::promised(&sub, &promise).bps(&warm) / 1e9,
                    r_left / 1e9
                )
            }
        };
        let mut carry = 0.0;
        let (p, planned_for, verification) = match &self.chance {
            Some(ch) => {
                // The verification's draws do not depend on the plan: made while it is solved.
                let seed = resolve_verify_seed(k);
                let (resolved, ahead) = rayon::join(
                    || {
                        let (p, first_at) = self.resolve_chance(&sub, promise, ch, &warm);
                        self.raise_resolve(&sub, &promise, ch, p, first_at)
                    },
                    || crate::qos::DrawsAhead::draw(&sub, RESOLVE_VERIFY_TRIALS, seed),
                );
                carry = resolved.1.map_or(0.0, |(_, c)| c);
                Self::verify_resolve(&sub, &promise, resolved, seed, ahead)
            }
            None => (
                replan(&sub, promise, &self.options, None, &warm),
                None,
                None,
            ),
        };
        if p.waypoints.len() != k_left + 1 {
            // No path at all from here (the goal out of reach of the graph): keep the plan.
            return None;
        }
        let mut p = p;
        self.keep_off_walls(&mut p.waypoints);
        self.raise_z = carry;
        let record = ReplanRecord {
            k,
            t_s: st.t_s,
            position: [st.position.x, st.position.y],
            speed_mps: st.velocity.norm(),
            bits_delivered: st.bits_delivered,
            rate_min_remaining_bps: r_left,
            reason,
            energy_planned_j: p.energy_j,
            avg_rate_bps_promised: p.avg_rate_bps_model,
            feasible: p.feasible(),
            message: p.message.clone(),
            solve_ms: t0.elapsed().as_secs_f64() * 1e3,
            planned_for,
            verified_successes: verification.map(|v| v.successes),
            verified_lower_bound: verification
                .map(|v| clopper_pearson_lower_bound(v.successes, v.trials, 0.95)),
        };
        Some(Replanned {
            waypoints: p.waypoints,
            record,
        })
    }
}

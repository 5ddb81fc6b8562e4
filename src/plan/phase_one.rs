//! Phase one: when no initial path meets r_min and the certificate does not prove that none
//! can ([`super::certificate`]), raise the QoS score of the best start by P4 steps under P3's
//! other constraints, then (if it reaches r_min) hand the path to the normal energy SCO.
//!
//! ```text
//! r = score(p), step = r_min − r
//! repeat (at most PHASE_ONE_SOLVES P4 solves):
//!     target = min(r + step, r_min·(1 + 10⁻⁵))
//!     p′ = P4(p, T) with r_min replaced by target     (tangent rows: p′ promises ≥ target)
//!     p′ solved, meets P3 at target and score(p′) > r  → p = p′, step = max(step, 2·gain)
//!     else                                              → step /= 2
//!     stop when p meets r_min, or step < 10⁻⁶·r_min, or it stalls: once a step was
//!         accepted, after n ≥ W solves with solves left,
//!         (score − score W solves ago)·(solves left)/W < r_min − score
//! ```
//!
//! The stall stop: at the pace of its last [`STALL_WINDOW`] solves, the solves left would not
//! close the gap to r_min. Before the first accepted step the pace is not known (the step is
//! still being halved to the scale P4 can reach), so it does not apply. On the calibrated
//! world at 2.5 Gbit/s (M = 64) with the chance constraint of `--qos-confidence 0.95`
//! (P′ = 0.969) phase one gained 0.0062 Gbit/s in its first 3 solves, then 0.0009 in the next
//! 27, and ended 0.017 short after 30: it now stops after 11, 0.0001 Gbit/s lower, with the
//! same verdict. A projection, not a proof: the plan is then `no_feasible_start`, never
//! `infeasible`.
//!
//! The score is the planner's (the promise, and the chance value with `--qos-confidence`).
//! Each accepted step keeps every constraint of P3 (it passed [`super::violations`]), so the
//! path returned is always one the planner may drive.

use clarabel::solver::SolverStatus;

use std::sync::atomic::{AtomicBool, Ordering};

use super::chance::{Chance, ChanceAt};
use super::planner::Planner;
use super::sco::P4Solution;
use super::{ms, sco, violations, PlanOptions, Problem, Promise};
use crate::cancel::CancelToken;
use crate::geometry::Vec2;

/// P4 solves phase one spends at most.
pub const PHASE_ONE_SOLVES: usize = 40;

/// The solves over which phase one judges its pace (the stall stop, module docs).
pub const STALL_WINDOW: usize = 8;

/// What phase one found.
#[derive(Debug, Clone)]
pub struct PhaseOne {
    /// The best path (the start when no step was accepted).
    pub path: Vec<Vec2>,
    /// Its score (bit/s).
    pub score_bps: f64,
    /// True when it meets r_min by the promise and, when set, the chance value
    /// ([`super::meets_rate_min`]).
    pub meets: bool,
    /// P4 solves made and steps accepted.
    pub solves: usize,
    /// Steps accepted.
    pub accepted: usize,
    /// Why it stopped short of r_min at the pace of its last solves (the stall stop), if it
    /// did.
    pub stalled: Option<String>,
    /// Wall-clock time (ms).
    pub ms: f64,
}

/// Phase one on `problem` from `start` (K + 1 waypoints meeting P3 but r_min) with the rate
/// model, obstacle mode and chance constraint of `opts` (module docs). The planner runs it
/// when no initial path meets r_min; public for benchmarks and tests.
pub fn phase_one(
    problem: &Problem,
    promise: &Promise,
    opts: &PlanOptions,
    start: &[Vec2],
) -> PhaseOne {
    let problem = &*problem.with_energy_model(opts.energy_model);
    let chance = opts
        .chance_confidence
        .map(|pc| Chance::for_problem(problem, pc.get()));
    Planner {
        problem,
        promise,
        opts,
        chance: chance.as_ref(),
        spare: None,
    }
    .phase_one(start, &CancelToken::never())
}

impl Planner<'_> {
    /// Phase one from `start` (module docs), stopping once `halt` is raised (the certificate
    /// computed beside it proved the plan infeasible): a solve in progress ends at clarabel's
    /// next iteration, and the result is not to be used then.
    ///
    /// A rejected step leaves the path as it was and halves the step, so the solve after a
    /// rejection is known before the verdict: while one solve runs, the next one for the
    /// halved step is solved beside it on an idle core and used when the step is rejected.
    /// The same solves on the same inputs in the same order of use: the same phase one, bit
    /// for bit. The speculative solve is not begun once the first has ended (no core was
    /// idle), and an accepted first step stops it at its next iteration, so it delays phase one
    /// by that wait at most (0.3 ms at K = 30, BENCHMARKS.md session 11).
    pub(super) fn phase_one(&self, start: &[Vec2], halt: &CancelToken) -> PhaseOne {
        let t = std::time::Instant::now();
        let r_min = self.problem.mission.rate_min_bps;
        let mut out = PhaseOne {
            path: start.to_vec(),
            score_bps: self.rate_of(start),
            meets: self.meets(start),
            solves: 0,
            accepted: 0,
            stalled: None,
            ms: 0.0,
        };
        if self.problem.mission.timeslots < 2 || start.len() != self.problem.mission.timeslots + 1 {
            out.ms = ms(t);
            return out;
        }
        let mut step = r_min - out.score_bps;
        // The score after each solve, the start's first (the stall stop's pace).
        let mut scores = vec![out.score_bps];
        // The solve for the target that a rejection of the last solve leads to, when it was
        // made beside it: (target, solution).
        let mut ahead: Option<(f64, P4Solution)> = None;
        // The chance constraint's G and gradient at the path, for every P4 from it.
        let at = |p: &[Vec2]| {
            self.chance
                .map(|ch| sco::chance_at(self.problem, self.promise, ch, p))
        };
        let mut known = at(&out.path);
        while !out.meets
            && out.solves < PHASE_ONE_SOLVES
            && step >= 1e-6 * r_min
            && out.stalled.is_none()
            && !self.opts.watch.cancelled()
            && !halt.is_cancelled()
        {
            self.opts.watch.report(crate::cancel::Progress {
                stage: "phase one",
                iteration: out.solves,
                energy_j: None,
                score_bps: Some(out.score_bps),
            });
            let target = (out.score_bps + step).min(r_min * (1.0 + 1e-5));
            let (sol, score) = match ahead.take() {
                Some((t, sol)) if t == target => {
                    let score = self.improved(&sol, target, out.score_bps);
                    (sol, score)
                }
                _ => {
                    // After a rejection the loop goes on with step/2 (if it goes on at all).
                    let next = (step / 2.0 >= 1e-6 * r_min && out.solves + 1 < PHASE_ONE_SOLVES)
                        .then(|| (out.score_bps + step / 2.0).min(r_min * (1.0 + 1e-5)));
                    let (sol, score, spec) = self.solve_beside(
                        &out.path,
                        known.as_ref(),
                        (target, next),
                        out.score_bps,
                        halt,
                    );
                    ahead = next.zip(spec);
                    (sol, score)
                }
            };
            out.solves += 1;
            if let Some(score) = score {
                let gain = score - out.score_bps;
                out.score_bps += gain;
                out.path = sol.waypoints;
                out.meets = self.meets(&out.path);
                out.accepted += 1;
                step = (2.0 * gain).max(step).min(r_min - out.score_bps);
                ahead = None;
                if !out.meets {
                    known = at(&out.path);
                }
            } else {
                step *= 0.5;
            }
            scores.push(out.score_bps);
            if !out.meets {
                out.stalled = stall(&scores, out.accepted, r_min);
            }
        }
        out.ms = ms(t);
        out
    }

    /// The score of phase one's solution `sol` for `target`, when it raises the score above
    /// `score_bps`: solved, meeting P3 at `target` but the promised rate, and scoring higher.
    fn improved(&self, sol: &P4Solution, target: f64, score_bps: f64) -> Option<f64> {
        let solved = matches!(
            sol.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ) && !sol.waypoints.is_empty();
        let sub = self.problem.with_rate_min_bps(target);
        (solved
            && violations(&sub, self.promise, &sol.waypoints, self.opts.obstacles)
                .iter()
                .all(|v| v.starts_with("promised average rate")))
        .then(|| self.rate_of(&sol.waypoints))
        .filter(|&r| r > score_bps)
    }

    /// Phase one's P4 step from `path` to `target` with its new score ([`Planner::improved`]
    /// over `score_bps`), and beside it, on a core that is idle (else not at all), the step
    /// to `next`: the one a rejection leads to. An accepted first step stops the other
    /// (clarabel's termination callback), whose result is then dropped: it is not needed.
    /// Both stop once `halt` is raised (phase one's result is then not used).
    fn solve_beside(
        &self,
        path: &[Vec2],
        known: Option<&ChanceAt>,
        (target, next): (f64, Option<f64>),
        score_bps: f64,
        halt: &CancelToken,
    ) -> (P4Solution, Option<f64>, Option<P4Solution>) {
        let first_done = AtomicBool::new(false);
        let abandon = CancelToken::new();
        let stop_next = abandon.also_on(halt);
        let ((sol, score), spec) = rayon::join(
            || {
                let sol = self.phase_one_step(path, known, target, Some(halt));
                first_done.store(true, Ordering::SeqCst);
                let score = self.improved(&sol, target, score_bps);
                if score.is_some() {
                    abandon.cancel();
                }
                (sol, score)
            },
            || {
                next.filter(|_| !first_done.load(Ordering::SeqCst))
                    .map(|t| self.phase_one_step(path, known, t, Some(&stop_next)))
            },
        );
        let spec = spec.filter(|_| !stop_next.is_cancelled());
        (sol, score, spec)
    }

    /// One P4 step of phase one from `path`, with r_min replaced by `target` (`known`: the
    /// chance constraint evaluated at `path`, [`sco::chance_at`]), stopped early once `stop` is
    /// raised.
    fn phase_one_step(
        &self,
        path: &[Vec2],
        known: Option<&ChanceAt>,
        target: f64,
        stop: Option<&CancelToken>,
    ) -> P4Solution {
        sco::solve_p4_step_until(
            &self.problem.with_rate_min_bps(target),
            self.promise,
            path,
            &sco::Step {
                mode: self.opts.obstacles,
                trust_m: self
                    .opts
                    .solver
                    .trust_region_m
                    .unwrap_or(self.problem.planner.trust_region_m),
                max_iter: self.opts.solver.max_iter,
                chance: self.chance,
                known,
                distances: self.opts.p4_distances,
            },
            stop,
        )
    }
}

/// The stall stop (module docs) on the scores after each solve (`scores[0]` the start's), of
/// which `accepted` raised the score: why the solves left cannot reach `r_min` at the pace of
/// the last [`STALL_WINDOW`], if so. Not before a whole window, not before a step was accepted
/// (the pace is not known yet), and not once the budget is spent (that stop is the budget's).
fn stall(scores: &[f64], accepted: usize, r_min: f64) -> Option<String> {
    let n = scores.len() - 1;
    if !(STALL_WINDOW..PHASE_ONE_SOLVES).contains(&n) || accepted == 0 {
        return None;
    }
    let now = scores[n];
    let gain = now - scores[n - STALL_WINDOW];
    let left = PHASE_ONE_SOLVES - n;
    let reach = gain * left as f64 / STALL_WINDOW as f64;
    (reach < r_min - now).then(|| {
        format!(
            "stalled: its last {STALL_WINDOW} solves gained {:.2} Mbit/s, at which pace the {left} \
             left would gain {:.2} of the {:.2} Mbit/s still missing",
            gain / 1e6,
            reach / 1e6,
            (r_min - now) / 1e6
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The stall stop's projection: not before a whole window; stops exactly when the
    /// window's gain, spread over the solves left, falls short of the gap.
    #[test]
    fn phase_one_stalls_when_its_pace_cannot_close_the_gap() {
        let r_min = 2.5e9;
        let mut scores = vec![2.4e9; STALL_WINDOW];
        assert_eq!(
            stall(&scores, 1, r_min),
            None,
            "fewer than a window of solves"
        );
        // After W solves, 32 left: a gain g over the window projects 4g.
        scores.push(2.4e9 + 0.026e9);
        assert_eq!(
            stall(&scores, 1, r_min),
            None,
            "4 × 0.026 ≥ 0.074 still missing"
        );
        let mut slow = vec![2.4e9; STALL_WINDOW];
        slow.push(2.4e9 + 0.019e9);
        let why = stall(&slow, 1, r_min).expect("4 × 0.019 = 0.076 < 0.081 missing");
        assert!(why.contains("32 left"), "{why}");
        // One solve left: the window's gain counts once; no gap never stalls.
        let mut last = vec![2.0e9; PHASE_ONE_SOLVES - 1];
        last.push(2.4e9);
        let why = stall(&last, 1, r_min).expect("0.4/8 = 0.05 < 0.1 missing");
        assert!(
            why.contains("the 1 left would gain 50.00 of the 100.00 Mbit/s"),
            "{why}"
        );
        last[PHASE_ONE_SOLVES - 1] = 2.5e9;
        assert_eq!(stall(&last, 1, r_min), None, "no gap");
        // The budget spent: that stop is the budget's, not a stall.
        last[PHASE_ONE_SOLVES - 1] = 2.4e9;
        last.push(2.4e9);
        assert_eq!(stall(&last, 1, r_min), None, "no solves left");
        // Nothing accepted yet: the step is still being halved to P4's scale.
        let rejected = vec![2.4e9; STALL_WINDOW + 1];
        assert!(stall(&rejected, 1, r_min).is_some(), "no gain in a window");
        assert_eq!(stall(&rejected, 0, r_min), None, "no step accepted");
    }
}

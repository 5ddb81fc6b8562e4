//! Algorithm 1 (SCO): P4 around the previous iterate until the relative energy change meets
//! the tolerance, every iterate checked against P3.
//!
//! ```text
//! j = |iterates| .. N_it:
//!     x_j = P4(x_{j−1}, T)          (T halved while the chance value overshoots, ≤ 4 times)
//!     every halving overshot the chance value           → Stalled, keep x_{j−1}
//!     reject: solver failure, or x_j breaks P3          → SolverFailed, keep x_{j−1}
//!     |E_j − E_{j−1}| / |E_{j−1}| ≤ ε                   → Converged
//! N_it reached                                          → MaxIterations
//! ```

use clarabel::solver::SolverStatus;

use super::chance::{Chance, ChanceAt};
use super::sco::{self, P4Solution};
use super::{violations, Iterate, PlanOptions, PlanStatus, Problem, Promise, CHECK_REL_TOL};

/// Retries of one step with half the trust region when the exact chance value of P4's
/// solution slips below r_min (its σ term is linearised to first order only).
const CHANCE_HALVINGS: usize = 4;

/// How Algorithm 1 ended, and why (for a person).
pub(super) type Ending = (PlanStatus, String);

/// Algorithm 1's state: what it solves on, its tolerance and trust region, and the accepted
/// iterates so far (the start first).
pub(super) struct Sco<'a> {
    problem: &'a Problem,
    promise: &'a Promise,
    opts: &'a PlanOptions,
    chance: Option<&'a Chance>,
    /// ε: the run converges when |ΔE|/E ≤ ε.
    tolerance: f64,
    /// T (m), P4's trust region around the previous iterate.
    trust_m: f64,
    /// The accepted iterates, the start first.
    iterates: Vec<Iterate>,
    /// The chance value and its gradient at the last P4 solution that passed the chance
    /// check: the next P4 linearises around it when that solution was accepted.
    chance_at: Option<ChanceAt>,
}

impl<'a> Sco<'a> {
    /// SCO on `problem` and `promise` from `iterates` (at least the start), at tolerance
    /// `tolerance` (the world's ε when `None`), with the trust region of `opts` or the world.
    pub(super) fn new(
        problem: &'a Problem,
        promise: &'a Promise,
        opts: &'a PlanOptions,
        chance: Option<&'a Chance>,
        tolerance: Option<f64>,
        iterates: Vec<Iterate>,
    ) -> Sco<'a> {
        Sco {
            problem,
            promise,
            opts,
            chance,
            tolerance: tolerance.unwrap_or(problem.planner.tolerance),
            trust_m: opts
                .solver
                .trust_region_m
                .unwrap_or(problem.planner.trust_region_m),
            iterates,
            chance_at: None,
        }
    }

    /// The accepted iterates, the start first.
    pub(super) fn into_iterates(self) -> Vec<Iterate> {
        self.iterates
    }

    /// Runs the iterations from the last accepted iterate to N_it (module docs).
    pub(super) fn run(&mut self) -> Ending {
        let max_it = self.problem.planner.max_iterations;
        if self.problem.mission.timeslots < 2 {
            return (
                PlanStatus::Converged,
                "K = 1: the straight start-goal segment is the only path".into(),
            );
        }
        for j in self.iterates.len()..=max_it {
            if self.opts.watch.cancelled() {
                return (
                    PlanStatus::Cancelled,
                    format!(
                        "cancelled before iteration {j}; kept iterate {}",
                        self.iterates.len() - 1
                    ),
                );
            }
            let before = self.iterates.len();
            let end = self.iteration(j);
            if self.iterates.len() > before {
                let last = self.last();
                self.opts.watch.report(crate::cancel::Progress {
                    stage: "SCO",
                    iteration: j,
                    energy_j: Some(last.energy_j),
                    score_bps: Some(last.avg_rate_bps),
                });
            }
            if let Some(end) = end {
                return end;
            }
        }
        (
            PlanStatus::MaxIterations,
            format!(
                "stopped at N_it = {max_it} iterations without meeting the tolerance {}",
                self.tolerance
            ),
        )
    }

    /// Iteration `j`: P4 around the last iterate, the new iterate checked and accepted, then
    /// the stopping test. `Some` when the run ends here.
    fn iteration(&mut self, j: usize) -> Option<Ending> {
        let sol = match self.solve_p4(j) {
            Ok(sol) => sol,
            Err(end) => return Some(end),
        };
        if let Err(end) = self.check(j, &sol) {
            return Some(end);
        }
        let e_prev = self.last().energy_j;
        let it = Iterate::new(self.problem, self.promise, sol.waypoints, sol.solve_ms);
        let e_new = it.energy_j;
        self.iterates.push(it);
        let rel = (e_new - e_prev).abs() / e_prev.abs().max(f64::MIN_POSITIVE);
        let tol = self.tolerance;
        (rel <= tol).then(|| {
            (
                PlanStatus::Converged,
                format!("converged after {j} iteration(s): |ΔE|/E = {rel:.2e} ≤ {tol}"),
            )
        })
    }

    /// The last accepted iterate.
    fn last(&self) -> &Iterate {
        &self.iterates[self.iterates.len() - 1]
    }

    /// P4 around the last iterate. With the chance constraint, a solution whose exact chance
    /// value slips below r_min is retried with half the trust region (at most
    /// [`CHANCE_HALVINGS`] times); `Err` when every retry overshot, the last iterate kept.
    fn solve_p4(&mut self, j: usize) -> Result<P4Solution, Ending> {
        let r_min = self.problem.mission.rate_min_bps;
        let mut t_j = self.trust_m;
        let mut halvings = 0;
        loop {
            let prev = &self.iterates[self.iterates.len() - 1];
            let sol = sco::solve_p4_step(
                self.problem,
                self.promise,
                &prev.waypoints,
                &sco::Step {
                    mode: self.opts.obstacles,
                    trust_m: t_j,
                    max_iter: self.opts.solver.max_iter,
                    chance: self.chance,
                    known: self.chance_at.as_ref(),
                    distances: self.opts.p4_distances,
                },
            );
            let Some(ch) = self.chance else {
                return Ok(sol);
            };
            if sol.waypoints.is_empty() {
                return Ok(sol);
            }
            // The chance value of the solution with its gradient, kept for the next P4.
            let at = sco::chance_at(self.problem, self.promise, ch, &sol.waypoints);
            let solver = &self.opts.solver;
            let shortfall = match solver.chance_shortfall_above_m {
                Some(t) if t_j <= t => 0.0,
                _ => solver.chance_shortfall_bps.unwrap_or(0.0),
            };
            if at.rate_bps - shortfall >= r_min * (1.0 - CHECK_REL_TOL) {
                self.chance_at = Some(at);
                return Ok(sol);
            }
            if halvings == CHANCE_HALVINGS {
                return Err((
                    PlanStatus::Stalled,
                    format!(
                        "stopped at iteration {j}: the chance constraint's linearisation \
                         overshot at every trust region down to {t_j:.3} m; kept iterate {}",
                        self.iterates.len() - 1
                    ),
                ));
            }
            halvings += 1;
            t_j *= 0.5;
        }
    }

    /// `Err` when P4 at iteration `j` failed or its solution breaks P3 (the last iterate is
    /// kept, status [`PlanStatus::SolverFailed`]).
    fn check(&self, j: usize, sol: &P4Solution) -> Result<(), Ending> {
        let kept = self.iterates.len() - 1;
        let accepted = matches!(sol.status, SolverStatus::Solved)
            || matches!(sol.status, SolverStatus::AlmostSolved);
        if !accepted || sol.waypoints.is_empty() {
            return Err((
                PlanStatus::SolverFailed,
                format!(
                    "P4 at iteration {j}: clarabel returned {:?}; kept iterate {kept}",
                    sol.status
                ),
            ));
        }
        let v = violations(
            self.problem,
            self.promise,
            &sol.waypoints,
            self.opts.obstacles,
        );
        if !v.is_empty() {
            return Err((
                PlanStatus::SolverFailed,
                format!(
                    "P4 at iteration {j} ({:?}) gave an iterate that breaks P3 ({}); kept \
                     iterate {kept}",
                    sol.status,
                    v.join("; "),
                ),
            ));
        }
        Ok(())
    }
}

/// Algorithm 1 from `iters` (at least the start), appending the accepted iterates: [`Sco`]
/// run to its end.
pub(super) fn sco_loop(
    problem: &Problem,
    promise: &Promise,
    opts: &PlanOptions,
    chance: Option<&Chance>,
    tolerance: Option<f64>,
    iters: &mut Vec<Iterate>,
) -> Ending {
    let mut sco = Sco::new(
        problem,
        promise,
        opts,
        chance,
        tolerance,
        std::mem::take(iters),
    );
    let end = sco.run();
    *iters = sco.into_iterates();
    end
}

//! Algorithm 1 (SCO): P4 around the previous iterate until the relative energy change meets
//! the tolerance, every iterate checked against P3.

use super::chance::Chance;
use super::{sco, violations, Iterate, PlanOptions, PlanStatus, Problem, Promise, CHECK_REL_TOL};

/// Algorithm 1's SCO loop from `iters[0]`, appending accepted iterates.
pub(super) fn sco_loop(
    problem: &Problem,
    promise: &Promise,
    opts: &PlanOptions,
    chance: Option<&Chance>,
    tolerance: Option<f64>,
    iters: &mut Vec<Iterate>,
) -> (PlanStatus, String) {
    let k = problem.mission.timeslots;
    let max_it = problem.planner.max_iterations;
    let tol = tolerance.unwrap_or(problem.planner.tolerance);
    let trust = opts
        .solver
        .trust_region_m
        .unwrap_or(problem.planner.trust_region_m);
    if k < 2 {
        return (
            PlanStatus::Converged,
            "K = 1: the straight start-goal segment is the only path".into(),
        );
    }
    let r_min = problem.mission.rate_min_bps;
    for j in iters.len()..=max_it {
        let prev = &iters[iters.len() - 1];
        // With the chance constraint, whose σ term is linearised only to first order
        // (plan::chance), an iterate whose exact chance value slips below r_min is retried
        // with half the trust region (at most 4 times), then the last iterate is kept.
        let mut t_j = trust;
        let mut halvings = 0;
        let sol = loop {
            let sol = sco::solve_p4_with(
                problem,
                promise,
                &prev.waypoints,
                opts.obstacles,
                t_j,
                opts.solver.max_iter,
                chance,
            );
            let Some(ch) = chance else { break sol };
            if sol.waypoints.is_empty()
                || sco::chance_rate_bps(problem, promise, ch, &sol.waypoints)
                    >= r_min * (1.0 - CHECK_REL_TOL)
            {
                break sol;
            }
            if halvings == 4 {
                return (
                    PlanStatus::Converged,
                    format!(
                        "stopped at iteration {j}: the chance constraint's linearisation \
                         overshot at every trust region down to {t_j:.3} m; kept iterate {}",
                        iters.len() - 1
                    ),
                );
            }
            halvings += 1;
            t_j *= 0.5;
        };
        let accepted = matches!(sol.status, clarabel::solver::SolverStatus::Solved)
            || matches!(sol.status, clarabel::solver::SolverStatus::AlmostSolved);
        if !accepted || sol.waypoints.is_empty() {
            return (
                PlanStatus::SolverFailed,
                format!(
                    "P4 at iteration {j}: clarabel returned {:?}; kept iterate {}",
                    sol.status,
                    iters.len() - 1
                ),
            );
        }
        let v = violations(problem, promise, &sol.waypoints, opts.obstacles);
        if !v.is_empty() {
            return (
                PlanStatus::SolverFailed,
                format!(
                    "P4 at iteration {j} ({:?}) gave an iterate that breaks P3 ({}); kept \
                     iterate {}",
                    sol.status,
                    v.join("; "),
                    iters.len() - 1
                ),
            );
        }
        let e_prev = prev.energy_j;
        let it = Iterate::new(problem, promise, sol.waypoints, sol.solve_ms);
        let e_new = it.energy_j;
        iters.push(it);
        let rel = (e_new - e_prev).abs() / e_prev.abs().max(f64::MIN_POSITIVE);
        if rel <= tol {
            return (
                PlanStatus::Converged,
                format!("converged after {j} iteration(s): |ΔE|/E = {rel:.2e} ≤ {tol}"),
            );
        }
    }
    (
        PlanStatus::MaxIterations,
        format!("stopped at N_it = {max_it} iterations without meeting the tolerance {tol}"),
    )
}

//! The chance constraint's trust-region halving (Algorithm 1 with `--qos-confidence`): the σ
//! term of the chance constraint is linearised to first order only, so an iterate of P4 whose
//! exact chance value falls below r_min is not accepted; P4 is re-solved from the same iterate
//! with half the trust region, at most four times, and when even T/16 overshoots the planner
//! stops and keeps the last accepted iterate.
//!
//! On the shipped worlds the linearisation has never been seen to overshoot, so the test
//! forces it with the solver override `chance_shortfall_bps`, taken off the exact chance value
//! of every P4 solution in that check: an infinite shortfall overshoots at every trust region,
//! whatever point clarabel returns; applied above T/4 only (`chance_shortfall_above_m`), it makes
//! the quarter region the one accepted, whose bound every step must then keep. (Until issue 21's session 9 it forced it with a
//! one-iteration clarabel, whose point far from P4's optimum overshot on one world and not on
//! another, and moved with every change of the solver's path.)

use irsbot::internals::plan::{
    plan, Plan, PlanOptions, PlanStatus, Problem, Promise, SolverOverrides,
};

use super::plan_common::world_with;

/// The chance-constrained plan (P = 0.95, the default LOS-aware promise) of `w` with the
/// solver overrides `solver`.
fn chance_plan(w: &irsbot::World, solver: SolverOverrides) -> Plan {
    let problem = Problem::from_world(w);
    let promise = Promise::los_aware(&problem.env);
    let opts = PlanOptions {
        chance_confidence: Some(
            irsbot::internals::stats::Confidence::new(0.95).expect("a probability"),
        ),
        solver,
        ..PlanOptions::default()
    };
    plan(&problem, promise, &opts)
}

#[test]
fn an_overshoot_at_every_trust_region_keeps_the_last_iterate() {
    for (file, m, r) in [
        ("worlds/paper.toml", 64, 1.5),
        ("worlds/paper-calibrated.toml", 64, 2.0),
    ] {
        overshoot_everywhere(&world_with(file, m, r));
    }
}

fn overshoot_everywhere(w: &irsbot::World) {
    let t = w.planner.trust_region_m;
    // Without the fault the same plan takes steps.
    let normal = chance_plan(w, SolverOverrides::default());
    assert!(
        normal.feasible() && normal.iterations.len() > 1,
        "{}",
        normal.message
    );

    let p = chance_plan(
        w,
        SolverOverrides {
            chance_shortfall_bps: Some(f64::INFINITY),
            ..Default::default()
        },
    );
    // Four halvings: the last trust region tried is T/16, and only the initial path is kept.
    let msg = format!(
        "overshot at every trust region down to {:.3} m; kept iterate 0",
        t / 16.0
    );
    assert!(p.message.contains(&msg), "{}", p.message);
    assert_eq!(p.status, PlanStatus::Stalled, "{}", p.message);
    assert_eq!(p.iterations.len(), 1, "{}", p.message);
    assert_eq!(p.waypoints, p.iterations[0].waypoints);
    assert_eq!(p.energy_j, p.iterations[0].energy_j);
    // The kept plan is still the feasible start it was.
    assert!(p.feasible(), "{}", p.message);
}

/// The largest move of a waypoint between consecutive iterates of `p` (m).
fn largest_step_m(p: &Plan) -> f64 {
    p.iterations
        .windows(2)
        .flat_map(|w| {
            w[0].waypoints
                .iter()
                .zip(&w[1].waypoints)
                .map(|(a, b)| (b - a).norm())
        })
        .fold(0.0, f64::max)
}

/// A shortfall above T/4 only: the full and the half region overshoot, the quarter is accepted,
/// at every iteration (the region starts from T again), so the plan still takes steps, and
/// every step stays inside the quarter region P4 was given (clarabel's solution to its
/// tolerance: 10⁻⁶ m), where the plan without the fault takes longer ones.
#[test]
fn a_halved_trust_region_is_accepted_and_bounds_every_step() {
    let w = world_with("worlds/paper.toml", 64, 1.5);
    let t = w.planner.trust_region_m;
    let normal = chance_plan(&w, SolverOverrides::default());
    assert!(
        largest_step_m(&normal) > t / 4.0 + 1e-3,
        "{}",
        normal.message
    );
    let p = chance_plan(
        &w,
        SolverOverrides {
            chance_shortfall_bps: Some(f64::INFINITY),
            chance_shortfall_above_m: Some(t / 4.0),
            ..Default::default()
        },
    );
    assert!(p.feasible(), "{}", p.message);
    assert_ne!(p.status, PlanStatus::Stalled, "{}", p.message);
    assert!(p.iterations.len() > 2, "{}", p.message);
    let largest = largest_step_m(&p);
    assert!(
        largest <= t / 4.0 + 1e-6,
        "a step of {largest} m beyond T/4"
    );
}

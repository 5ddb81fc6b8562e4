//! The chance constraint's trust-region halving (Algorithm 1 with `--qos-confidence`): the σ
//! term of the chance constraint is linearised to first order only, so an iterate of P4 whose
//! exact chance value falls below r_min is not accepted; P4 is re-solved from the same iterate
//! with half the trust region, at most four times, and when even T/16 overshoots the planner
//! stops and keeps the last accepted iterate.
//!
//! On the shipped worlds the linearisation never overshoots (tried before issue 21 session 8
//! left the NLOS cones that cannot bind out of P4, not since: the paper, calibrated and shadow
//! worlds, M = 0…64, P = 0.9…1 − 10⁻¹⁰, T = 1…30 m: every full-T solution of P4 kept the
//! exact chance value above r_min), so the test forces it with the solver override meant for
//! solver trouble: clarabel stopped after one interior-point iteration returns a point far
//! from P4's optimum, whose exact chance value is below r_min at every trust region, on the
//! calibrated world at M = 64, r_min = 2 Gbit/s. (Stopped after 2 iterations, the point
//! already keeps the chance value and is refused as `MaxIterations` instead, without halving;
//! so is the 1-iteration point on the paper world since P4 leaves out the NLOS cones that
//! cannot bind, `Shadow::contains_disc`: where that point lands is the solver's, not a
//! property of the planner.)

use irsbot::internals::plan::{plan, PlanOptions, PlanStatus, Problem, Promise, SolverOverrides};

use super::plan_common::world_with;

#[test]
fn an_overshoot_at_every_trust_region_keeps_the_last_iterate() {
    let w = world_with("worlds/paper-calibrated.toml", 64, 2.0);
    let problem = Problem::from_world(&w);
    let promise = Promise::los_aware(&problem.env);
    let t = w.planner.trust_region_m;
    let chance = |solver: SolverOverrides| PlanOptions {
        chance_confidence: Some(
            irsbot::internals::stats::Confidence::new(0.95).expect("a probability"),
        ),
        solver,
        ..PlanOptions::default()
    };
    // Without the fault the same plan takes steps.
    let normal = plan(&problem, promise, &chance(SolverOverrides::default()));
    assert!(
        normal.feasible() && normal.iterations.len() > 1,
        "{}",
        normal.message
    );

    let p = plan(
        &problem,
        promise,
        &chance(SolverOverrides {
            max_iter: Some(1),
            ..Default::default()
        }),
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

//! Solver faults forced on purpose: whatever clarabel returns, the planner keeps the last
//! feasible iterate, reports `solver_failed` with clarabel's status, and never lies about the
//! plan it returns.
use crate::plan_common;

use irsbot::internals::plan::Problem;
use irsbot::internals::plan::{
    plan, violations, ObstacleMode, PlanOptions, PlanStatus, SolverOverrides,
};

fn with(solver: SolverOverrides) -> PlanOptions {
    PlanOptions {
        solver,
        ..PlanOptions::paper()
    }
}

#[test]
fn an_infeasible_trust_region_keeps_the_initial_path() {
    let w = plan_common::paper();
    let m = plan_common::los_model(&w);
    let p = plan(
        &Problem::from_world(&w),
        m,
        &with(SolverOverrides {
            trust_region_m: Some(-1.0),
            ..Default::default()
        }),
    );
    assert_eq!(p.status, PlanStatus::SolverFailed, "{}", p.message);
    assert!(p.message.contains("Infeasible"), "{}", p.message);
    assert!(p.message.contains("kept iterate 0"), "{}", p.message);
    // The kept plan is the initial path, still feasible and still reported truthfully.
    assert_eq!(p.iterations.len(), 1);
    assert!(p.feasible());
    assert_eq!(p.waypoints, p.iterations[0].waypoints);
    assert!(violations(
        &Problem::from_world(&w),
        m,
        &p.waypoints,
        ObstacleMode::Segments
    )
    .is_empty());
    assert_eq!(p.energy_j, p.iterations[0].energy_j);
}

#[test]
fn a_tiny_iteration_limit_is_reported_not_hidden() {
    let w = plan_common::paper();
    let m = plan_common::los_model(&w);
    let normal = plan(&Problem::from_world(&w), m, &PlanOptions::paper());
    assert!(normal.iterations.len() > 1, "{}", normal.message);
    let p = plan(
        &Problem::from_world(&w),
        m,
        &with(SolverOverrides {
            max_iter: Some(1),
            ..Default::default()
        }),
    );
    assert_eq!(p.status, PlanStatus::SolverFailed, "{}", p.message);
    assert!(p.message.contains("MaxIterations"), "{}", p.message);
    assert!(p.feasible());
    // Every iterate it did keep is feasible, and the energy never rose.
    for it in &p.iterations {
        assert!(violations(
            &Problem::from_world(&w),
            m,
            &it.waypoints,
            ObstacleMode::Segments
        )
        .is_empty());
    }
    for pair in p.iterations.windows(2) {
        assert!(pair[1].energy_j <= pair[0].energy_j * (1.0 + 1e-7));
    }
    assert_eq!(p.waypoints, p.iterations.last().unwrap().waypoints);
}

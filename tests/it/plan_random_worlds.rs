//! Property test over random worlds (issue 3 §3): random obstacles, AP/IRS, start/goal and
//! r_min. The planner never panics; it either returns a plan whose every iterate satisfies
//! P3's constraints (segment-safe obstacles) with non-increasing energy, or reports
//! infeasibility with a reason. Few cases, small K, coarse graph: the suite stays fast.
use crate::plan_common;

use irsbot::internals::plan::Problem;
use irsbot::internals::plan::{
    plan, rate_certificate, violations, ObstacleMode, PlanOptions, PlanStatus, Promise,
};
use irsbot::internals::world::{ObstacleFile, World};
use proptest::prelude::*;

fn obstacle() -> impl Strategy<Value = ObstacleFile> {
    (
        1.0..19.0f64,
        1.0..11.0f64,
        0.4..2.5f64,
        0.4..2.0f64,
        -90.0..90.0f64,
    )
        .prop_map(|(x, y, a, b, yaw)| ObstacleFile {
            center_m: [x, y],
            semi_axes_m: [a, b],
            yaw_deg: yaw,
            height_m: 2.0,
        })
}

#[allow(clippy::type_complexity)]
fn scenario() -> impl Strategy<Value = (Vec<ObstacleFile>, [f64; 8], f64, i64)> {
    (
        prop::collection::vec(obstacle(), 0..4),
        prop::array::uniform8(0.0..1.0f64),
        0.0..4.0f64,
        prop::sample::select(vec![0i64, 16, 64]),
    )
}

fn build(obs: Vec<ObstacleFile>, u: [f64; 8], rmin: f64, m: i64) -> Option<World> {
    let base = plan_common::paper();
    let mut f = base.file().clone();
    let (w, h) = (20.0, 12.0);
    f.room.size_m = [w, h];
    let at = |a: f64, b: f64| [0.5 + a * (w - 1.0), 0.5 + b * (h - 1.0)];
    f.robot.start_m = at(u[0], u[1]);
    f.robot.goal_m = at(u[2], u[3]);
    f.access_point.position_m = [u[4] * w, h];
    f.irs.position_m = [u[5] * w, 0.0];
    f.irs.elements = m;
    f.mission.timeslots = 8;
    f.mission.rate_min_gbps = rmin;
    f.planner.graph_resolution_m = 1.0;
    f.planner.max_iterations = 15;
    f.obstacles = obs;
    let _ = (u[6], u[7]);
    World::from_parts(f, String::new(), base.source.clone()).ok()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]
    #[test]
    fn planner_is_feasible_or_says_infeasible((obs, u, rmin, m) in scenario()) {
        // Overlapping obstacles or a blocked start/goal make the world itself invalid: such a
        // draw is rejected and another generated, so that every case plans a valid world.
        let w = build(obs, u, rmin, m);
        prop_assume!(w.is_some(), "invalid world");
        let w = w.unwrap();
        let model = plan_common::los_model(&w);
        let p = plan(&Problem::from_world(&w), model, &PlanOptions::paper());
        // The certificate bounds the promise of every path the planner returns, feasible or not.
        let problem = Problem::from_world(&w);
        let bound = rate_certificate(&problem, &Promise::from(model)).bound_bps;
        for it in &p.iterations {
            prop_assert!(it.avg_rate_bps <= bound, "{} > {bound} ({})", it.avg_rate_bps, p.message);
        }
        if p.feasible() {
            // The message says how Algorithm 1 ended.
            prop_assert!(
                p.message.starts_with("converged after")
                    || p.message.starts_with("stopped at N_it")
                    || p.message.starts_with("P4 at iteration")
                    || p.message.starts_with("K = 1"),
                "{}", p.message
            );
            prop_assert!(p.initial.is_some());
            prop_assert!(matches!(
                p.status,
                PlanStatus::Converged | PlanStatus::MaxIterations | PlanStatus::SolverFailed
            ));
            for it in &p.iterations {
                let v = violations(&Problem::from_world(&w), model, &it.waypoints, ObstacleMode::Segments);
                prop_assert!(v.is_empty(), "{:?} ({})", v, p.message);
            }
            for x in p.iterations.windows(2) {
                prop_assert!(x[1].energy_j <= x[0].energy_j * (1.0 + 1e-7));
            }
        } else {
            // Infeasible only when certified; otherwise no feasible start (the paper's rule).
            match p.status {
                PlanStatus::Infeasible => prop_assert!(bound < w.mission.rate_min_bps),
                PlanStatus::NoFeasibleStart => prop_assert!(bound >= w.mission.rate_min_bps),
                _ => prop_assert!(false, "status {:?}", p.status),
            }
            prop_assert_eq!(p.rate_bound_bps, Some(bound));
            // The message says why: no initial path at all, or none meeting r_min.
            prop_assert!(
                p.message.starts_with("no initial path")
                    || p.message.starts_with("infeasible (certified)")
                    || p.message.starts_with("no feasible start"),
                "{}", p.message
            );
            prop_assert!(p.initial.is_none());
            if !p.waypoints.is_empty() {
                let v = violations(&Problem::from_world(&w), model, &p.waypoints, ObstacleMode::Segments);
                prop_assert!(v.iter().all(|s| s.contains("r_min")), "{:?}", v);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]
    /// The default planner (LOS-aware promise on the blended reference, multi-start, phase
    /// one): the rate certificate is at least the promise of every iterate it returns, and
    /// `infeasible` comes with a bound below r_min, `no_feasible_start` with one at or above it.
    #[test]
    fn the_certificate_bounds_every_plan_of_the_default_planner((obs, u, rmin, m) in scenario()) {
        let w = build(obs, u, rmin, m);
        prop_assume!(w.is_some(), "invalid world");
        let w = w.unwrap();
        let problem = Problem::from_world(&w);
        let promise = Promise::los_aware_for(&problem);
        let p = plan(&problem, promise, &PlanOptions::default());
        let bound = rate_certificate(&problem, &promise).bound_bps;
        for it in &p.iterations {
            prop_assert!(it.avg_rate_bps <= bound, "{} > {bound} ({})", it.avg_rate_bps, p.message);
        }
        match p.status {
            PlanStatus::Infeasible => prop_assert!(bound < w.mission.rate_min_bps, "{}", p.message),
            PlanStatus::NoFeasibleStart => prop_assert!(bound >= w.mission.rate_min_bps || p.waypoints.is_empty(), "{}", p.message),
            _ => prop_assert!(p.avg_rate_bps_model >= w.mission.rate_min_bps),
        }
    }
}

//! The time-expanded graph: the pruned ME DP is exact (same optimum as the plain DP), paths
//! are K+1 waypoints from start to goal with clear segments of at most D_max, and the time
//! coarsening of long horizons keeps those properties.
use crate::plan_common;

use irsbot::plan::graph::{segment_clear, TimeGraph};
use irsbot::plan::node_map_rates;
use irsbot::plan::Problem;
use irsbot::world::World;
use plan_common::{edited, paper, world};

fn check_path(w: &World, p: &[irsbot::geometry::Vec2]) {
    assert_eq!(p.len(), w.mission.timeslots + 1);
    assert_eq!(p[0], w.robot.start_m);
    assert_eq!(p[p.len() - 1], w.robot.goal_m);
    for s in p.windows(2) {
        assert!((s[1] - s[0]).norm() <= w.d_max_m() * (1.0 + 1e-9));
        assert!(segment_clear(&Problem::from_world(w), s[0], s[1]));
    }
}

#[test]
fn pruned_me_equals_the_exhaustive_dp() {
    let scaled = edited(&paper(), |f| {
        f.mission.timeslots = 100;
        f.mission.slot_s = 0.3;
    });
    for w in [paper(), world("worlds/regression/corner_cut.toml"), scaled] {
        let mut g = TimeGraph::build(&Problem::from_world(&w)).expect("graph");
        let fast = g.min_energy(&Problem::from_world(&w)).expect("ME");
        let slow = g
            .min_energy_exhaustive(&Problem::from_world(&w))
            .expect("ME");
        let e = |p: &[irsbot::geometry::Vec2]| w.robot.energy.path_energy_j(p, w.mission.slot_s);
        assert!(
            (e(&fast) - e(&slow)).abs() <= 1e-9 * e(&slow),
            "{}: pruned {} vs exhaustive {}",
            w.name,
            e(&fast),
            e(&slow)
        );
        check_path(&w, &fast);
        let mr = g
            .max_rate(&node_map_rates(&Problem::from_world(&w), &g.nodes))
            .expect("MR");
        check_path(&w, &mr);
    }
}

#[test]
fn long_horizons_are_coarsened_and_still_valid() {
    // K = 300 at the paper's deadline: D_max = 0.3 m on a 0.3 m grid; graph steps span
    // several slots, every slot still moves at most D_max along a clear segment.
    let w = edited(&paper(), |f| {
        f.mission.timeslots = 300;
        f.mission.slot_s = 0.1;
        f.planner.graph_resolution_m = 0.3;
    });
    let mut g = TimeGraph::build(&Problem::from_world(&w)).expect("graph");
    assert!(g.steps() < 300);
    assert_eq!(g.step_slots.iter().sum::<usize>(), 300);
    check_path(&w, &g.min_energy(&Problem::from_world(&w)).expect("ME"));
}

#[test]
fn me_walk_is_not_beaten_by_the_straight_line_bound() {
    // φ(L) = c1L²/(KΔt) + c2L with L = ‖q_d − q_s‖ is a lower bound of any walk's motion
    // energy; with no obstacles the ME walk is within the grid's discretisation of it.
    let w = edited(&paper(), |f| f.obstacles.clear());
    let mut g = TimeGraph::build(&Problem::from_world(&w)).expect("graph");
    let p = g.min_energy(&Problem::from_world(&w)).expect("ME");
    let e = w.robot.energy;
    let k = w.mission.timeslots as f64;
    let l = (w.robot.goal_m - w.robot.start_m).norm();
    let bound = e.c1 * l * l / (k * w.mission.slot_s) + e.c2 * l + e.c3 * k * w.mission.slot_s;
    let got = e.path_energy_j(&p, w.mission.slot_s);
    assert!(got >= bound * (1.0 - 1e-12));
    assert!(got <= bound * 1.02, "{got} vs {bound}");
}

#[test]
fn a_fine_grid_is_coarsened_to_keep_memory_bounded() {
    // 0.1 m over 50 × 30 m with D_max = 3 m would need ~4·10⁸ neighbour entries.
    let w = edited(&paper(), |f| f.planner.graph_resolution_m = 0.1);
    let mut g = TimeGraph::build(&Problem::from_world(&w)).expect("graph");
    assert!(g.resolution_m > 0.1);
    g.build_all_edges();
    assert!((g.edge_count() as f64) <= irsbot::plan::graph::MAX_EDGE_ENTRIES);
    let m = plan_common::los_model(&w);
    let p = irsbot::plan::plan(
        &Problem::from_world(&w),
        &m,
        &irsbot::plan::PlanOptions::paper(),
    );
    assert!(p.message.contains("coarsened"), "{}", p.message);
}

//! The time-expanded graph: the pruned ME DP is exact (same optimum as the plain DP), paths
//! are K+1 waypoints from start to goal with clear segments of at most D_max, and the time
//! coarsening of long horizons keeps those properties.
use crate::plan_common;

use irsbot::internals::plan::graph::{segment_clear, TimeGraph};
use irsbot::internals::plan::node_map_rates;
use irsbot::internals::plan::Problem;
use irsbot::internals::world::World;
use plan_common::{edited, paper, world};
use proptest::prelude::*;

fn check_path(w: &World, p: &[irsbot::internals::geometry::Vec2]) {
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
        let e = |p: &[irsbot::internals::geometry::Vec2]| {
            w.robot.energy.path_energy_j(p, w.mission.slot_s)
        };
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

/// ME with MR beside it (`min_energy_beside_max_rate`, what the multi-start planner runs)
/// finds the walks `min_energy` and `max_rate` find one after the other, bit for bit; MR is
/// then cached for its node rates; and when the judge of ME says MR is not needed, it is given
/// up (no node rates), ME unchanged.
#[test]
fn me_beside_mr_finds_the_walks_found_one_after_the_other() {
    let bits = |p: &[irsbot::internals::geometry::Vec2]| -> Vec<(u64, u64)> {
        p.iter().map(|q| (q.x.to_bits(), q.y.to_bits())).collect()
    };
    let scaled = edited(&paper(), |f| {
        f.mission.timeslots = 100;
        f.mission.slot_s = 0.3;
    });
    for w in [paper(), world("worlds/regression/corner_cut.toml"), scaled] {
        let problem = Problem::from_world(&w);
        let rates = |nodes: &[irsbot::internals::geometry::Vec2]| node_map_rates(&problem, nodes);
        let mut one_by_one = TimeGraph::build(&problem).expect("graph");
        let me = one_by_one.min_energy(&problem).expect("ME");
        let node_rate = rates(&one_by_one.nodes);
        let mr = one_by_one.max_rate(&node_rate).expect("MR");

        let mut beside = TimeGraph::build(&problem).expect("graph");
        let (me_beside, judged, found) = beside
            .min_energy_beside_max_rate(&problem, |p| (p.to_vec(), true), rates)
            .expect("ME");
        assert_eq!(bits(&me_beside), bits(&me), "{}: ME", w.name);
        assert_eq!(bits(&judged), bits(&me), "{}: the judge saw ME", w.name);
        let found = found.expect("MR was needed, and found");
        assert_eq!(found, node_rate, "{}: the node rates", w.name);
        assert_eq!(
            bits(&beside.max_rate(&found).expect("MR")),
            bits(&mr),
            "{}: MR",
            w.name
        );
        // The Lagrangian search from both graphs (it reads ME's walk and MR's cache): a
        // feasibility halfway between ME and MR in summed distance from the start.
        let spread = |p: &[irsbot::internals::geometry::Vec2]| -> f64 {
            p.iter().map(|q| (q - p[0]).norm()).sum()
        };
        let half = 0.5 * (spread(&me) + spread(&mr));
        let lag_one = one_by_one.lagrangian_start(&problem, &node_rate, |p| spread(p) >= half, 4);
        let lag_beside = beside.lagrangian_start(&problem, &found, |p| spread(p) >= half, 4);
        assert!(lag_one.is_some(), "{}: the search found a start", w.name);
        assert_eq!(
            lag_one.map(|(p, l)| (bits(&p), l.to_bits())),
            lag_beside.map(|(p, l)| (bits(&p), l.to_bits())),
            "{}: the Lagrangian start",
            w.name
        );

        let mut given_up = TimeGraph::build(&problem).expect("graph");
        let (me_alone, (), none) = given_up
            .min_energy_beside_max_rate(&problem, |_| ((), false), rates)
            .expect("ME");
        assert_eq!(bits(&me_alone), bits(&me), "{}: ME without MR", w.name);
        assert!(none.is_none(), "{}: MR not needed, so not kept", w.name);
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
    assert!((g.edge_count() as f64) <= irsbot::internals::plan::graph::MAX_EDGE_ENTRIES);
    let m = plan_common::los_model(&w);
    let p = irsbot::internals::plan::plan(
        &Problem::from_world(&w),
        m,
        &irsbot::internals::plan::PlanOptions::paper(),
    );
    assert!(p.message.contains("coarsened"), "{}", p.message);
}

/// A 20 × 12 m room without obstacles, AP and IRS on the long walls, K slots of 1 s at
/// `v_max` (so D_max = v_max m), graph grid `h`.
fn open_room(k: usize, v_max: f64, h: f64, start: [f64; 2], goal: [f64; 2]) -> World {
    let base = paper();
    let mut f = base.file().clone();
    f.room.size_m = [20.0, 12.0];
    f.access_point.position_m = [10.0, 12.0];
    f.irs.position_m = [10.0, 0.0];
    f.obstacles.clear();
    f.robot.start_m = start;
    f.robot.goal_m = goal;
    f.robot.v_max_mps = v_max;
    f.mission.timeslots = k as i64;
    f.mission.slot_s = 1.0;
    f.planner.graph_resolution_m = h;
    World::from_parts(f, String::new(), base.source.clone()).expect("open-room world is valid")
}

#[test]
fn coarsening_spreads_every_slot_over_the_graph_steps() {
    // K = 5, D_max = 1 m on a 0.8 m grid: m = ⌈2√2·0.8/1⌉ = 3, so K' = ⌊5/3⌋ = 1 graph step,
    // which must span all 5 slots (5 mod 3 = 2 > ⌊5/3⌋ = 1 once gave it only 4).
    let w = open_room(5, 1.0, 0.8, [5.0, 6.0], [7.5, 6.0]);
    let problem = Problem::from_world(&w);
    let mut g = TimeGraph::build(&problem).expect("graph");
    assert_eq!(g.step_slots, vec![5]);
    let me = g.min_energy(&problem).expect("ME");
    check_path(&w, &me);
    // One step start → goal in 5 equal slots: E = c1L²/(5Δt) + c2L + 5c3Δt.
    let e = w.robot.energy;
    let l = 2.5;
    let want = e.c1 * l * l / 5.0 + e.c2 * l + 5.0 * e.c3;
    let got = e.path_energy_j(&me, 1.0);
    assert!((got - want).abs() <= 1e-12 * want, "{got} vs {want}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Whatever the coarsening, the graph steps cover exactly the K slots (each at least m)
    /// and ME and MR expand to K+1 waypoints, every slot moving at most D_max.
    #[test]
    fn coarsened_walks_cover_every_slot(
        // Small K and coarse grids (u near 1: m = 3) often: K = 5, m = 3 is where the first
        // coarsening dropped a slot.
        k in prop_oneof![1usize..=8, 1usize..=40],
        v_max in 0.3..3.0f64,
        u in prop_oneof![0.0..1.0f64, 0.75..1.0f64],
        s in (0.0..1.0f64, 0.0..1.0f64),
        dir in 0.0..std::f64::consts::TAU,
        frac in 0.0..1.0f64,
    ) {
        let d_max = v_max; // slot_s = 1 s
        let h = 0.3 + u * (d_max - 0.3);
        let start = [1.0 + s.0 * 18.0, 1.0 + s.1 * 10.0];
        // ≤ K·D_max/4 ≤ K'·m·D_max/2: an obstacle-free walk exists in K' graph steps.
        let dist = frac * k as f64 * d_max / 4.0;
        let goal = [
            (start[0] + dist * dir.cos()).clamp(1.0, 19.0),
            (start[1] + dist * dir.sin()).clamp(1.0, 11.0),
        ];
        let w = open_room(k, v_max, h, start, goal);
        let problem = Problem::from_world(&w);
        let mut g = TimeGraph::build(&problem).expect("graph");
        prop_assert_eq!(g.step_slots.iter().sum::<usize>(), k);
        let lo = *g.step_slots.iter().min().unwrap();
        let hi = *g.step_slots.iter().max().unwrap();
        prop_assert!(hi - lo <= 1, "{:?}", g.step_slots);
        prop_assert!(lo as f64 * d_max >= g.step_reach_m * (1.0 - 1e-12), "{:?}", g.step_slots);
        let me = g.min_energy(&problem).expect("ME");
        check_path(&w, &me);
        let mr = g.max_rate(&node_map_rates(&problem, &g.nodes)).expect("MR");
        check_path(&w, &mr);
    }
}

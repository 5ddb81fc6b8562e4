//! Infeasibility certificates (issue 19 item 1): `infeasible` only when the rate certificate —
//! an upper bound on the promised average of every path — is below r_min; the bound is tight
//! where the set of paths is one straight line; phase one finds a plan the graph missed.

use irsbot::internals::plan::phase_one::phase_one;
use irsbot::internals::plan::{
    plan, rate_certificate, PathAverage, PlanOptions, PlanStatus, Problem, Promise,
};

use super::plan_common::{edited, world_with as world};

/// The literal world at 2 Gbit/s is certified infeasible for every M, with a bound below
/// 2 Gbit/s and no lower than the best plan's rate: the plan the planner returns at r_min just
/// below the best start's rate (1.64 Gbit/s, feasible) promises less than the bound.
#[test]
fn the_literal_world_at_2_gbps_is_certified_infeasible_for_every_m() {
    let feasible = {
        let w = world("worlds/paper.toml", 64, 1.64);
        let p = plan(
            &Problem::from_world(&w),
            Promise::los_aware_for(&Problem::from_world(&w)),
            &PlanOptions::default(),
        );
        assert!(p.feasible(), "{}", p.message);
        p.avg_rate_bps_model
    };
    for m in [0, 16, 64, 128, 256] {
        let w = world("worlds/paper.toml", m, 2.0);
        let problem = Problem::from_world(&w);
        let p = plan(
            &problem,
            Promise::los_aware_for(&problem),
            &PlanOptions::default(),
        );
        assert_eq!(p.status, PlanStatus::Infeasible, "M = {m}: {}", p.message);
        assert!(
            p.message.starts_with("infeasible (certified)"),
            "{}",
            p.message
        );
        let bound = p.rate_bound_bps.expect("a bound");
        assert!(bound < 2e9, "M = {m}: {bound}");
        assert!(
            bound >= p.avg_rate_bps_model,
            "M = {m}: below the best start"
        );
        if m == 64 {
            assert!(
                bound >= feasible,
                "M = 64: {bound} < a feasible plan's {feasible}"
            );
            let cert = rate_certificate(&problem, &Promise::los_aware_for(&problem));
            assert_eq!(cert.bound_bps, bound);
            eprintln!("paper M = 64: bound {bound:.6e} bit/s in {:.1} ms", cert.ms);
        }
    }
}

/// A world where every path is the straight start–goal line at v_max (|g − s| = K·D_max, no
/// obstacles): the reachable set of each sample is a lens of half-width √(2ρδ) around the
/// line's point, δ the checks' slack (D_max·K·10⁻⁶ + 2·10⁻⁵ m ≈ 2.3·10⁻⁵ m here, ρ ≤ 10·2 m),
/// so ≤ 3 cm; the rate's relative slope is at most 2μ/d_a ≤ 2·2/4.5 per metre across it
/// (d_a ≥ the AP's height above the antenna, 4.5 m), ≤ 2.7%, and the branch and bound's gap
/// is 10⁻⁴. Measured: 0.01% above the plan's promise.
#[test]
fn the_bound_is_tight_when_the_only_path_is_a_straight_line_at_v_max() {
    let base = world("worlds/paper.toml", 64, 0.5);
    let w = edited(&base, |f| {
        f.obstacles.clear();
        f.mission.timeslots = 10;
        f.robot.v_max_mps = 2.0;
        f.robot.start_m = [4.25, 22.25];
        f.robot.goal_m = [24.25, 22.25];
    });
    let problem = Problem::from_world(&w);
    let promise = Promise::los_aware_for(&problem);
    let p = plan(&problem, promise, &PlanOptions::default());
    assert!(p.feasible(), "{}", p.message);
    let cert = rate_certificate(&problem, &promise);
    let rate = p.avg_rate_bps_model;
    let rel = cert.bound_bps / rate - 1.0;
    eprintln!(
        "straight line: plan {rate:.6e} bit/s, bound {:.6e} bit/s (+{:.4}%), {:.1} ms",
        cert.bound_bps,
        100.0 * rel,
        cert.ms
    );
    assert!(
        rel >= 0.0,
        "the bound {} is below the plan's {rate}",
        cert.bound_bps
    );
    assert!(rel <= 0.027, "+{rel}");
}

/// The paper world at 1.65 Gbit/s: no graph start meets it (MR promises 1.644 Gbit/s), the
/// certificate allows more (1.76 Gbit/s), and phase one raises MR above r_min; the energy SCO
/// then runs from there and the plan is feasible.
#[test]
fn phase_one_finds_the_plan_the_graph_missed() {
    let w = world("worlds/paper.toml", 64, 1.65);
    let problem = Problem::from_world(&w);
    let promise = Promise::los_aware_for(&problem);
    let opts = PlanOptions::default();
    let p = plan(&problem, promise, &opts);
    assert!(p.starts.iter().all(|s| !s.feasible), "a start met r_min");
    assert!(p.feasible(), "{}", p.message);
    assert!(p.message.starts_with("phase one from MR"), "{}", p.message);
    assert!(p.avg_rate_bps_model >= w.mission.rate_min_bps);
    let bound = p.rate_bound_bps.expect("the certificate was computed");
    assert!(bound >= p.avg_rate_bps_model, "{bound}");
    // Phase one alone, from MR: it meets r_min and never lowers the score.
    let mr = p.mr_path.clone().expect("MR");
    let one = phase_one(&problem, &promise, &opts, &mr);
    let before = PathAverage::promised(&problem, &promise).bps(&mr);
    assert!(one.meets && one.score_bps >= before, "{one:?}");
    eprintln!(
        "phase one: {} solves, {} accepted, {:.4e} -> {:.4e} bit/s in {:.1} ms",
        one.solves, one.accepted, before, one.score_bps, one.ms
    );
}

/// The paper's rule runs no phase one: where the certificate does not prove infeasibility its
/// plan is `no_feasible_start`, with the bound.
#[test]
fn the_paper_rule_reports_no_feasible_start_unless_certified() {
    let w = world("worlds/paper.toml", 64, 1.7);
    let problem = Problem::from_world(&w);
    let promise = Promise::los_aware_for(&problem);
    let opts = PlanOptions {
        starts: irsbot::internals::plan::Starts::Paper,
        ..PlanOptions::default()
    };
    let p = plan(&problem, promise, &opts);
    assert_eq!(p.status, PlanStatus::NoFeasibleStart, "{}", p.message);
    assert!(!p.feasible());
    let bound = p.rate_bound_bps.expect("bound");
    assert!(bound >= w.mission.rate_min_bps, "{bound}");
    assert!(p.message.contains("not proven infeasible"), "{}", p.message);
    let json = serde_json::to_value(&p).expect("json");
    assert_eq!(json["status"], "no_feasible_start");
}

/// Phase one stops once its pace cannot close the gap (the stall stop), short of its solve
/// budget and with the verdict "not proven infeasible": the calibrated world at 2.5 Gbit/s
/// (M = 64) with the chance constraint at P' = 0.969 (`--qos-confidence 0.95`'s), where no
/// start meets r_min and MR's score, 2.4757 Gbit/s, rose by 0.0071 Gbit/s in 30 solves
/// without the stop (by 0.0070 in 11 with it).
#[test]
fn phase_one_stops_when_its_pace_cannot_reach_r_min() {
    use irsbot::internals::plan::phase_one::{PHASE_ONE_SOLVES, STALL_WINDOW};
    let w = world("worlds/paper-calibrated.toml", 64, 2.5);
    let problem = Problem::from_world(&w);
    let promise = Promise::los_aware_for(&problem);
    let opts = PlanOptions {
        chance_confidence: Some(irsbot::internals::stats::Confidence::new(0.969).unwrap()),
        ..PlanOptions::default()
    };
    let p = plan(&problem, promise, &opts);
    assert_eq!(p.status, PlanStatus::NoFeasibleStart, "{}", p.message);
    assert!(
        p.message.contains("(stalled: its last 8 solves gained"),
        "{}",
        p.message
    );
    assert!(p.message.contains("not proven infeasible"), "{}", p.message);
    let mr = p.mr_path.clone().expect("MR");
    let one = phase_one(&problem, &promise, &opts, &mr);
    let why = one.stalled.as_deref().expect("phase one stalled");
    assert!(!one.meets, "{why}");
    assert!(
        (STALL_WINDOW..PHASE_ONE_SOLVES).contains(&one.solves),
        "{} solves: {why}",
        one.solves
    );
    // Every accepted step keeps P3 but r_min, and raises the score.
    let rest = irsbot::internals::plan::violations(&problem, promise, &one.path, opts.obstacles);
    assert!(
        rest.iter().all(|v| v.starts_with("promised average rate")),
        "{rest:?}"
    );
    assert!(one.accepted >= 1, "{why}");
}

/// Phase one solves the step a rejection leads to beside the current one when a core is idle
/// (`Planner::phase_one`): the same phase one, bit for bit, as one thread that never does.
/// The calibrated world at 2.5 Gbit/s with the chance constraint rejects most of its steps
/// (9 of 11 there), so the solves made ahead are used; the paper world at 1.65 Gbit/s accepts
/// its one step, so the solve made ahead is dropped. Each is run in a pool of one thread and in one of two, and the plan's own phase
/// one (run beside the certificate) ends on the same path.
#[test]
fn phase_one_is_the_same_with_its_solves_made_ahead() {
    let cases = [
        ("worlds/paper-calibrated.toml", 2.5, Some(0.969)),
        ("worlds/paper.toml", 1.65, None),
    ];
    for (file, r_min, confidence) in cases {
        let w = world(file, 64, r_min);
        let problem = Problem::from_world(&w);
        let promise = Promise::los_aware_for(&problem);
        let opts = PlanOptions {
            chance_confidence: confidence
                .map(|c| irsbot::internals::stats::Confidence::new(c).unwrap()),
            ..PlanOptions::default()
        };
        let p = plan(&problem, promise, &opts);
        let mr = p.mr_path.clone().expect("MR");
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool")
                .install(|| phase_one(&problem, &promise, &opts, &mr))
        };
        let (one, two) = (run(1), run(2));
        let bits = |o: &irsbot::internals::plan::phase_one::PhaseOne| {
            let xy: Vec<(u64, u64)> = o
                .path
                .iter()
                .map(|q| (q.x.to_bits(), q.y.to_bits()))
                .collect();
            (
                xy,
                o.score_bps.to_bits(),
                o.solves,
                o.accepted,
                o.meets,
                o.stalled.clone(),
            )
        };
        assert_eq!(bits(&one), bits(&two), "{file} at {r_min} Gbit/s");
        if confidence.is_some() {
            assert!(one.solves >= one.accepted + 2, "{file}: {one:?}");
        }
        // The plan's phase one started from MR too: the same solves and accepted steps.
        let said = format!("({} P4 solve(s), {} accepted)", one.solves, one.accepted);
        assert!(
            p.message.contains(&said),
            "{file}: {said} not in {}",
            p.message
        );
    }
}

//! Issue 21: the verification's draws made while the plan is solved, the re-solve's last
//! time integral left unjudged, and re-solves that start at the P′ of the plan in force.

use std::path::Path;

use irsbot::internals::geometry::Vec2;
use irsbot::internals::plan::promise::integration_nodes;
use irsbot::internals::plan::{plan, PlanOptions, Problem, Promise};
use irsbot::internals::qos::{
    raise_for_time_integral, verification_blocks, verify_chance, verify_chance_ahead,
    verify_subsamples, DrawsAhead, QosOptions, RaiseRounds, MAX_DRAWS_AHEAD,
};
use irsbot::internals::stats::Confidence;
use irsbot::internals::world::World;
use proptest::prelude::*;

/// The paper world with `radio.coherence_s = coherence_s` (slot 1 s, K = 30).
fn paper_with_coherence(coherence_s: f64) -> World {
    let text = std::fs::read_to_string("worlds/paper.toml").expect("paper world");
    let text = text.replace(
        "irs_ap_reference_loss_db = 68.0",
        &format!("irs_ap_reference_loss_db = 68.0\ncoherence_s = {coherence_s}"),
    );
    World::from_str_named(&text, Path::new("paper-coherence.toml")).expect("valid")
}

/// `k + 1` waypoints evenly along the problem's start–goal line.
fn straight(problem: &Problem, goal: Vec2, k: usize) -> Vec<Vec2> {
    let a = problem.robot.start_m;
    (0..=k)
        .map(|i| a + (goal - a) * (i as f64 / k as f64))
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// The block count the draws are made for before any path exists is the one the
    /// verification finds on the path's nodes (min to max block), for any K, slot length,
    /// coherence time and time origin (a re-solve's problem starts later in the episode):
    /// otherwise the draws made ahead would never serve.
    #[test]
    fn the_predicted_block_count_is_the_verifications(
        k in 1usize..60,
        slot_s in 0.01f64..2.0,
        coherence_s in 0.05f64..8.0,
        origin_slots in 0usize..40,
    ) {
        let w = paper_with_coherence(1.0);
        let mut problem = Problem::from_world(&w);
        problem.mission.timeslots = k;
        problem.mission.slot_s = slot_s;
        problem.radio.coherence_s = coherence_s;
        problem.time_origin_s = origin_slots as f64 * slot_s;
        let promise = Promise::los_aware_for(&problem);
        let nodes = integration_nodes(
            &problem.env,
            &straight(&problem, w.robot.goal_m, k),
            verify_subsamples(slot_s),
            promise.blend.as_ref(),
            problem.fading_blocks(),
        );
        let lo = nodes.iter().map(|n| n.block).min().expect("nodes");
        let hi = nodes.iter().map(|n| n.block).max().expect("nodes");
        prop_assert_eq!(verification_blocks(&problem), hi - lo + 1);
    }
}

/// A verification with its draws made ahead is the verification without them, field for
/// field: with all trials ahead, with more trials than [`MAX_DRAWS_AHEAD`] lets it make
/// ahead (the rest drawn from where those end), and with draws made for another seed or
/// another problem (not used). The path dips in and out of shadows, so the count is neither
/// 0 nor all the trials and a draw out of place would move it.
#[test]
fn draws_made_ahead_give_the_verification_bit_for_bit() {
    let w = paper_with_coherence(1.0);
    let problem = Problem::from_world(&w);
    let promise = Promise::los_aware_for(&problem);
    let p = plan(&problem, promise, &PlanOptions::default());
    assert!(p.feasible(), "{}", p.message);
    let seed = 0x5eed_a4ea;
    let blocks = verification_blocks(&problem);
    // More trials than fit ahead: the first ⌊2^20 / blocks⌋ ahead, the rest continued.
    let over = MAX_DRAWS_AHEAD / blocks + 37;
    for trials in [1000, over] {
        let plain = verify_chance(&problem, &promise, &p.waypoints, trials, seed, 0.97);
        assert!(
            plain.successes > 0 && plain.successes < trials,
            "{trials} trials: {} met, a count no draw could move",
            plain.successes
        );
        let ahead = DrawsAhead::draw(&problem, trials, seed);
        let with = |a: DrawsAhead| {
            verify_chance_ahead(
                &problem,
                &promise,
                &p.waypoints,
                trials,
                seed,
                0.97,
                Some(a),
            )
        };
        assert_eq!(with(ahead), plain, "{trials} trials, draws ahead");
        let other_seed = DrawsAhead::draw(&problem, trials, seed ^ 1);
        assert_eq!(
            with(other_seed),
            plain,
            "{trials} trials, another seed's draws"
        );
        let shorter = problem.remaining(problem.robot.start_m, Vec2::zeros(), 20, 0.0);
        let other_blocks = DrawsAhead::draw(&shorter, trials, seed);
        assert_eq!(
            with(other_blocks),
            plain,
            "{trials} trials, another K's draws"
        );
    }
}

/// Not judging the last allowed re-solve's time integral (the re-solves of an episode) gives
/// the plan and P′ of judging it: on the coherence-5 s world the first plan falls short, one
/// re-solve at a raised P′ is made, and only the stop message differs.
#[test]
fn the_unjudged_last_round_leaves_plan_and_p_prime_alone() {
    let w = paper_with_coherence(5.0);
    let problem = Problem::from_world(&w);
    let promise = Promise::los_aware_for(&problem);
    let target = Confidence::new(0.95).unwrap().for_resolves();
    let opts = PlanOptions {
        chance_confidence: Some(target),
        ..PlanOptions::default()
    };
    let first = plan(&problem, promise, &opts);
    assert!(first.feasible(), "{}", first.message);
    let run = |judge_last: bool| {
        let rounds = RaiseRounds {
            first_at: target,
            max_rounds: 1,
            judge_last,
        };
        raise_for_time_integral(&problem, &promise, &opts, target, first.clone(), rounds)
    };
    let (judged, unjudged) = (run(true), run(false));
    assert_eq!(judged.rounds, 1, "no raise was needed: {}", judged.stop);
    assert_eq!(unjudged.rounds, 1);
    assert_eq!(judged.plan.waypoints, unjudged.plan.waypoints);
    assert_eq!(judged.planned_for, unjudged.planned_for);
    assert_eq!(judged.first_z, unjudged.first_z);
    assert!(
        judged.planned_for > target,
        "P′ {:?} was not raised",
        judged.planned_for
    );
    assert!(unjudged.stop.contains("not judged"), "{}", unjudged.stop);
}

/// A replanner starts its first re-solve as far above its own target, in z, as the initial
/// plan was raised above its own: on the coherence-5 s world the plan is raised (P′ above the
/// verification's 0.969), and the first re-solve, at boundary 10 on budget, is planned for
/// exactly Φ(Φ⁻¹(0.9625) + that raise) (its time integral passes there, so no round follows).
/// Starting at the re-solves' target instead, it is planned for the target or for a raise from
/// it, which is not that value.
#[test]
fn a_resolve_starts_as_far_above_its_target_as_the_plan_in_force() {
    use irsbot::internals::sim::{Replanner, SlotState};
    use irsbot::internals::stats::{normal_cdf, normal_quantile};
    use irsbot::pipeline::{PlanStage, RadioStage, ReplanMode, ReplanPolicy};
    let w = paper_with_coherence(5.0);
    let opts = PlanOptions::default();
    let radio = RadioStage::build_for(&w, opts.rate_model, false);
    let p = Confidence::new(0.95).unwrap();
    let qos = QosOptions {
        confidence: Some(p),
        ..QosOptions::default()
    };
    let stage = PlanStage::build(&w, &radio, &opts, &qos);
    let v = stage.qos_plan.verification.as_ref().expect("verified");
    let own = p.verified(v.trials).expect("certifiable").get();
    let raise = normal_quantile(v.planned_for) - normal_quantile(own);
    assert!(
        raise > 0.0,
        "the plan's P′ {} was not raised above {own}",
        v.planned_for
    );
    let start = normal_cdf(normal_quantile(p.for_resolves().get()) + raise);
    let wps = stage.plan().waypoints.clone();
    let dt = w.mission.slot_s;
    let state = |k: usize| SlotState {
        k,
        t_s: k as f64 * dt,
        position: wps[k],
        deviation_m: 0.0,
        velocity: (wps[k + 1] - wps[k]) / dt,
        bits_delivered: w.mission.rate_min_bps * k as f64 * dt,
        waypoints: &wps,
    };
    let resolved_for = |mut r: irsbot::pipeline::RecedingHorizon| {
        let rec = r.replan(&state(10)).expect("a slot re-solve").record;
        rec.planned_for.expect("planned for")
    };
    let carried = resolved_for(stage.receding(ReplanPolicy::mode(ReplanMode::Slot)));
    assert!(
        (carried - start).abs() <= 1e-12,
        "the re-solve was planned for {carried}, not the carried start {start}"
    );
    let fresh = resolved_for(
        stage
            .receding(ReplanPolicy::mode(ReplanMode::Slot))
            .starting_at(0.0),
    );
    assert!(
        (fresh - start).abs() > 1e-6,
        "started at the target the re-solve also ended at {fresh}"
    );
}

/// The tail's resolution is the empirical fraction's standard error σ = √(p(1 − p)/n) carried
/// to z by Φ⁻¹'s derivative 1/φ(z): a central difference of Φ⁻¹ over ± σ agrees with it up to
/// the difference's own error, σ²·(Φ⁻¹)‴/(6·(Φ⁻¹)′) = σ²(1 + 2z²)/(6φ(z)²) relative (1.4e-3 at
/// p = 0.99), allowed twice. The normal tail's z has no sampling noise of its own.
#[test]
fn the_tail_resolution_is_the_standard_error_carried_to_z() {
    use irsbot::internals::plan::chance::{ChanceTail, EMPIRICAL_EPISODES};
    use irsbot::internals::qos::tail_resolution_z;
    use irsbot::internals::stats::normal_quantile;
    for p in [0.9, 0.95, 0.969, 0.99, 0.998] {
        let se = (p * (1.0 - p) / EMPIRICAL_EPISODES as f64).sqrt();
        let fd = 0.5 * (normal_quantile(p + se) - normal_quantile(p - se));
        let r = tail_resolution_z(ChanceTail::Empirical, p);
        let z = normal_quantile(p);
        let phi = (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
        let rel = se * se * (1.0 + 2.0 * z * z) / (6.0 * phi * phi);
        assert!(
            (r - fd).abs() <= 2.0 * rel * fd + 1e-9,
            "p = {p}: {r} against {fd}"
        );
        assert_eq!(tail_resolution_z(ChanceTail::Normal, p), 0.0);
    }
}

/// The default plan of the paper world (`--qos-confidence 0.95`) stops raising P′ once its
/// time integral's z is within the tail's resolution of z′, after one re-solve (it made three,
/// closing z from 1.857 to 1.865 of 1.866, each round dearer), and its verification holds.
#[test]
fn the_default_plan_stops_raising_within_the_tails_resolution() {
    let w = paper_with_coherence(1.0);
    let problem = Problem::from_world(&w);
    let promise = Promise::los_aware_for(&problem);
    let q = QosOptions {
        confidence: Some(Confidence::new(0.95).unwrap()),
        ..QosOptions::default()
    };
    let qp = irsbot::internals::qos::plan_with_qos(&problem, promise, &PlanOptions::default(), &q);
    let m = &qp.plan.message;
    assert!(m.contains("after 1 re-solve(s)"), "{m}");
    assert!(m.contains("within the tail's standard error"), "{m}");
    assert!(qp.qos_held(), "{m}");
}

/// The planner's spare work changes nothing in the plan, and gets what it is promised: on the
/// paper world at K = 30 and K = 100 (two feasible starts, the Lagrangian run the winner) the
/// plan with spare work is the plan without, bit for bit; every piece of the work runs, once;
/// and a path handed to it, when one is (only the Lagrangian run hands its path on, when it
/// ends first: timing decides here; `qos::raise`'s unit tests force it on one thread), is the
/// plan's final path, polish included, and its work is not made futile by the losing run.
#[test]
fn spare_work_changes_no_plan_and_is_handed_the_plans_path() {
    use irsbot::internals::cancel::CancelToken;
    use irsbot::internals::plan::{plan_with_spare, Initial, Spare, SpareCall, SpareItem};
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;
    type Bits = Vec<(u64, u64)>;
    let bits = |p: &[Vec2]| -> Bits { p.iter().map(|q| (q.x.to_bits(), q.y.to_bits())).collect() };
    for world in ["worlds/paper.toml", "benches/worlds/paper-k100.toml"] {
        let w = World::from_file(world).expect("shipped world");
        let problem = Problem::from_world(&w);
        let promise = Promise::los_aware_for(&problem);
        let opts = PlanOptions {
            chance_confidence: Some(Confidence::new(0.97).unwrap()),
            ..PlanOptions::default()
        };
        let handed: Mutex<Vec<(Bits, CancelToken)>> = Mutex::new(Vec::new());
        let second = AtomicUsize::new(0);
        let record = |c: SpareCall<'_>| {
            if let Some(p) = c.path {
                handed.lock().unwrap().push((bits(p), c.futile.clone()));
            }
        };
        let count = |_: SpareCall<'_>| {
            second.fetch_add(1, Ordering::SeqCst);
        };
        let items: [SpareItem<'_>; 2] = [&record, &count];
        let spare = Spare::new(&items);
        let with = plan_with_spare(&problem, promise, &opts, &spare);
        let without = plan(&problem, promise, &opts);
        assert_eq!(with.initial, Some(Initial::Lagrangian), "{world}");
        assert_eq!(bits(&with.waypoints), bits(&without.waypoints), "{world}");
        assert_eq!(with.message, without.message, "{world}");
        let e = |p: &irsbot::internals::plan::Plan| -> Vec<u64> {
            p.iterations.iter().map(|i| i.energy_j.to_bits()).collect()
        };
        assert_eq!(e(&with), e(&without), "{world}");
        assert!(spare.claimed(), "{world}: a piece never ran");
        assert_eq!(second.load(Ordering::SeqCst), 1, "{world}");
        for (path, futile) in handed.into_inner().unwrap() {
            assert_eq!(path, bits(&with.waypoints), "{world}: not the plan's path");
            // Judged after the plan returned: MR, which lost, must not have raised it.
            assert!(
                !futile.is_cancelled(),
                "{world}: the winner's work made futile"
            );
        }
    }
}

/// The plan stage's mean-rate figure is the chance-constrained plan's own (computed once, in
/// `plan_chance_constrained`), the same bits as computing it anew at the final waypoints; and
/// under the paper's margin search, where the QoS reports another figure, it is computed.
#[test]
fn the_stage_mean_rate_is_the_figure_of_its_final_waypoints() {
    use irsbot::internals::qos::mean_rate_like_promise_bps;
    use irsbot::pipeline::{PlanStage, RadioStage};
    let w = World::from_file(Path::new("worlds/paper.toml")).expect("paper world");
    let chance = QosOptions {
        confidence: Some(Confidence::new(0.95).unwrap()),
        ..QosOptions::default()
    };
    for (opts, qos) in [
        (PlanOptions::default(), chance),
        (PlanOptions::paper(), QosOptions::default()),
    ] {
        let radio = RadioStage::build_for(&w, opts.rate_model, false);
        let stage = PlanStage::build(&w, &radio, &opts, &qos);
        let wps = &stage.qos_plan.plan.waypoints;
        assert!(!wps.is_empty(), "{}", stage.qos_plan.plan.message);
        let anew = mean_rate_like_promise_bps(&stage.problem.env, &stage.promise, wps);
        assert_eq!(
            stage.mean_rate_bps.to_bits(),
            anew.to_bits(),
            "{:?}",
            opts.rate_model
        );
        assert_eq!(
            stage.qos_plan.mean_rate_like_promise_bps.is_some(),
            qos.confidence.is_some(),
            "{:?}",
            opts.rate_model
        );
    }
}

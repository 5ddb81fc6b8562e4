//! The QoS margin search of `qos::plan_with_qos` (`--qos map`): the plan at target r_min
//! fails on the mean map, so δ is doubled from 5 Mbit/s until a plan passes, then bisected
//! down to the 5 Mbit/s tolerance; when the planner turns infeasible before any margin passes,
//! the bracket between the last feasible margin and the first infeasible one is searched and,
//! with no pass there either, the result is infeasible with the closest plan kept.
//!
//! The paper's planner on the paper world (its fitted model promises more than the mean map
//! gives, DESIGN §3.8) exercises both: r_min = 1.5 Gbit/s finds a margin, 1.75 does not.
//!
//! What follows from the search's definition: every margin tried is an integer multiple of
//! 5 Mbit/s (doublings of 5 Mbit/s, then midpoints of brackets whose ends are such multiples,
//! stopping at width 5 Mbit/s); the plan kept is the planner's plan at target r_min + δ; and
//! with δ ∈ (5·2^(j−1), 5·2^j] Mbit/s (the first doubling j that passed or was infeasible),
//! 1 + (j + 1) + (j − 1) = 2j + 1 plans are computed when the bisection never passes early.

use std::process::Command;

use irsbot::internals::plan::{PlanOptions, PlanStatus};
use irsbot::internals::qos::{QosMode, QosOptions};
use irsbot::internals::rate_model::RateModelKind;
use irsbot::internals::world::{Overrides, World};
use irsbot::pipeline::{PlanStage, RadioStage};
use serde_json::Value;

const STEP_BPS: f64 = 5e6;

/// The Monte Carlo error allowed between the search's verdict (the mean rate over a pool of
/// 4096 fading draws) and the exact map: 4 standard errors, σ_r ≤ 300 Mbit/s per draw
/// (the `qos` module doc: a few hundred Mbit/s), 4·300/√4096 = 18.75 Mbit/s.
const MC_BPS: f64 = 4.0 * 300e6 / 64.0;

fn plan_json(args: &[&str]) -> Value {
    let out = Command::new(env!("CARGO_BIN_EXE_irsbot"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["plan", "worlds/paper.toml", "--json"])
        .args([
            "--rate-model",
            "paper",
            "--starts",
            "paper",
            "--energy-model",
            "paper",
        ])
        .args(args)
        // The mean-only plan unless the case asks for a confidence (the CLI's default is 0.95).
        .args(if args.contains(&"--qos-confidence") {
            &[][..]
        } else {
            &["--qos-confidence", "off"][..]
        })
        .output()
        .expect("runs irsbot");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k}: {}", v[k]))
}

/// δ as a count of 5 Mbit/s steps (it must be one).
fn steps(delta_bps: f64) -> u64 {
    let n = (delta_bps / STEP_BPS).round();
    assert!(
        (delta_bps - n * STEP_BPS).abs() <= 1e-6,
        "margin {delta_bps} bit/s is not a multiple of 5 Mbit/s"
    );
    n as u64
}

#[test]
fn qos_map_finds_the_margin_that_holds_on_the_map() {
    let r_min = 1.5e9;
    // The paper's promise alone: r_min by the fitted model, well short on the mean map.
    let model = plan_json(&["--rmin-gbps", "1.5"]);
    assert_eq!(model["qos"], "model");
    assert_eq!(f(&model, "qos_margin_bps"), 0.0);
    assert!(f(&model, "avg_rate_bps_model") >= r_min * (1.0 - 1e-6));
    assert!(
        f(&model, "avg_rate_bps_map_integral") < r_min - MC_BPS,
        "the model's plan already holds on the map: nothing to search"
    );

    let map = plan_json(&["--rmin-gbps", "1.5", "--qos", "map"]);
    assert_eq!(map["qos"], "map");
    assert_eq!(map["feasible"], true);
    let delta = f(&map, "qos_margin_bps");
    assert!(steps(delta) >= 1, "margin {delta}");
    // The plan keeps its target by the model, and r_min on the map (within the pool's error).
    assert!(f(&map, "avg_rate_bps_model") >= (r_min + delta) * (1.0 - 1e-6));
    let on_map = f(&map, "avg_rate_bps_map_integral");
    assert!(on_map >= r_min - MC_BPS, "map {on_map} bit/s");
    assert!(map["message"]
        .as_str()
        .unwrap()
        .contains(&format!("QoS map: margin {:.3} Gbit/s", delta / 1e9)));

    // It is the planner's plan for r_min + δ, waypoint for waypoint.
    let target = format!("{}", (r_min + delta) / 1e9);
    let again = plan_json(&["--rmin-gbps", &target]);
    assert_eq!(again["feasible"], true);
    assert_eq!(again["waypoints"], map["waypoints"]);
}

#[test]
fn an_infeasible_bracket_without_a_pass_gives_an_infeasible_plan() {
    let base = World::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/paper.toml")).unwrap();
    let at = |gbps: f64| {
        base.with_overrides(&Overrides {
            rate_min_gbps: Some(gbps),
            ..Default::default()
        })
        .unwrap()
    };
    let w = at(1.75);
    let r_min = w.mission.rate_min_bps;
    let opts = PlanOptions::paper();
    let radio = RadioStage::build_for(&w, RateModelKind::Paper, false);
    let map = QosOptions {
        mode: QosMode::Map,
        ..QosOptions::default()
    };
    let stage = PlanStage::build(&w, &radio, &opts, &map);
    let q = &stage.qos_plan;
    assert!(!q.qos_held() && !q.plan.feasible());
    // Not proven infeasible: no margin was found, which proves nothing about every path.
    assert_eq!(q.plan.status, PlanStatus::NoFeasibleStart);
    assert!(
        q.plan.message.contains("no margin meets it"),
        "{}",
        q.plan.message
    );
    // The closest plan misses r_min on the mean rate (that is why it was not taken).
    assert!(q.mean_rate_bps < r_min, "{}", q.mean_rate_bps);

    // δ kept: the largest feasible margin tried, in [5·2^(j−1), 5·2^j) Mbit/s where 5·2^j was
    // the first infeasible doubling.
    let n = steps(q.margin_bps);
    assert!(
        n >= 1,
        "the plan at r_min itself failed: the bracket was never searched"
    );
    let j = n.ilog2() + 1;
    assert_eq!(q.plans_computed, 2 * j as usize + 1, "δ = {n}·5 Mbit/s");

    // The margins that bound the bracket, planned on their own: r_min + δ is feasible and is
    // the plan kept; r_min + 5·2^j Mbit/s is infeasible.
    let model = QosOptions::default();
    let plain = |delta: f64| {
        let w = at((r_min + delta) / 1e9);
        PlanStage::build(&w, &radio, &opts, &model).qos_plan.plan
    };
    let kept = plain(q.margin_bps);
    assert!(kept.feasible());
    assert_eq!(kept.waypoints, q.plan.waypoints);
    let up = STEP_BPS * f64::from(1u32 << j);
    assert!(!plain(up).feasible(), "r_min + {up} bit/s");
}

/// The paper model's `--qos-confidence` judged like the LOS-aware plan (issue 19 §6): the
/// margin is tuned until the search's own pool estimate reaches P′ = verified_confidence(P)
/// (0.969 for 0.95 and 1000 trials), and the plan is then verified on 1000 draws independent
/// of that pool along the blended reference the robot drives (the count is exactly that of
/// `verify_chance` there, with its own seed); the QoS holds only when the Clopper–Pearson
/// bound of that count reaches P. With 50 trials 0.95 cannot be certified (50 of 50 give
/// 0.05^(1/50) = 0.9418): the plan is still made, but it does not hold and says why.
#[test]
fn the_paper_models_confidence_is_verified_on_independent_draws_along_the_driven_path() {
    use irsbot::internals::plan::Promise;
    use irsbot::internals::qos::{verified_confidence, verify_chance, VERIFY_SEED};
    use irsbot::internals::stats::{clopper_pearson_lower_bound, Confidence};
    let w = World::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/paper.toml"))
        .unwrap()
        .with_overrides(&Overrides {
            irs_elements: Some(64),
            rate_min_gbps: Some(1.5),
            ..Default::default()
        })
        .unwrap();
    let opts = PlanOptions::paper();
    let radio = RadioStage::build_for(&w, RateModelKind::Paper, false);
    let asked = |trials: usize| QosOptions {
        confidence: Some(Confidence::new(0.95).unwrap()),
        trials,
        ..QosOptions::default()
    };
    let stage = PlanStage::build(&w, &radio, &opts, &asked(1000));
    let q = &stage.qos_plan;
    assert!(q.plan.feasible(), "{}", q.plan.message);
    let v = q.verification.expect("verified");
    let p_prime = verified_confidence(0.95, 1000).unwrap();
    assert_eq!(v.planned_for, p_prime);
    assert!(q.success_estimate.unwrap() >= p_prime);
    let problem = &stage.problem;
    assert!(problem.reference_blend.is_some());
    let driven = Promise::los_aware_for(problem);
    let again = verify_chance(
        problem,
        &driven,
        &q.plan.waypoints,
        1000,
        VERIFY_SEED,
        p_prime,
    );
    assert_eq!((v.trials, v.successes), (again.trials, again.successes));
    assert_eq!(
        v.lower_bound,
        clopper_pearson_lower_bound(v.successes, 1000, 0.95)
    );
    assert_eq!(q.qos_held(), v.lower_bound >= 0.95);
    assert!(q.qos_held(), "{v:?}");

    let few = PlanStage::build(&w, &radio, &opts, &asked(50)).qos_plan;
    let v = few.verification.expect("verified");
    assert_eq!(v.trials, 50);
    assert!(v.lower_bound <= 0.05f64.powf(1.0 / 50.0) && v.lower_bound < 0.95);
    assert!(!few.qos_held());
    assert!(
        few.plan.message.contains("it needs at least 59 trials"),
        "{}",
        few.plan.message
    );
}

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

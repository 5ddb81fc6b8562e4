//! The sweep statistics behind the figures: per-(M, r_min) cells and the QoS frontier, on
//! synthetic rows whose answers are known.

use irsbot::experiments::stats::{cell_stats, frontier};
use irsbot::internals::stats::{clopper_pearson_lower_bound, wilson_lower_bound};
use irsbot::EpisodeSummary;

/// A sweep line as `irsbot sweep` writes it, read back through the type that wrote it.
fn row(m: usize, r: f64, seed: u64, feasible: bool, realised: Option<f64>) -> EpisodeSummary {
    serde_json::from_value(serde_json::json!({
        "world": "w",
        "irs_elements": m,
        "rate_min_gbps": r,
        "rate_min_bps": r * 1e9,
        "seed": seed,
        "obstacles": "segments",
        "qos": "model",
        "feasible": feasible,
        "initial": if feasible { Some("ME") } else { None },
        "plan_status": if feasible { "converged" } else { "infeasible" },
        "plan_message": "",
        "plan_iterations": 1,
        "qos_margin_gbps": 0.0,
        "qos_plans_computed": 1,
        "fit_rms_db": 8.0,
        "episode_skipped": realised.is_none(),
        "energy_planned_j": 1000.0 + 100.0 * r,
        "energy_realised_j": realised.map(|_| 1100.0 + 100.0 * r),
        "avg_rate_bps_model": r * 1e9,
        "avg_rate_bps_map_planned": 0.9 * r * 1e9,
        "avg_rate_bps_mean_planned": 0.85 * r * 1e9,
        "avg_rate_bps_realised": realised.map(|x| x * 1e9),
        "qos_met": realised.map(|x| x >= r),
        "map_ms": 0.0, "fit_ms": 0.0, "plan_ms": 0.0, "episode_ms": 0.0, "elapsed_ms": 0.0,
    }))
    .expect("a summary")
}

#[test]
fn frontier_takes_the_largest_feasible_and_the_largest_met_r_min() {
    let mut rows = Vec::new();
    for s in 0..100 {
        // M = 0: feasible at 1 and 2; met always at 1, in 99/100 seeds at 2 (the one-sided
        // 95% Clopper–Pearson bound 0.9534).
        rows.push(row(0, 1.0, s, true, Some(1.1)));
        rows.push(row(0, 2.0, s, true, Some(if s == 3 { 1.9 } else { 2.1 })));
        rows.push(row(0, 3.0, s, false, None));
        // M = 64: feasible at 3 but met only at 1 and 2; 2 is met in 96/100 (bound 0.9108).
        rows.push(row(64, 1.0, s, true, Some(1.2)));
        rows.push(row(64, 2.0, s, true, Some(if s < 4 { 1.8 } else { 2.2 })));
        rows.push(row(64, 3.0, s, true, Some(2.5)));
    }
    let f = frontier(&rows, 0.95);
    assert_eq!(f.len(), 2);
    assert_eq!(
        (f[0].irs_elements, f[0].feasible_max_gbps, f[0].met_max_gbps),
        (0, Some(2.0), Some(2.0))
    );
    assert_eq!(
        (f[1].irs_elements, f[1].feasible_max_gbps, f[1].met_max_gbps),
        (64, Some(3.0), Some(1.0))
    );
    // At 90% M = 64 reaches 2 (bound 0.9108); with 20 seeds nothing reaches 95% even when
    // all are met (20/20: bound 0.05^(1/20) = 0.861), and the frontier says so.
    assert_eq!(frontier(&rows, 0.9)[1].met_max_gbps, Some(2.0));
    let few: Vec<EpisodeSummary> = rows.iter().filter(|r| r.setup.seed < 20).cloned().collect();
    assert_eq!(frontier(&few, 0.95)[0].met_max_gbps, None);

    let cells = cell_stats(&rows);
    assert_eq!(cells.len(), 6);
    let c = cells
        .iter()
        .find(|c| c.irs_elements == 64 && c.rate_min_gbps == 2.0)
        .unwrap();
    assert_eq!((c.seeds, c.met), (100, 96));
    assert_eq!(
        c.met_lower_bound,
        clopper_pearson_lower_bound(96, 100, 0.95)
    );
    // The exact bound: P(Bin(100, p_L) ≥ 96) = 0.05 at p_L = 0.910804 (1 − its binomial
    // cdf at 95, scipy's beta.ppf(0.05, 96, 5) = 0.9108037…).
    assert!(
        (c.met_lower_bound - 0.910_803_75).abs() < 1e-6,
        "{}",
        c.met_lower_bound
    );
    assert_eq!(c.met_lower_bound_wilson, wilson_lower_bound(96, 100, 0.95));
    // The one-sided Wilson bound beside it, in closed form, z = Φ⁻¹(0.95) = 1.6448536269514722:
    // (p̂ + z²/2n − z·√(p̂(1 − p̂)/n + z²/4n²)) / (1 + z²/n) = 0.91385…
    let (z, n, p) = (1.644_853_626_951_472_2_f64, 100.0, 0.96);
    let wilson = (p + z * z / (2.0 * n) - z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt())
        / (1.0 + z * z / n);
    assert!(
        (c.met_lower_bound_wilson - wilson).abs() < 1e-8,
        "{} vs {wilson}",
        c.met_lower_bound_wilson
    );
    let mean = (4.0 * 1.8 + 96.0 * 2.2) / 100.0;
    assert!((c.rate_realised_mean_gbps.unwrap() - mean).abs() < 1e-12);
    assert_eq!(c.rate_realised_min_gbps, Some(1.8));
    let inf = cells
        .iter()
        .find(|c| c.irs_elements == 0 && c.rate_min_gbps == 3.0)
        .unwrap();
    assert!(!inf.feasible);
    assert_eq!((inf.met, inf.rate_realised_mean_gbps), (0, None));
}

/// The frontier certifies with the exact bound (issue 19 §4): 52 of 52 met seeds, which
/// Wilson's approximate bound (0.9511) would call ≥ 0.95, are 0.9440 by Clopper–Pearson and do
/// not certify 0.95; 59 of 59 (0.05^(1/59) = 0.9505) are the fewest that do.
#[test]
fn the_frontier_needs_59_of_59_seeds_for_95_percent_not_wilsons_52() {
    let cell = |n: u64| -> Vec<EpisodeSummary> {
        (0..n).map(|s| row(0, 1.0, s, true, Some(1.1))).collect()
    };
    assert!(wilson_lower_bound(52, 52, 0.95) >= 0.95);
    let c52 = &cell_stats(&cell(52))[0];
    assert!(
        (c52.met_lower_bound - 0.944_017_8).abs() < 1e-6,
        "{}",
        c52.met_lower_bound
    );
    assert_eq!(frontier(&cell(52), 0.95)[0].met_max_gbps, None);
    assert_eq!(frontier(&cell(58), 0.95)[0].met_max_gbps, None);
    assert_eq!(frontier(&cell(59), 0.95)[0].met_max_gbps, Some(1.0));
}

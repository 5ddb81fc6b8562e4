//! The episode summary as a row: rows written by an older irsbot read back with the newer
//! fields at their documented defaults, and a summary holding a NaN or an infinity is refused
//! instead of written (JSON has no such number: serde_json would write `null` and the row would
//! not read back).
//!
//! The refusal is tested through [`EpisodeSummary::to_json_line`], the one call that writes a
//! summary today (`irsbot run --json`, the sweep's rows); the check is moving into the
//! serialisation itself (issue 18 §5), after which this test keeps holding through it.

use std::path::Path;

use irsbot::experiments::stats::read_rows;
use irsbot::EpisodeSummary;
use serde_json::{json, Value};

/// Two rows in the schema of commit 526cf5d (44 fields, before the rate model, the starts, the
/// energy model, replanning, the energy breakdown and the time-integral rates were recorded):
/// a planned and simulated episode of the paper's planner, and an infeasible one (episode
/// skipped, its fields `null`).
const OLD_ROWS: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/it/fixtures/rows-526cf5d.jsonl"
);

fn old_rows() -> (Vec<EpisodeSummary>, Vec<serde_json::Map<String, Value>>) {
    let rows = read_rows(Path::new(OLD_ROWS)).expect("old rows read back");
    let raw: Vec<serde_json::Map<String, Value>> = std::fs::read_to_string(OLD_ROWS)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), raw.len());
    (rows, raw)
}

fn as_object(s: &EpisodeSummary) -> serde_json::Map<String, Value> {
    match serde_json::to_value(s).unwrap() {
        Value::Object(o) => o,
        v => panic!("a summary is a JSON object, got {v}"),
    }
}

#[test]
fn rows_of_an_older_version_read_back_with_the_newer_fields_defaulted() {
    let (rows, raw) = old_rows();
    assert_eq!(raw[0].len(), 44, "the fixture is the 526cf5d schema");
    for (row, old) in rows.iter().zip(&raw) {
        let now = as_object(row);
        // Every field the old row holds is read as written (floats bit for bit: serde_json
        // writes the shortest representation that reads back to the same f64).
        for (k, v) in old {
            assert_eq!(now.get(k), Some(v), "{k}");
        }
        // The fields added since take the defaults their docs state: the old rows were planned
        // by the paper's rate model, starts and energy, open loop.
        let defaults = json!({
            "rate_model": "paper",
            "starts": "paper",
            "energy_model": "paper",
            "replan": "off",
            "replan_confidence": null,
            "energy_planned_executed_j": null,
            "replans": null,
            "replans_short": null,
            "replan_max_ms": null,
            "replan_mean_ms": null,
            "energy_gap_speed_profile_j": null,
            "energy_gap_copper_j": null,
            "energy_gap_work_j": null,
            "energy_gap_braking_j": null,
            "bits_delivered": null,
            "avg_rate_bps_realised_waypoints": null,
            "avg_rate_bps_map_waypoints": null,
        });
        for (k, v) in defaults.as_object().unwrap() {
            assert!(!old.contains_key(k), "{k} is in the old schema");
            assert_eq!(now.get(k), Some(v), "{k}");
        }
        // What an old row lacks never turns into a claim: no field gained a value that is not
        // null, zero, false or a default name.
        for (k, v) in &now {
            if old.contains_key(k) {
                continue;
            }
            let neutral = v.is_null()
                || v.as_f64() == Some(0.0)
                || v.as_bool() == Some(false)
                || ["paper", "off", ""].contains(&v.as_str().unwrap_or("-"));
            assert!(neutral, "{k} = {v} for a row that did not record it");
        }
    }
    // The planned row's episode and the skipped one's absence survive the read.
    assert!(!rows[0].episode_skipped && rows[0].energy.energy_realised_j.is_some());
    assert!(rows[1].episode_skipped && rows[1].energy.energy_realised_j.is_none());
}

#[test]
fn a_finite_summary_writes_one_line_that_reads_back_equal() {
    let (rows, _) = old_rows();
    for row in &rows {
        let line = row.to_json_line().expect("finite");
        assert!(!line.contains('\n'));
        let back: EpisodeSummary = serde_json::from_str(&line).unwrap();
        assert_eq!(&back, row);
    }
}

#[test]
fn a_summary_with_a_non_finite_number_is_refused() {
    let (rows, _) = old_rows();
    let base = rows[0].clone();
    type Set = fn(&mut EpisodeSummary, f64);
    // A required float, optional ones of the episode (set and unset in the skipped row), a
    // field newer than the old schema, and a wall-clock timing.
    let fields: [(&str, Set); 6] = [
        ("energy_planned_j", |s, x| s.energy_planned_j = x),
        ("avg_rate_bps_model", |s, x| {
            s.planned_rates.avg_rate_bps_model = x
        }),
        ("energy_realised_j", |s, x| {
            s.energy.energy_realised_j = Some(x)
        }),
        ("min_clearance_m", |s, x| s.motion.min_clearance_m = Some(x)),
        ("energy_gap_copper_j", |s, x| {
            s.energy.energy_gap_copper_j = Some(x)
        }),
        ("plan_ms", |s, x| s.timings.plan_ms = x),
    ];
    for (key, set) in fields {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for row in [&base, &rows[1]] {
                let mut s = row.clone();
                set(&mut s, bad);
                let err = s.to_json_line().expect_err(key);
                let msg = err.to_string();
                assert!(msg.contains(key), "{key} = {bad}: {msg}");
            }
        }
        // The largest finite values are numbers JSON holds: written, and read back equal.
        let mut s = base.clone();
        set(&mut s, f64::MAX);
        let back: EpisodeSummary = serde_json::from_str(&s.to_json_line().unwrap()).unwrap();
        assert_eq!(back, s, "{key}");
    }
}

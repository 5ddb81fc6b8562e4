//! `irsbot run` end to end: the README's first command, its JSON summary, the recording it
//! writes, and an infeasible plan (not an error).

use std::path::{Path, PathBuf};
use std::process::Command;

use irsbot::EpisodeSummary;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_irsbot"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn out(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("episode_cli");
    std::fs::create_dir_all(&dir).expect("tmp dir");
    let p = dir.join(name);
    let _ = std::fs::remove_file(&p);
    p
}

#[test]
fn run_paper_json_and_recording() {
    let path = out("paper.mcap");
    let o = bin()
        .args(["run", "worlds/paper.toml", "--json", "--out"])
        .arg(&path)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The summary reads back as the type that wrote it (every field present, with its type),
    // and a feasible run fills every episode field (`first_collision_s` only on contact).
    let sm: EpisodeSummary = serde_json::from_slice(&o.stdout).expect("one EpisodeSummary");
    assert!(sm.plan.feasible && !sm.episode_skipped);
    let episode_fields = [
        ("energy_realised_j", sm.energy.energy_realised_j.is_some()),
        ("energy_gap_j", sm.energy.energy_gap_j.is_some()),
        ("waiting_slots", sm.energy.waiting_slots.is_some()),
        ("avg_rate_bps_map", sm.radio.avg_rate_bps_map.is_some()),
        (
            "avg_rate_bps_realised",
            sm.radio.avg_rate_bps_realised.is_some(),
        ),
        ("qos_met", sm.radio.qos_met.is_some()),
        ("collisions", sm.motion.collisions.is_some()),
        ("min_clearance_m", sm.motion.min_clearance_m.is_some()),
        (
            "rms_tracking_error_m",
            sm.motion.rms_tracking_error_m.is_some(),
        ),
        (
            "max_tracking_error_m",
            sm.motion.max_tracking_error_m.is_some(),
        ),
        ("sim_steps", sm.motion.sim_steps.is_some()),
        ("recording", sm.recording.is_some()),
    ];
    for (k, present) in episode_fields {
        assert!(present, "{k} is null in a feasible run");
    }
    // Its numbers are consistent with each other.
    let realised = sm.energy.energy_realised_j.unwrap();
    assert_eq!(sm.energy.energy_gap_j, Some(realised - sm.energy_planned_j));
    assert_eq!(
        sm.radio.qos_met,
        Some(sm.radio.avg_rate_bps_realised.unwrap() >= sm.setup.rate_min_bps)
    );
    assert_eq!(sm.setup.rate_min_bps, sm.setup.rate_min_gbps * 1e9);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    // Every key is written, null or not (serde would read a missing Option as None).
    let written: std::collections::BTreeSet<&String> =
        v.as_object().expect("object").keys().collect();
    let typed = serde_json::to_value(&sm).expect("summary");
    let all: std::collections::BTreeSet<&String> =
        typed.as_object().expect("object").keys().collect();
    assert_eq!(written, all);
    assert_eq!(v["feasible"], true);
    assert_eq!(v["collisions"], 0);
    assert!(v["min_clearance_m"].as_f64().expect("clearance") > 0.0);
    assert_eq!(v["sim_steps"], 6000);
    assert_eq!(v["recording"].as_str(), Some(path.to_str().expect("utf8")));
    // The recording's final telemetry energy is the summary's realised energy.
    let bytes = std::fs::read(&path).expect("recording");
    let mut last = None;
    let mut topics = std::collections::BTreeSet::new();
    for m in mcap::MessageStream::new(&bytes).expect("mcap") {
        let m = m.expect("message");
        topics.insert(m.channel.topic.clone());
        if m.channel.topic == "/telemetry" {
            last = Some(serde_json::from_slice::<serde_json::Value>(&m.data).expect("json"));
        }
    }
    let last = last.expect("telemetry");
    assert_eq!(last["energy_j"].as_f64(), v["energy_realised_j"].as_f64());
    for t in [
        "/scene",
        "/radio_map",
        "/los_map",
        "/plan",
        "/tf",
        "/robot/pose",
        "/links",
        "/telemetry",
        "/events",
    ] {
        assert!(topics.contains(t), "missing topic {t}");
    }
}

/// The text summary states the numbers of the JSON summary of the same run (same world, seed
/// and flags), in the units and precision it prints, and both runs record the same bytes.
#[test]
fn run_paper_text_summary_states_the_json_numbers() {
    let (pt, pj) = (out("paper-text.mcap"), out("paper-text-json.mcap"));
    let run = |path: &Path, json: bool| {
        let mut c = bin();
        c.args(["run", "worlds/paper.toml", "--seed", "2", "--out"])
            .arg(path);
        if json {
            c.arg("--json");
        }
        let o = c.output().expect("run");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).expect("utf8")
    };
    let text = run(&pt, false);
    let sm: EpisodeSummary = serde_json::from_str(&run(&pj, true)).expect("summary");
    let gap = sm.energy.energy_gap_j.unwrap();
    let expected = [
        format!(
            "energy      planned {:.1} J, realised {:.1} J: gap {:+.1} J ({:+.2}%)",
            sm.energy_planned_j,
            sm.energy.energy_realised_j.unwrap(),
            gap,
            100.0 * gap / sm.energy_planned_j
        ),
        format!(
            "realised {:.3} Gbit/s (bits delivered over K·Δt; {:.3} at the slot instants) vs r_min {:.3}: QoS {}",
            sm.radio.avg_rate_bps_realised.unwrap() / 1e9,
            sm.radio.avg_rate_bps_realised_waypoints.unwrap() / 1e9,
            sm.setup.rate_min_bps / 1e9,
            if sm.radio.qos_met.unwrap() { "met" } else { "MISSED" }
        ),
        format!(
            "promised {:.3} | exact map along the realised path {:.3} (plan: {:.3})",
            sm.planned_rates.avg_rate_bps_model / 1e9,
            sm.radio.avg_rate_bps_map.unwrap() / 1e9,
            sm.planned_rates.avg_rate_bps_map_planned / 1e9
        ),
        format!(
            "tracking    error RMS {:.3} m, max {:.3} m; at the slot times max {:.3} m",
            sm.motion.rms_tracking_error_m.unwrap(),
            sm.motion.max_tracking_error_m.unwrap(),
            sm.motion.max_waypoint_error_m.unwrap()
        ),
        format!(
            "safety      {} collisions; min clearance to the true ellipses {:.3} m",
            sm.motion.collisions.unwrap(),
            sm.motion.min_clearance_m.unwrap()
        ),
        format!("seed {})", sm.setup.seed),
        format!("recording   {}", pt.display()),
    ];
    for line in &expected {
        assert!(
            text.contains(line.as_str()),
            "the text lacks {line:?}:\n{text}"
        );
    }
    assert_eq!(
        std::fs::read(&pt).expect("text run's recording"),
        std::fs::read(&pj).expect("json run's recording"),
        "the same episode recorded different bytes"
    );
}

#[test]
fn an_infeasible_plan_is_not_an_error() {
    let path = out("never.mcap");
    let o = bin()
        .args([
            "run",
            "worlds/paper.toml",
            "--rmin-gbps",
            "5",
            "--json",
            "--out",
        ])
        .arg(&path)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["feasible"], false);
    assert_eq!(v["episode_skipped"], true);
    // Nothing was simulated, but the plan is recorded for a look in Foxglove.
    assert!(v["energy_realised_j"].is_null() && v["sim_steps"].is_null());
    assert_eq!(v["recording"].as_str(), Some(path.to_str().expect("utf8")));
    assert!(path.exists());
}

#[test]
fn bad_flags_are_input_errors() {
    let o = bin()
        .args(["run", "worlds/paper.toml", "--irs-elements", "-3"])
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn an_infeasible_plan_says_why_in_text() {
    let path = out("never-text.mcap");
    let o = bin()
        .args(["run", "worlds/paper.toml", "--rmin-gbps", "5", "--out"])
        .arg(&path)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("INFEASIBLE"), "{s}");
    assert!(
        // 5 Gbit/s is above the rate certificate (1.76 Gbit/s on this world): proven.
        s.contains("episode     skipped: no path can meet r_min (certified)"),
        "{s}"
    );
    let line = format!(
        "recording   {} (scene, maps, the best path found",
        path.display()
    );
    assert!(s.contains(&line), "{s}");
}

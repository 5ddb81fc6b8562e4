//! `irsbot run` end to end: the README's first command, its JSON summary, the recording it
//! writes, and an infeasible plan (not an error).

use std::path::{Path, PathBuf};
use std::process::Command;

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
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    for key in [
        "feasible",
        "initial",
        "energy_planned_j",
        "energy_realised_j",
        "avg_rate_bps_model",
        "avg_rate_bps_map",
        "avg_rate_bps_realised",
        "rate_min_bps",
        "qos_met",
        "collisions",
        "min_clearance_m",
        "max_tracking_error_m",
        "sim_steps",
        "recording",
        "elapsed_ms",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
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

#[test]
fn run_paper_text_summary() {
    let path = out("paper-text.mcap");
    let o = bin()
        .args(["run", "worlds/paper.toml", "--seed", "2", "--out"])
        .arg(&path)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    for word in [
        "energy",
        "planned",
        "realised",
        "waiting",
        "QoS",
        "collisions",
        "tracking",
    ] {
        assert!(s.contains(word), "summary lacks {word}:\n{s}");
    }
    assert!(path.exists());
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
    assert!(v["recording"].is_null());
    assert!(!path.exists());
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
    let o = bin()
        .args(["run", "worlds/paper.toml", "--rmin-gbps", "5"])
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("INFEASIBLE"), "{s}");
    assert!(s.contains("skipped"), "{s}");
    assert!(s.contains("nothing recorded"), "{s}");
}

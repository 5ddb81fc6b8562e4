//! Determinism: the same world, flags and seed give byte-identical JSON (but for the wall-clock
//! timings, the keys ending in `_ms`) and byte-identical MCAP recordings, whatever RAYON_NUM_THREADS is.

use std::path::PathBuf;
use std::process::Command;

fn irsbot(threads: usize, args: &[&str]) -> (serde_json::Value, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_irsbot"))
        .args(args)
        .env("RAYON_NUM_THREADS", threads.to_string())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    strip_timings(&mut v);
    (v.clone(), serde_json::to_string(&v).unwrap())
}

/// Removes the wall-clock fields (`elapsed_ms`, `fit_ms`, `solve_ms`, ...: every key ending in
/// `_ms`), the only values allowed to differ between runs.
fn strip_timings(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(o) => {
            o.retain(|k, _| !k.ends_with("_ms"));
            o.values_mut().for_each(strip_timings);
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(strip_timings),
        _ => {}
    }
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("irsbot-det-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn radio_maps_and_fits_do_not_depend_on_the_thread_count() {
    for args in [
        vec!["radiomap", "worlds/paper.toml", "--json"],
        vec![
            "radiomap",
            "worlds/paper.toml",
            "--json",
            "--monte-carlo",
            "20",
            "--irs-elements",
            "16",
        ],
    ] {
        let (_, one) = irsbot(1, &args);
        for t in [2, 4] {
            assert_eq!(irsbot(t, &args).1, one, "{args:?} with {t} threads");
        }
    }
}

#[test]
fn plans_do_not_depend_on_the_thread_count() {
    let args = ["plan", "worlds/paper.toml", "--json"];
    let (v, one) = irsbot(1, &args);
    assert_eq!(v["waypoints"].as_array().unwrap().len(), 31);
    for t in [2, 4] {
        assert_eq!(irsbot(t, &args).1, one, "{t} threads");
    }
}

#[test]
fn episodes_and_recordings_are_byte_identical_across_thread_counts() {
    let d = scratch("run");
    let mut summaries = Vec::new();
    let mut files = Vec::new();
    for t in [1, 2, 4] {
        let out = d.join(format!("t{t}.mcap"));
        let (mut v, _) = irsbot(
            t,
            &[
                "run",
                "worlds/paper.toml",
                "--json",
                "--seed",
                "7",
                "--out",
                out.to_str().unwrap(),
            ],
        );
        assert_eq!(v["recording"], out.to_str().unwrap());
        v.as_object_mut().unwrap().remove("recording");
        summaries.push(serde_json::to_string(&v).unwrap());
        files.push(std::fs::read(&out).unwrap());
    }
    assert!(files[0].len() > 1000);
    for i in 1..3 {
        assert_eq!(summaries[i], summaries[0], "summary differs");
        assert!(
            files[i] == files[0],
            "recording differs between thread counts"
        );
    }
    // Another seed changes the realised radio, so the comparison above can fail.
    let other = d.join("seed8.mcap");
    irsbot(
        1,
        &[
            "run",
            "worlds/paper.toml",
            "--json",
            "--seed",
            "8",
            "--out",
            other.to_str().unwrap(),
        ],
    );
    assert!(std::fs::read(&other).unwrap() != files[0]);
    std::fs::remove_dir_all(&d).unwrap();
}

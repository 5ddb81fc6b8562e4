//! `irsbot sweep` and `irsbot merge` end to end: shards are disjoint and cover the grid, a
//! sweep killed mid-run resumes to the same set with no duplicates, the thread count does not
//! change a result, and merge refuses missing or duplicated combinations.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn exe() -> Command {
    Command::new(env!("CARGO_BIN_EXE_irsbot"))
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("irsbot-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const GRID: [&str; 6] = [
    "--irs-elements",
    "0,64",
    "--rmin-gbps",
    "1.0",
    "--seeds",
    "0..4",
];

fn sweep(out: &Path, extra: &[&str]) -> std::process::Output {
    let o = exe()
        .args(["sweep", "worlds/paper.toml"])
        .args(GRID)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

/// The lines of a results file by key, with the wall-clock field removed.
fn results(path: &Path) -> BTreeMap<String, serde_json::Value> {
    let mut m = BTreeMap::new();
    for line in std::fs::read_to_string(path).unwrap().lines() {
        let mut v: serde_json::Value = serde_json::from_str(line).unwrap();
        // The wall-clock timings (every key ending in `_ms`) are the only values that may differ.
        v.as_object_mut()
            .unwrap()
            .retain(|k, _| !k.ends_with("_ms"));
        let key = v["key"].as_str().unwrap().to_string();
        assert!(
            m.insert(key.clone(), v).is_none(),
            "{key} twice in {}",
            path.display()
        );
    }
    m
}

#[test]
fn shards_resume_threads_and_merge() {
    let d = dir("all");
    let whole = d.join("whole.jsonl");
    sweep(&whole, &["--jobs", "2"]);
    let all = results(&whole);
    assert_eq!(all.len(), 8);
    for v in all.values() {
        for f in [
            "feasible",
            "energy_planned_j",
            "avg_rate_bps_model",
            "collisions",
            "qos_met",
        ] {
            assert!(v.get(f).is_some(), "missing {f}: {v}");
        }
    }

    // One thread gives the same results, bit for bit.
    let one = d.join("one.jsonl");
    sweep(&one, &["--jobs", "1"]);
    assert_eq!(results(&one), all);

    // Shards: disjoint, and together the whole grid; merge checks both.
    let s0 = d.join("s0.jsonl");
    let s1 = d.join("s1.jsonl");
    sweep(&s0, &["--shard", "0/2"]);
    sweep(&s1, &["--shard", "1/2"]);
    let (r0, r1) = (results(&s0), results(&s1));
    assert!(r0.keys().all(|k| !r1.contains_key(k)));
    assert_eq!(r0.len() + r1.len(), all.len());
    let merged = d.join("merged.jsonl");
    let o = exe()
        .arg("merge")
        .arg(&s0)
        .arg(&s1)
        .arg("--out")
        .arg(&merged)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(results(&merged), all);
    let o = exe().arg("merge").arg(&s0).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing"));
    let o = exe()
        .arg("merge")
        .arg(&s0)
        .arg(&s1)
        .arg(&s1)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("twice"));

    // The shard can come from a Slurm job array's environment.
    let e1 = d.join("env1.jsonl");
    let o = exe()
        .args(["sweep", "worlds/paper.toml"])
        .args(GRID)
        .arg("--out")
        .arg(&e1)
        .env("SLURM_ARRAY_TASK_ID", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "2")
        .output()
        .unwrap();
    assert!(o.status.success());
    assert_eq!(results(&e1), r1);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_killed_sweep_resumes_to_the_same_set() {
    let d = dir("kill");
    let reference = d.join("ref.jsonl");
    sweep(&reference, &[]);
    let all = results(&reference);

    let out = d.join("killed.jsonl");
    let mut child = exe()
        .args(["sweep", "worlds/paper.toml"])
        .args(GRID)
        .args(["--jobs", "1", "--out"])
        .arg(&out)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Kill it (SIGKILL: no chance to tidy up) once some but not all lines are there.
    let t0 = Instant::now();
    loop {
        let n = std::fs::read_to_string(&out)
            .map(|s| s.lines().count())
            .unwrap_or(0);
        if n >= 2 || t0.elapsed() > Duration::from_secs(60) {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    // A crash mid-write leaves a torn line.
    let mut text = std::fs::read_to_string(&out).unwrap();
    let before = text.lines().count();
    assert!(
        before < all.len(),
        "the sweep finished before it could be killed"
    );
    text.push_str("{\"key\":\"M=64,r=1,s=3\",\"feasi");
    std::fs::write(&out, text).unwrap();

    let o = sweep(&out, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("already done") && err.contains("dropped"),
        "{err}"
    );
    assert_eq!(results(&out), all);
    // A further rerun has nothing left to do and changes nothing.
    let o = sweep(&out, &[]);
    assert!(String::from_utf8_lossy(&o.stderr).contains(", 0 to run"));
    assert_eq!(results(&out), all);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn bad_sweep_flags_are_usage_errors() {
    for (flag, value) in [
        ("--irs-elements", "-1"),
        ("--rmin-gbps", "nan"),
        ("--seeds", "5..2"),
        ("--shard", "3/2"),
        ("--jobs", "0"),
    ] {
        let o = exe()
            .args([
                "sweep",
                "worlds/paper.toml",
                flag,
                value,
                "--out",
                "/nonexistent/x.jsonl",
            ])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{flag} {value}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(flag), "{flag} {value}: {err}");
    }
}

#[test]
fn results_of_another_sweep_are_never_mixed_into_one_file() {
    let d = dir("mix");
    let out = d.join("r.jsonl");
    let o = exe()
        .args(["sweep", "worlds/paper.toml", "--seeds", "0..2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success());
    let before = std::fs::read(&out).unwrap();
    for extra in [
        &["--seeds", "0..2", "--qos", "map"][..],
        &["--seeds", "0..3"][..],
        &["--seeds", "0..2", "--obstacles", "waypoints"][..],
    ] {
        let o = exe()
            .args(["sweep", "worlds/paper.toml"])
            .args(extra)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{extra:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("another sweep"));
        assert_eq!(
            std::fs::read(&out).unwrap(),
            before,
            "{extra:?} changed the file"
        );
    }
    std::fs::remove_dir_all(&d).unwrap();
}

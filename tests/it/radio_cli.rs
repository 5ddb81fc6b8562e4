//! `irsbot radiomap` and `irsbot probe` end to end: JSON fields, exit codes, PNG output.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_irsbot"))
}

/// A scratch directory holding the paper world on a 0.5 m grid.
fn scratch(name: &str) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("irsbot-radio-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    let text = std::fs::read_to_string("worlds/paper.toml").expect("paper world");
    let world = dir.join("paper.toml");
    std::fs::write(
        &world,
        text.replace("resolution_m = 0.1", "resolution_m = 0.5"),
    )
    .expect("write");
    (dir, world)
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "exit {:?}, stderr: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn radiomap_json_has_the_fit_and_los_fractions() {
    let (dir, world) = scratch("json");
    let png = dir.join("map.png");
    let out = bin()
        .args([
            "radiomap",
            world.to_str().unwrap_or_default(),
            "--json",
            "--png",
        ])
        .arg(&png)
        .output()
        .expect("run");
    let v = json(&out);
    assert_eq!(v["irs_elements"], 64);
    assert_eq!(v["cells"], 100 * 60);
    for k in ["a", "b", "c", "nu", "mu", "rms_db"] {
        assert!(v["fit"][k].as_f64().is_some_and(f64::is_finite), "fit.{k}");
    }
    let fr = &v["los_fraction"];
    let total: f64 = ["los", "nlos_ap", "nlos_irs", "nlos_both"]
        .iter()
        .map(|k| fr[k].as_f64().unwrap_or(f64::NAN))
        .sum();
    assert!((total - 1.0).abs() < 1e-12);
    assert!(v["elapsed_ms"].as_f64().is_some_and(|t| t >= 0.0));
    let bytes = std::fs::read(&png).expect("png written");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    // Only the world and the figure: no temporary file left behind.
    assert_eq!(files_in(&dir), vec!["map.png", "paper.toml"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn radiomap_monte_carlo_and_overrides() {
    let (dir, world) = scratch("mc");
    let w = world.to_str().unwrap_or_default();
    let out = bin()
        .args([
            "radiomap",
            w,
            "--json",
            "--monte-carlo",
            "20",
            "--irs-elements",
            "0",
        ])
        .output()
        .expect("run");
    let v = json(&out);
    assert_eq!(v["method"], "monte_carlo");
    assert_eq!(v["realizations"], 20);
    assert_eq!(v["irs_elements"], 0);
    // M = 0: only Ĉ and μ̂ are fitted.
    assert_eq!(v["fit"]["a"], 0.0);
    assert_eq!(v["fit"]["b"], 0.0);
    // Same seed, same map, same fit.
    let again = json(
        &bin()
            .args([
                "radiomap",
                w,
                "--json",
                "--monte-carlo",
                "20",
                "--irs-elements",
                "0",
            ])
            .output()
            .expect("run"),
    );
    assert_eq!(v["fit"], again["fit"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn radiomap_rejects_bad_flags_and_unwritable_png() {
    let (dir, world) = scratch("bad");
    let w = world.to_str().unwrap_or_default();
    let out = bin()
        .args(["radiomap", w, "--irs-elements", "-1"])
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--irs-elements"));
    let out = bin()
        .args(["radiomap", w, "--monte-carlo", "0"])
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--monte-carlo"));
    let bad = dir.join("no-such-dir").join("map.png");
    let out = bin()
        .args(["radiomap", w, "--png"])
        .arg(&bad)
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&out.stderr).contains("map.png"));
    assert!(out.stdout.is_empty());
    assert_eq!(files_in(&dir), vec!["paper.toml"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn probe_reports_links_and_rates() {
    let (dir, world) = scratch("probe");
    let w = world.to_str().unwrap_or_default();
    // The start of the paper world, checked against the library.
    let v = json(
        &bin()
            .args(["probe", w, "--at", "9.5,15.5", "--json"])
            .output()
            .expect("run"),
    );
    let wld = irsbot::internals::world::World::from_file(&world).expect("world");
    let env = irsbot::internals::radio::RadioEnv::new(&wld);
    let l = env.link(irsbot::internals::geometry::Vec2::new(9.5, 15.5));
    assert_eq!(v["los_ap"], l.los.ap);
    assert_eq!(v["los_irs"], l.los.irs);
    assert!((v["distance_ap_m"].as_f64().unwrap_or(0.0) - l.d_a_m).abs() < 1e-12);
    assert!((v["distance_irs_m"].as_f64().unwrap_or(0.0) - l.d_i_m).abs() < 1e-12);
    let snr = env.mean_snr(&l);
    assert!((v["snr_mean_db"].as_f64().unwrap_or(0.0) - 10.0 * snr.log10()).abs() < 1e-9);
    assert!((v["rate_mean_bps"].as_f64().unwrap_or(0.0) - env.rate_bps(snr)).abs() < 1e-3);
    assert!(v["snr_fit_db"].as_f64().is_some_and(f64::is_finite));

    let out = bin()
        .args(["probe", w, "--at", "60,15"])
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--at") && err.contains("outside the room"),
        "{err}"
    );
    let out = bin()
        .args(["probe", w, "--at", "1,x"])
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

//! `irsbot plan` end to end: the JSON object of issue 3 §4, the PNG, and infeasibility as a
//! result (exit 0), on the paper world.
use std::process::Command;

fn irsbot(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_irsbot"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .expect("runs irsbot");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn plan_json_has_the_issue_fields_and_a_png_is_written() {
    let png = std::env::temp_dir().join(format!("irsbot-plan-{}.png", std::process::id()));
    let png_s = png.to_string_lossy().into_owned();
    let (code, out, err) = irsbot(&["plan", "worlds/paper.toml", "--json", "--png", &png_s]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON object");
    assert_eq!(v["feasible"], true);
    assert!(["ME", "Lagrangian", "MR"]
        .iter()
        .any(|s| v["initial"] == *s));
    assert!(v["status"] == "converged" || v["status"] == "max_iterations");
    let its = v["iterations"].as_array().expect("iterations");
    assert!(its.len() >= 2);
    for it in its {
        for k in ["energy_j", "avg_rate_bps", "solve_ms"] {
            assert!(it[k].is_f64(), "{k}");
        }
    }
    let wps = v["waypoints"].as_array().expect("waypoints");
    assert_eq!(wps.len(), 31);
    assert_eq!(wps[0], serde_json::json!([9.5, 15.5]));
    assert_eq!(wps[30], serde_json::json!([40.5, 14.5]));
    assert!(v["avg_rate_bps_model"].as_f64().expect("model rate") >= 1.5e9 * (1.0 - 1e-6));
    for k in ["energy_j", "avg_rate_bps_map", "elapsed_ms"] {
        assert!(v[k].is_f64(), "{k}");
    }
    let bytes = std::fs::read(&png).expect("the PNG exists");
    assert_eq!(&bytes[1..4], b"PNG");
    let _ = std::fs::remove_file(&png);
    // The AP and IRS shadows are drawn: their outlines in the exact NLOS-to-AP and NLOS-to-IRS
    // colours (no map cell has them: a cell's tint is mixed with grey), and their legend patches.
    let mut dec = png::Decoder::new(std::io::Cursor::new(&bytes))
        .read_info()
        .unwrap();
    let mut px = vec![0u8; dec.output_buffer_size()];
    let info = dec.next_frame(&mut px).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let count = |(r, g, b): (u8, u8, u8)| {
        px[..info.buffer_size()]
            .chunks_exact(3)
            .filter(|c| c == &[r, g, b])
            .count()
    };
    use irsbot::experiments::figures::map::{shadow_patch, SHADOW_RGB};
    for rgb in SHADOW_RGB {
        let outline = count(rgb);
        let c = shadow_patch(rgb);
        let patch = count((c.0, c.1, c.2));
        // Outlines: several shadows, each over 100 px of perimeter; the legend patch is
        // 24 × 14 px inside a 1 px black frame.
        assert!(outline >= 300, "{rgb:?}: {outline} outline pixels");
        assert!(patch >= 22 * 12, "{rgb:?}: {patch} legend-patch pixels");
    }
}

#[test]
fn unreachable_rate_is_a_result_not_a_failure() {
    let (code, out, err) = irsbot(&["plan", "worlds/paper.toml", "--rmin-gbps", "40", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("JSON");
    assert_eq!(v["feasible"], false);
    assert_eq!(v["status"], "infeasible");
    assert!(v["initial"].is_null());
    assert!(v["avg_rate_bps_model"].as_f64().expect("best rate") > 0.0);
    let (code, out, _) = irsbot(&["plan", "worlds/paper.toml", "--rmin-gbps", "40"]);
    assert_eq!(code, 0);
    assert!(out.contains("INFEASIBLE"), "{out}");
}

#[test]
fn bad_flags_are_input_errors() {
    let (code, _, err) = irsbot(&["plan", "worlds/paper.toml", "--rmin-gbps", "-1"]);
    assert_eq!(code, 2, "{err}");
    let (code, _, _) = irsbot(&["plan", "worlds/paper.toml", "--obstacles", "nowhere"]);
    assert_eq!(code, 2);
    let (code, _, _) = irsbot(&[
        "plan",
        "worlds/paper.toml",
        "--png",
        "/nonexistent-dir/x.png",
    ]);
    assert_eq!(code, 3);
}

/// No silent clamp (issue 19 §5): a `--qos-confidence` that `--qos-trials` verification
/// episodes cannot certify is refused by `plan`, `run` and `sweep` alike (exit 2) with the
/// flag, P, the best bound those trials give, 0.05^(1/N), and the trials it needs,
/// ⌈ln 0.05 / ln P⌉; the trials it names are then accepted; 0 trials are refused.
#[test]
fn an_uncertifiable_confidence_is_refused_with_the_trials_it_needs() {
    let refused = |p: &str, n: usize, best: &str, need: usize| {
        format!(
            "error: <command line>: --qos-confidence: P = {p} cannot be certified by {n} \
             verification trials: even {n} of {n} successes give a one-sided 95% \
             Clopper–Pearson lower bound of {best}; it needs at least {need} trials \
             (--qos-trials {need})\n"
        )
    };
    let sweep_out = std::env::temp_dir().join(format!("irsbot-qt-{}.jsonl", std::process::id()));
    let sweep_out = sweep_out.to_str().unwrap();
    let cases: [(&[&str], String); 4] = [
        (
            &["plan", "worlds/paper.toml", "--qos-confidence", "0.998"],
            refused("0.998", 1000, "0.997009", 1497),
        ),
        (
            &[
                "run",
                "worlds/paper.toml",
                "--qos-confidence",
                "0.95",
                "--qos-trials",
                "58",
            ],
            refused("0.95", 58, "0.949661", 59),
        ),
        (
            &[
                "sweep",
                "worlds/paper.toml",
                "--seeds",
                "0..1",
                "--out",
                sweep_out,
                "--qos-confidence",
                "0.9999",
                "--rate-model",
                "paper",
            ],
            refused("0.9999", 1000, "0.997009", 29956),
        ),
        (
            &[
                "plan",
                "worlds/paper.toml",
                "--qos-confidence",
                "0.9",
                "--qos-trials",
                "0",
            ],
            "error: <command line>: --qos-trials: 0 verification episodes certify nothing: \
             give at least 1\n"
                .to_string(),
        ),
    ];
    for (args, want) in cases {
        let (code, _, err) = irsbot(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert_eq!(err, want, "{args:?}");
    }
    assert!(!std::path::Path::new(sweep_out).exists());
    // The trials it names certify it: the plan runs and reports them.
    let (code, out, err) = irsbot(&[
        "plan",
        "worlds/paper.toml",
        "--qos-confidence",
        "0.998",
        "--qos-trials",
        "1497",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["qos_trials"], 1497, "{v}");
}

/// The plan JSON without its wall-clock keys.
fn plan_without_timings(args: &[&str]) -> serde_json::Value {
    let (code, out, err) = irsbot(args);
    assert_eq!(code, 0, "{err}");
    let mut v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON object");
    v.as_object_mut()
        .expect("an object")
        .retain(|k, _| !k.ends_with("_ms"));
    if let Some(its) = v["iterations"].as_array_mut() {
        for it in its {
            it.as_object_mut().expect("an object").remove("solve_ms");
        }
    }
    v
}

#[test]
fn the_default_promise_is_certified_and_the_mean_and_the_papers_planner_are_one_flag_away() {
    // The default: a chance-constrained plan whose verification certifies 0.95.
    let default = plan_without_timings(&["plan", "worlds/paper.toml", "--json"]);
    assert_eq!(default["qos"], "model+p0.95");
    assert_eq!(default["qos_held"], true);
    assert!(default["qos_success_lower_bound"].as_f64().unwrap() >= 0.95);
    // `--qos-confidence off`: the plan on the mean alone, which promises no probability.
    let mean = plan_without_timings(&[
        "plan",
        "worlds/paper.toml",
        "--json",
        "--qos-confidence",
        "off",
    ]);
    assert_eq!(mean["qos"], "model");
    assert!(mean["qos_success_lower_bound"].is_null());
    assert!(mean["energy_j"].as_f64() < default["energy_j"].as_f64());
    // `--paper` is the paper's planner: the three model flags and the mean promise.
    let paper = plan_without_timings(&["plan", "worlds/paper.toml", "--json", "--paper"]);
    let spelled = plan_without_timings(&[
        "plan",
        "worlds/paper.toml",
        "--json",
        "--rate-model",
        "paper",
        "--starts",
        "paper",
        "--energy-model",
        "paper",
        "--qos-confidence",
        "off",
    ]);
    assert_eq!(paper, spelled);
    assert_eq!(paper["rate_model"], "paper");
}

/// `--p4-distances cones` (each distance its exact cone) and the default majorised rows reach
/// the same plan up to the SCO's own accuracy: both stop where the polish's relative energy
/// change is below ε/10 = 10⁻³ (the raise's re-solve too), at the same fixed points (the
/// majoriser's value and gradient are the distance's at the previous iterate), so their
/// energies differ by less than that; both meet r_min. An unknown form is refused by name.
#[test]
fn p4_distances_cones_and_majorised_reach_the_same_plan() {
    let energy = |form: &str| {
        let (code, out, err) = irsbot(&[
            "plan",
            "worlds/paper.toml",
            "--json",
            "--p4-distances",
            form,
        ]);
        assert_eq!(code, 0, "{form}: {err}");
        let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON object");
        assert_eq!(v["feasible"], true, "{form}");
        assert!(v["avg_rate_bps_model"].as_f64().expect("rate") >= 1.5e9 * (1.0 - 1e-6));
        v["energy_j"].as_f64().expect("energy")
    };
    let (maj, cones) = (energy("majorised"), energy("cones"));
    assert!((maj - cones).abs() <= 1e-3 * cones, "{maj} vs {cones}");
    let (code, _, err) = irsbot(&["plan", "worlds/paper.toml", "--p4-distances", "exact"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("--p4-distances") && err.contains("exact"),
        "{err}"
    );
}

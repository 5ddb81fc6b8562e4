//! Collision regression corpus (issue 4 §6): every `worlds/regression/*.expect.toml` names a
//! world and runs; each run is planned and simulated (or its waypoints fed directly to the
//! tracker) and its outcome checked against the expectation beside it.

use std::path::{Path, PathBuf};

use irsbot::geometry::Vec2;
use irsbot::pipeline;
use irsbot::plan::{ObstacleMode, PlanOptions};
use irsbot::sim::{run_episode, Episode, EpisodeOptions};
use irsbot::world::{Overrides, World};
use serde::Deserialize;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExpectFile {
    world: String,
    run: Vec<Run>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Run {
    name: String,
    #[serde(default)]
    obstacles: Option<String>,
    #[serde(default)]
    irs_elements: Option<i64>,
    #[serde(default)]
    rate_min_gbps: Option<f64>,
    /// "paper": the paper's rate model and starts (the defect demonstrations); default: what
    /// `irsbot run` plans with.
    #[serde(default)]
    planner: Option<String>,
    /// "straight": the start-goal line at constant speed, fed directly to the tracker.
    #[serde(default)]
    waypoints: Option<String>,
    expect: Expect,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Expect {
    feasible: Option<bool>,
    collisions: Option<usize>,
    collisions_at_least: Option<usize>,
    first_collision_s: Option<[f64; 2]>,
    deepest_penetration_below_m: Option<f64>,
    min_clearance_above_m: Option<f64>,
    min_clearance_below_m: Option<f64>,
    /// |exact-map throughput along the realised path − the plan's own time integral| over the
    /// latter, at most this (%): the robot delivers the radio the plan promised.
    rate_map_integral_within_pct: Option<f64>,
    /// Realised throughput (bits over K·Δt) at least this (Gbit/s).
    throughput_above_gbps: Option<f64>,
    /// (realised − planned)/planned energy at most this (%).
    energy_gap_below_pct: Option<f64>,
    /// |realised − planned| / planned below this (%): the planned energy predicts the realised.
    #[serde(default)]
    energy_gap_within_pct: Option<f64>,
}

fn corpus() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("worlds/regression");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("worlds/regression")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(".expect.toml"))
        .collect();
    v.sort();
    v
}

fn straight(world: &World) -> Vec<Vec2> {
    let (a, b) = (world.robot.start_m, world.robot.goal_m);
    let k = world.mission.timeslots;
    (0..=k)
        .map(|i| a + (b - a) * (i as f64 / k as f64))
        .collect()
}

/// Runs one case; returns a description of every expectation that failed.
fn check(file: &Path, ex: &ExpectFile, run: &Run) -> Vec<String> {
    let world_path = file.parent().expect("dir").join(&ex.world);
    let base = World::from_file(&world_path).expect("world");
    let world = base
        .with_overrides(&Overrides {
            irs_elements: run.irs_elements,
            rate_min_gbps: run.rate_min_gbps,
            seed: None,
        })
        .expect("overrides");
    let mode = match run.obstacles.as_deref() {
        None | Some("segments") => ObstacleMode::Segments,
        Some("waypoints") => ObstacleMode::Waypoints,
        Some(o) => panic!("{}: unknown obstacles mode {o}", file.display()),
    };
    let mut plan_integral: Option<f64> = None;
    let (feasible, ep): (bool, Option<Episode>) = match run.waypoints.as_deref() {
        Some("straight") => {
            let wps = straight(&world);
            let ep =
                run_episode(&world, &wps, &EpisodeOptions::default(), &mut ()).expect("episode");
            (true, Some(ep))
        }
        Some(w) => panic!("{}: unknown waypoints {w}", file.display()),
        None => {
            // The pipeline `irsbot run` uses: map, fit, plan with the QoS options, episode.
            let base = match run.planner.as_deref() {
                None => PlanOptions::default(),
                Some("paper") => PlanOptions::paper(),
                Some(p) => panic!("{}: unknown planner {p}", file.display()),
            };
            let opts = pipeline::Options {
                plan: PlanOptions {
                    obstacles: mode,
                    ..base
                },
                ..Default::default()
            };
            let run = pipeline::run(&world, &opts).expect("pipeline");
            plan_integral = Some(run.plan.plan().avg_rate_bps_map_integral);
            (run.plan.plan().feasible(), run.report.episode)
        }
    };
    let mut fails = Vec::new();
    let e = &run.expect;
    if let Some(f) = e.feasible {
        if f != feasible {
            fails.push(format!("feasible {feasible}, expected {f}"));
        }
    }
    let Some(ep) = ep else {
        if e.collisions.is_some() || e.collisions_at_least.is_some() {
            fails.push("no episode ran".into());
        }
        return fails;
    };
    let n = ep.collision_count();
    if let Some(c) = e.collisions {
        if n != c {
            fails.push(format!("{n} collisions, expected {c}: {:?}", ep.collisions));
        }
    }
    if let Some(c) = e.collisions_at_least {
        if n < c {
            fails.push(format!("{n} collisions, expected at least {c}"));
        }
    }
    if let Some([lo, hi]) = e.first_collision_s {
        match ep.first_collision_s {
            Some(t) if (lo..=hi).contains(&t) => {}
            t => fails.push(format!(
                "first collision at {t:?}, expected in [{lo}, {hi}]"
            )),
        }
    }
    if let Some(d) = e.deepest_penetration_below_m {
        if ep.deepest_penetration_m >= d {
            fails.push(format!(
                "penetration {} m, expected < {d}",
                ep.deepest_penetration_m
            ));
        }
    }
    if let Some(pct) = e.rate_map_integral_within_pct {
        match plan_integral {
            Some(p) => {
                let d = 100.0 * (ep.avg_rate_bps_map - p).abs() / p;
                if d > pct {
                    fails.push(format!(
                        "exact-map throughput along the realised path {:.4} Gbit/s is {d:.2}% \
                         from the plan's {:.4} Gbit/s, expected within {pct}%",
                        ep.avg_rate_bps_map / 1e9,
                        p / 1e9
                    ));
                }
            }
            None => fails.push("rate_map_integral_within_pct needs a planned run".into()),
        }
    }
    if let Some(g) = e.throughput_above_gbps {
        if ep.avg_rate_bps_realised < g * 1e9 {
            fails.push(format!(
                "realised throughput {:.4} Gbit/s, expected ≥ {g}",
                ep.avg_rate_bps_realised / 1e9
            ));
        }
    }
    if let Some(g) = e.energy_gap_below_pct {
        let gap = 100.0 * ep.energy_gap_j() / ep.energy_planned_j;
        if gap >= g {
            fails.push(format!(
                "energy gap {gap:+.2}% (planned {:.1} J, realised {:.1} J), expected < {g}%",
                ep.energy_planned_j, ep.energy_realised_j
            ));
        }
    }
    if let Some(g) = e.energy_gap_within_pct {
        let gap = 100.0 * ep.energy_gap_j() / ep.energy_planned_j;
        if gap.abs() >= g {
            fails.push(format!(
                "energy gap {gap:+.2}% (planned {:.1} J, realised {:.1} J), expected within ±{g}%",
                ep.energy_planned_j, ep.energy_realised_j
            ));
        }
    }
    let clear = ep.min_clearance_m.unwrap_or(f64::INFINITY);
    if let Some(c) = e.min_clearance_above_m {
        if clear <= c {
            fails.push(format!("min clearance {clear} m, expected > {c}"));
        }
    }
    if let Some(c) = e.min_clearance_below_m {
        if clear >= c {
            fails.push(format!("min clearance {clear} m, expected < {c}"));
        }
    }
    fails
}

#[test]
fn regression_corpus() {
    let files = corpus();
    assert!(files.len() >= 5, "corpus has {} cases", files.len());
    let mut failures = Vec::new();
    let mut runs = 0;
    for f in &files {
        let text = std::fs::read_to_string(f).expect("read");
        let ex: ExpectFile =
            toml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        for run in &ex.run {
            runs += 1;
            for fail in check(f, &ex, run) {
                failures.push(format!("{} / {}: {fail}", f.display(), run.name));
            }
        }
    }
    assert!(runs >= 12, "{runs} runs");
    // Every world of worlds/ is in the corpus (issue 11 §6).
    let named: Vec<String> = files
        .iter()
        .map(|f| {
            let ex: ExpectFile = toml::from_str(&std::fs::read_to_string(f).unwrap()).unwrap();
            let w = f.parent().unwrap().join(&ex.world);
            std::fs::canonicalize(w).unwrap().display().to_string()
        })
        .collect();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("worlds");
    for e in std::fs::read_dir(&dir).unwrap().filter_map(|e| e.ok()) {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "toml") {
            let c = std::fs::canonicalize(&p).unwrap().display().to_string();
            assert!(
                named.contains(&c),
                "{} has no expectations in worlds/regression/",
                p.display()
            );
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn same_seed_byte_identical_paper_recordings() {
    let world =
        World::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/paper.toml")).expect("paper");
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("regression");
    std::fs::create_dir_all(&dir).expect("dir");
    let (a, b) = (dir.join("paper-a.mcap"), dir.join("paper-b.mcap"));
    for p in [&a, &b] {
        let _ = std::fs::remove_file(p);
        let opts = pipeline::Options {
            recording: Some(p.clone()),
            ..Default::default()
        };
        let run = pipeline::run(&world, &opts).expect("run");
        assert!(run.plan.plan().feasible() && run.report.episode.is_some());
        assert_eq!(run.report.recording.as_deref(), Some(p.as_path()));
    }
    let (ba, bb) = (std::fs::read(&a).expect("a"), std::fs::read(&b).expect("b"));
    assert!(!ba.is_empty());
    assert!(ba == bb, "two recordings of the same seed differ");
}

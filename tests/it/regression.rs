//! Collision regression corpus (issue 4 §6): every `worlds/regression/*.expect.toml` names a
//! world and runs; each run is planned and simulated (or its waypoints fed directly to the
//! tracker) and its outcome checked against the expectation beside it. build.rs writes one test
//! per expectation file, named by its stem (`cargo test --test it regression::corner_cut`);
//! adding a case is adding a file (`worlds/README.md`).

use std::path::Path;

use irsbot::internals::world::World;
use irsbot::pipeline;

include!(concat!(env!("OUT_DIR"), "/regression_cases.rs"));

/// The checks of one expectation file.
mod corpus {
    use std::path::{Path, PathBuf};

    use irsbot::internals::geometry::Vec2;
    use irsbot::internals::plan::{ObstacleMode, PlanOptions};
    use irsbot::internals::sim::{run_episode, Episode, EpisodeOptions, SafetyMode};
    use irsbot::internals::world::{Overrides, World};
    use irsbot::pipeline::{self, ReplanMode, ReplanPolicy};
    use irsbot::{Confidence, QosOptions};
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub(super) struct ExpectFile {
        pub(super) world: String,
        /// "pass" (default): every expectation must hold. "known_failure": the expectations
        /// describe a failure that must keep happening as documented (`reason` says what it is).
        #[serde(default)]
        status: Option<String>,
        /// Why a known failure fails (required with `status = "known_failure"`).
        #[serde(default)]
        reason: Option<String>,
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
        /// "on" (default, as `irsbot run`) or "off": the safety layer (`--safety`).
        #[serde(default)]
        safety: Option<String>,
        /// The episode seed (`--seed`; default the world's `sim.seed`).
        #[serde(default)]
        seed: Option<u64>,
        /// "off" (default), "slot" or "shortfall": replanning (`--replan`).
        #[serde(default)]
        replan: Option<String>,
        /// The plan's `--qos-confidence` P (default: none, the mean promise with its margin).
        #[serde(default)]
        qos_confidence: Option<f64>,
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
        /// The realised throughput met r_min (true) or missed it (false).
        qos_met: Option<bool>,
        /// Collisions with blockers, exactly.
        blocker_collisions: Option<usize>,
        /// Collisions with blockers, at least.
        blocker_collisions_at_least: Option<usize>,
        /// (realised − the initial plan's energy)/the initial plan's energy above this (%).
        energy_overrun_above_pct: Option<f64>,
    }

    /// `worlds/regression/`.
    pub(super) fn dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("worlds/regression")
    }

    /// Reads `worlds/regression/<file>`.
    pub(super) fn read(file: &str) -> ExpectFile {
        let path = dir().join(file);
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        toml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    }

    /// Runs every run of `worlds/regression/<file>` and fails with every expectation missed;
    /// a known failure fails when it no longer fails as its expectations document.
    pub(super) fn run_case(file: &str) {
        let ex = read(file);
        assert!(!ex.run.is_empty(), "{file} has no [[run]]");
        let known_failure = match ex.status.as_deref() {
            None | Some("pass") => false,
            Some("known_failure") => true,
            Some(s) => panic!("{file}: status {s:?} is neither \"pass\" nor \"known_failure\""),
        };
        if known_failure {
            assert!(
                ex.reason.as_deref().is_some_and(|r| !r.trim().is_empty()),
                "{file}: a known failure needs a reason = \"...\" saying how it fails"
            );
        }
        let path = dir().join(file);
        let failures: Vec<String> = ex
            .run
            .iter()
            .flat_map(|run| {
                check(&path, &ex, run)
                    .into_iter()
                    .map(move |fail| format!("{file} / {}: {fail}", run.name))
            })
            .collect();
        if known_failure {
            assert!(
                failures.is_empty(),
                "{file} is a known failure ({}) that no longer fails as documented:\n{}\n\
                 If it is fixed: set status = \"pass\" in worlds/regression/{file}, drop its \
                 reason and write the expectations of the passing run (e.g. collisions = 0 \
                 instead of collisions_at_least = 1). If it now fails another way, update the \
                 expectations to the new failure.",
                ex.reason.as_deref().unwrap_or_default(),
                failures.join("\n")
            );
        } else {
            assert!(failures.is_empty(), "{}", failures.join("\n"));
        }
    }

    fn replan_mode(file: &Path, run: &Run) -> ReplanMode {
        match run.replan.as_deref() {
            None | Some("off") => ReplanMode::Off,
            Some("slot") => ReplanMode::Slot,
            Some("shortfall") => ReplanMode::Shortfall,
            Some(r) => panic!("{}: unknown replan {r}", file.display()),
        }
    }

    fn straight(world: &World) -> Vec<Vec2> {
        let (a, b) = (world.robot.start_m, world.robot.goal_m);
        let k = world.mission.timeslots;
        (0..=k)
            .map(|i| a + (b - a) * (i as f64 / k as f64))
            .collect()
    }

    /// What a run gave: the plan's verdict, and the expectations its episode missed (`None`
    /// when no episode ran).
    struct Outcome {
        feasible: bool,
        episode_fails: Option<Vec<String>>,
    }

    /// The expectations an episode missed; `plan_integral` is the plan's time integral of the
    /// exact-map rate (bit/s; planned runs only).
    fn episode_fails<R>(e: &Expect, ep: &Episode<R>, plan_integral: Option<f64>) -> Vec<String> {
        let mut fails = contacts(e, ep);
        fails.extend(radio_and_energy(e, ep, plan_integral));
        fails
    }

    /// Plans and simulates one run (or feeds its waypoints to the tracker).
    fn execute(file: &Path, ex: &ExpectFile, run: &Run) -> Outcome {
        let world_path = file.parent().expect("dir").join(&ex.world);
        let base = World::from_file(&world_path).expect("world");
        let world = base
            .with_overrides(&Overrides {
                irs_elements: run.irs_elements,
                rate_min_gbps: run.rate_min_gbps,
                seed: run.seed,
            })
            .expect("overrides");
        let base_mode = match run.planner.as_deref() {
            Some("paper") => PlanOptions::paper().obstacles,
            _ => PlanOptions::default().obstacles,
        };
        let mode = match run.obstacles.as_deref() {
            None => base_mode,
            Some("reference") => ObstacleMode::Reference,
            Some("segments") => ObstacleMode::Segments,
            Some("waypoints") => ObstacleMode::Waypoints,
            Some(o) => panic!("{}: unknown obstacles mode {o}", file.display()),
        };
        let safety = match run.safety.as_deref() {
            None | Some("on") => SafetyMode::On,
            Some("off") => SafetyMode::Off,
            Some(s) => panic!("{}: unknown safety {s}", file.display()),
        };
        match run.waypoints.as_deref() {
            Some("straight") => {
                let wps = straight(&world);
                let opts = EpisodeOptions {
                    safety,
                    ..Default::default()
                };
                let ep = run_episode(&world, &wps, &opts, &mut ()).expect("episode");
                Outcome {
                    feasible: true,
                    episode_fails: Some(episode_fails(&run.expect, &ep, None)),
                }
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
                    qos: QosOptions {
                        confidence: run
                            .qos_confidence
                            .map(|p| Confidence::new(p).expect("qos_confidence")),
                        ..Default::default()
                    },
                    episode: pipeline::EpisodeConfig {
                        safety,
                        replan: ReplanPolicy {
                            mode: replan_mode(file, run),
                            confidence: None,
                        },
                        ..Default::default()
                    },
                };
                let out = pipeline::run(&world, &opts).expect("pipeline");
                let plan_integral = Some(out.plan.plan().avg_rate_bps_map_integral);
                Outcome {
                    feasible: out.plan.plan().feasible(),
                    episode_fails: out
                        .report
                        .episode
                        .map(|ep| episode_fails(&run.expect, &ep, plan_integral)),
                }
            }
        }
    }

    /// Runs one case; returns a description of every expectation that failed.
    fn check(file: &Path, ex: &ExpectFile, run: &Run) -> Vec<String> {
        let out = execute(file, ex, run);
        let feasible = out.feasible;
        let mut fails = Vec::new();
        let e = &run.expect;
        if let Some(f) = e.feasible {
            if f != feasible {
                fails.push(format!("feasible {feasible}, expected {f}"));
            }
        }
        let Some(episode_fails) = out.episode_fails else {
            if e.collisions.is_some()
                || e.collisions_at_least.is_some()
                || e.blocker_collisions_at_least.is_some()
                || e.qos_met.is_some()
            {
                fails.push("no episode ran".into());
            }
            return fails;
        };
        fails.extend(episode_fails);
        fails
    }

    /// The expectations on contacts and clearance.
    fn contacts<R>(e: &Expect, ep: &Episode<R>) -> Vec<String> {
        let mut fails = Vec::new();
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
        if let Some(c) = e.blocker_collisions {
            if ep.blocker_collisions != c {
                fails.push(format!(
                    "{} blocker collisions, expected {c}",
                    ep.blocker_collisions
                ));
            }
        }
        if let Some(c) = e.blocker_collisions_at_least {
            if ep.blocker_collisions < c {
                fails.push(format!(
                    "{} blocker collisions, expected at least {c}",
                    ep.blocker_collisions
                ));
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

    /// The expectations on the radio delivered and the energy spent.
    fn radio_and_energy<R>(e: &Expect, ep: &Episode<R>, plan_integral: Option<f64>) -> Vec<String> {
        let mut fails = Vec::new();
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
        if let Some(q) = e.qos_met {
            if ep.qos_met != q {
                fails.push(format!(
                    "QoS met {}, expected {q} (realised {:.4} Gbit/s, r_min {:.4})",
                    ep.qos_met,
                    ep.avg_rate_bps_realised / 1e9,
                    ep.rate_min_bps / 1e9
                ));
            }
        }
        if let Some(g) = e.energy_overrun_above_pct {
            let over = 100.0 * (ep.energy_realised_j / ep.energy_planned_initial_j - 1.0);
            if over <= g {
                fails.push(format!(
                    "energy {over:+.2}% over the initial plan's {:.1} J, expected above {g}%",
                    ep.energy_planned_initial_j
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
        fails
    }
}

/// build.rs generated a test for every expectation file there is, and nothing else (a stale
/// generation would miss a case added since).
#[test]
fn the_generated_cases_are_the_files() {
    let mut files: Vec<String> = std::fs::read_dir(corpus::dir())
        .expect("worlds/regression")
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|f| f.ends_with(".expect.toml"))
        .collect();
    files.sort();
    assert_eq!(files, CASES);
    assert!(CASES.len() >= 5, "corpus has {} cases", CASES.len());
}

/// Every world of `worlds/` and of `worlds/regression/` is named by an expectation file
/// (issue 11 §6).
#[test]
fn every_world_has_expectations() {
    let canonical = |p: &Path| std::fs::canonicalize(p).unwrap().display().to_string();
    let named: Vec<String> = CASES
        .iter()
        .map(|f| canonical(&corpus::dir().join(corpus::read(f).world)))
        .collect();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("worlds");
    for dir in [root.clone(), root.join("regression")] {
        for e in std::fs::read_dir(&dir).unwrap().filter_map(|e| e.ok()) {
            let p = e.path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if name.ends_with(".toml") && !name.ends_with(".expect.toml") {
                assert!(
                    named.contains(&canonical(&p)),
                    "{} has no expectations in worlds/regression/",
                    p.display()
                );
            }
        }
    }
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
            episode: pipeline::EpisodeConfig {
                recording: Some(p.clone()),
                ..Default::default()
            },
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

//! Issue 21, long horizons: the paper world over the same 30 s with K = 1 000 and 3 000 slots
//! (`benches/worlds/`) is accepted, its graph is coarsened in time and refined to K + 1
//! feasible waypoints, K = 1 000 plans, and a long plan stops cleanly on SIGINT.
use std::io::BufRead;
use std::path::Path;
use std::process::{Command, Stdio};

use irsbot::internals::geometry::Vec2;
use irsbot::internals::plan::graph::{refine, segment_clear, TimeGraph};
use irsbot::internals::plan::{plan, PlanOptions, Problem, Promise};
use irsbot::internals::world::World;
use proptest::prelude::*;

fn long(k: usize) -> World {
    World::from_file(
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("benches/worlds/paper-k{k}.toml")),
    )
    .expect("the long-horizon world is valid")
}

/// K + 1 waypoints from the start to the goal, each slot at most D_max along a segment clear
/// of every inflated ellipse.
fn check_path(w: &World, p: &[Vec2]) {
    let problem = Problem::from_world(w);
    assert_eq!(p.len(), w.mission.timeslots + 1);
    assert_eq!(p[0], w.robot.start_m);
    assert_eq!(p[p.len() - 1], w.robot.goal_m);
    for s in p.windows(2) {
        assert!((s[1] - s[0]).norm() <= w.d_max_m() * (1.0 + 1e-9));
        assert!(segment_clear(&problem, s[0], s[1]));
    }
}

#[test]
fn k3000_is_coarsened_in_time_and_its_walks_are_feasible() {
    let w = long(3000);
    let problem = Problem::from_world(&w);
    let mut g = TimeGraph::build(&problem).expect("graph");
    // D_max = 0.03 m on a 0.25 m grid: m = ⌈2√2·0.25/0.03⌉ = 24 slots per graph step.
    assert_eq!(g.steps(), 3000 / 24);
    assert_eq!(g.step_slots.iter().sum::<usize>(), 3000);
    assert!(g.step_slots.iter().all(|&n| n >= 24));
    assert_eq!(g.resolution_m, 0.25);
    let me = g.min_energy(&problem).expect("ME");
    check_path(&w, &me);
    let rates = irsbot::internals::plan::node_map_rates(&problem, &g.nodes);
    let mr = g.max_rate(&rates).expect("MR");
    check_path(&w, &mr);
}

#[test]
fn k1000_plans_every_slot_within_d_max() {
    let w = long(1000);
    let problem = Problem::from_world(&w);
    let promise = Promise::los_aware_for(&problem);
    let p = plan(&problem, promise, &PlanOptions::default());
    assert!(p.feasible(), "{:?}: {}", p.status, p.message);
    check_path(&w, &p.waypoints);
    let r_min = w.mission.rate_min_bps;
    assert!(p.avg_rate_bps_model >= r_min * (1.0 - 1e-6));
    // SCO never ends dearer than the start it ran from.
    let start = p.iterations.first().expect("the start").energy_j;
    assert!(
        p.energy_j <= start * (1.0 + 1e-9),
        "{} > {start}",
        p.energy_j
    );
}

proptest! {
    /// The refinement keeps the coarse points exactly (the ends included), has Σ n_j + 1
    /// waypoints, and moves L_j/n_j per slot along step j's own segment: at most D_max when
    /// L_j ≤ m·D_max and n_j ≥ m, as on the graph.
    #[test]
    fn refinement_keeps_the_nodes_and_cuts_each_step_evenly(
        pts in prop::collection::vec((0.0f64..50.0, 0.0f64..30.0), 2..12),
        slots in prop::collection::vec(1usize..40, 11),
        d_max in 0.01f64..1.0,
    ) {
        let n_steps = pts.len() - 1;
        let step_slots = &slots[..n_steps];
        let m = *step_slots.iter().min().expect("one step at least");
        // Coarse points at most m·D_max apart: scale the random walk down to fit.
        let raw: Vec<Vec2> = pts.iter().map(|&(x, y)| Vec2::new(x, y)).collect();
        let longest = raw.windows(2).map(|s| (s[1] - s[0]).norm()).fold(0.0f64, f64::max);
        let scale = if longest > 0.0 { (m as f64 * d_max / longest).min(1.0) } else { 1.0 };
        let coarse: Vec<Vec2> = raw.iter().map(|&p| raw[0] + (p - raw[0]) * scale).collect();
        let fine = refine(&coarse, step_slots);
        prop_assert_eq!(fine.len(), step_slots.iter().sum::<usize>() + 1);
        prop_assert_eq!(fine[0], coarse[0]);
        prop_assert_eq!(fine[fine.len() - 1], coarse[n_steps]);
        let mut at = 0;
        for (j, &n) in step_slots.iter().enumerate() {
            prop_assert_eq!(fine[at], coarse[j]);
            let (p, q) = (coarse[j], coarse[j + 1]);
            let l = (q - p).norm();
            for s in at..at + n {
                let step = (fine[s + 1] - fine[s]).norm();
                prop_assert!((step - l / n as f64).abs() <= 1e-9 * (1.0 + l));
                prop_assert!(step <= d_max * (1.0 + 1e-9));
                // On the segment p→q: the cross product with its direction vanishes.
                let cross = (q - p).perp(&(fine[s + 1] - p));
                prop_assert!(cross.abs() <= 1e-9 * (1.0 + l * l));
            }
            at += n;
        }
    }
}

/// SIGINT during a long plan (`--json --png`, K = 1000: several seconds even in release, where
/// K = 300 now plans in under one and would finish before its progress shows): once its progress
/// shows (after one second), the signal stops it with exit code 130 and the message, nothing
/// on stdout and no figure.
#[cfg(unix)]
#[test]
fn sigint_stops_a_long_plan_and_writes_nothing() {
    let dir = std::env::temp_dir().join(format!("irsbot-sigint-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let png = dir.join("plan.png");
    let mut child = Command::new(env!("CARGO_BIN_EXE_irsbot"))
        .args([
            "plan",
            "benches/worlds/paper-k1000.toml",
            "--json",
            "--progress",
            "lines",
        ])
        .arg("--png")
        .arg(&png)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run irsbot");
    let mut err = std::io::BufReader::new(child.stderr.take().expect("stderr"));
    let mut first = String::new();
    err.read_line(&mut first).expect("a progress line");
    assert!(first.starts_with("plan: "), "{first:?}");
    let pid = libc::pid_t::try_from(child.id()).expect("pid");
    // SAFETY: sends SIGINT to the child this test spawned and still owns.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGINT) }, 0);
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).expect("stderr");
    let out = child.wait_with_output().expect("wait");
    assert_eq!(out.status.code(), Some(130), "stderr: {first}{rest}");
    assert!(out.stdout.is_empty(), "stdout: {:?}", out.stdout);
    let last = rest.lines().last().unwrap_or("");
    assert!(
        last.starts_with("error: interrupted: the plan of ")
            && last.ends_with("nothing was written"),
        "{rest}"
    );
    assert!(!png.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--json --progress lines` on a plan of a few seconds: stdout is one JSON document, stderr
/// holds only progress lines, and at least one once the plan ran past the first second.
#[test]
fn progress_goes_to_stderr_and_json_stays_one_document() {
    let out = Command::new(env!("CARGO_BIN_EXE_irsbot"))
        .args([
            "plan",
            "benches/worlds/paper-k100.toml",
            "--json",
            "--progress",
            "lines",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run irsbot");
    assert_eq!(out.status.code(), Some(0));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON document");
    assert_eq!(json["status"], "converged");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.lines().all(|l| l.starts_with("plan: ")), "{err}");
    let elapsed_ms = json["elapsed_ms"].as_f64().expect("elapsed_ms");
    if elapsed_ms > 1500.0 {
        // "plan: SCO iteration 3, energy 2033.34 J, QoS score 1.5200 Gbit/s (2.0 s)"
        let sco = err
            .lines()
            .find(|l| l.starts_with("plan: SCO iteration "))
            .unwrap_or_else(|| panic!("no SCO line: {err}"));
        assert!(
            sco.contains(" J, QoS score ") && sco.contains(" Gbit/s (") && sco.ends_with(" s)"),
            "{sco}"
        );
    }
}

/// A raised watch ends the plan as `Cancelled` (not feasible): before the graph, or at the
/// check after the first SCO iteration it reported, keeping that iterate.
#[test]
fn a_raised_watch_cancels_the_plan_at_its_next_check() {
    use irsbot::internals::cancel::{Progress, Watch};
    use irsbot::internals::plan::PlanStatus;
    use std::sync::{Arc, Mutex};
    let w = crate::plan_common::paper();
    let problem = Problem::from_world(&w);
    let promise = Promise::los_aware_for(&problem);
    let raised = irsbot::CancelToken::new();
    raised.cancel();
    let opts = PlanOptions {
        watch: Watch {
            cancel: raised,
            sink: None,
        },
        ..PlanOptions::default()
    };
    let p = plan(&problem, promise, &opts);
    assert_eq!(p.status, PlanStatus::Cancelled, "{}", p.message);
    assert!(!p.feasible() && p.waypoints.is_empty());

    let token = irsbot::CancelToken::new();
    let seen: Arc<Mutex<Vec<&'static str>>> = Arc::default();
    let (t2, s2) = (token.clone(), Arc::clone(&seen));
    let opts = PlanOptions {
        watch: Watch {
            cancel: token,
            sink: Some(Arc::new(move |p: &Progress| {
                s2.lock().expect("not poisoned").push(p.stage);
                if p.stage == "SCO" {
                    assert!(p.iteration >= 1 && p.energy_j.is_some() && p.score_bps.is_some());
                    t2.cancel();
                }
            })),
        },
        ..PlanOptions::default()
    };
    let p = plan(&problem, promise, &opts);
    assert_eq!(p.status, PlanStatus::Cancelled, "{}", p.message);
    let seen = seen.lock().expect("not poisoned").clone();
    assert_eq!(&seen[..2], &["graph", "initial paths"], "{seen:?}");
    assert!(seen.contains(&"SCO"), "{seen:?}");
}

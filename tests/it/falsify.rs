//! The falsifier (issue 20 §5, docs/falsify.md) on a short factory
//! (`tests/it/fixtures/falsify_small.toml`): deterministic, shrinking that keeps the failure and
//! never adds a blocker, written worlds that reproduce it, a resumed journal that gives the
//! uninterrupted result, and bad flags refused.
use std::path::{Path, PathBuf};
use std::process::Command;

use irsbot::experiments::falsify::{self, FalsifyOptions, FalsifyReport, Objective};
use irsbot::experiments::sweep::Shard;
use irsbot::internals::sim::SafetyMode;
use irsbot::internals::world::World;
use irsbot::{pipeline, CancelToken, Confidence, QosOptions};

const WORLD: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/it/fixtures/falsify_small.toml"
);

fn world() -> World {
    World::from_file(WORLD).expect("the small factory")
}

/// A fresh output directory for `name`.
fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("falsify")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `irsbot falsify`'s defaults with the safety layer off (as the CLI: `--qos-confidence 0.95`).
fn options(out: PathBuf, objective: Objective, budget: usize) -> FalsifyOptions {
    FalsifyOptions {
        objective,
        budget,
        seed: 7,
        shard: Shard::ALL,
        plan: Default::default(),
        qos: QosOptions {
            confidence: Some(Confidence::new(0.95).expect("P")),
            ..Default::default()
        },
        episode: pipeline::EpisodeConfig {
            safety: SafetyMode::Off,
            ..Default::default()
        },
        energy_tolerance: falsify::DEFAULT_ENERGY_TOLERANCE,
        added_person: true,
        out,
        resume: false,
    }
}

fn run(opts: &FalsifyOptions) -> FalsifyReport {
    falsify::falsify(&world(), opts, &|_| {}, &CancelToken::new()).expect("falsify")
}

/// θ and ρ of every evaluation, bit for bit.
fn trace(r: &FalsifyReport) -> Vec<(usize, Vec<u64>, u64)> {
    r.search
        .evaluations
        .iter()
        .map(|e| {
            (
                e.index,
                e.theta.iter().map(|t| t.to_bits()).collect(),
                e.outcome.rho.to_bits(),
            )
        })
        .collect()
}

#[test]
fn finds_shrinks_and_writes_a_reproducible_collision_deterministically() {
    let a = run(&options(out_dir("det-a"), Objective::Collision, 40));
    let b = run(&options(out_dir("det-b"), Objective::Collision, 40));
    // Deterministic: the same θ sequence, ρ, shrink and files.
    assert_eq!(trace(&a), trace(&b));
    let found = a
        .search
        .failure()
        .expect("a collision within 40 evaluations");
    assert!(found.outcome.rho < 0.0 && found.outcome.collisions >= 1);
    // The search stops at the generation of the first failure.
    assert!(a.search.evaluations.len() <= found.index + falsify::search::GENERATION);
    // The added person is in the scenarios (where the validator accepts its crossing).
    let with = a
        .search
        .evaluations
        .iter()
        .filter(|e| e.outcome.added_person)
        .count();
    assert!(with > 0, "no evaluation had the added person");
    let (sa, sb) = (
        a.shrink.as_ref().expect("shrunk"),
        b.shrink.as_ref().expect("shrunk"),
    );
    assert_eq!(sa.steps, sb.steps);
    // Shrinking keeps ρ < 0 and never adds a blocker (the added person counts).
    assert!(sa.outcome.rho < 0.0, "shrunk ρ = {}", sa.outcome.rho);
    let original = world().blockers.len() + 1;
    assert!(sa.blockers.0 <= original && sa.blockers.1 <= sa.blockers.0);
    assert_eq!(sa.scenario.file.blockers.len(), sa.blockers.1);
    let (wa, ea) = a.files.clone().expect("files");
    let (wb, eb) = b.files.clone().expect("files");
    for (x, y) in [(&wa, &wb), (&ea, &eb)] {
        assert_eq!(std::fs::read(x).expect("a"), std::fs::read(y).expect("b"));
    }
    // The written world validates and, run as `irsbot run` would with the same options,
    // reproduces the failure; its expectation says so.
    let w = World::from_file(&wa).expect("the minimal world validates");
    assert_eq!(w.blockers.len(), sa.blockers.1);
    assert_eq!(w.sim.seed, sa.scenario.seed());
    let opts = options(PathBuf::new(), Objective::Collision, 1);
    let r = pipeline::run(
        &w,
        &pipeline::Options {
            plan: opts.plan.clone(),
            qos: opts.qos,
            episode: opts.episode.clone(),
        },
    )
    .expect("run");
    let ep = r.report.episode.expect("an episode");
    assert!(
        ep.collision_count() >= 1,
        "the minimal world does not collide"
    );
    assert_eq!(ep.first_collision_s, sa.outcome.first_collision_s);
    let expect = std::fs::read_to_string(&ea).expect("expect");
    assert!(expect.contains("status = \"known_failure\"") && expect.contains("safety = \"off\""));
    assert!(expect.contains("collisions_at_least = 1"));
}

#[test]
fn a_resumed_journal_gives_the_uninterrupted_result() {
    // No failure (a budget 20 times the plan's energy): the whole budget, random search and
    // two cross-entropy generations.
    let mk = |name: &str| {
        let mut o = options(out_dir(name), Objective::Energy, 45);
        o.energy_tolerance = 20.0;
        o
    };
    let full = mk("resume-full");
    let a = run(&full);
    assert_eq!(a.search.evaluations.len(), 45);
    assert!(a.search.failure().is_none() && a.files.is_none());
    assert_eq!(a.search.cem_generations, 2);
    // An interrupted run: 27 complete lines and one cut short.
    let text = std::fs::read_to_string(&a.journal).expect("journal");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 45);
    let mut cut = lines[..27].join("\n");
    cut.push('\n');
    cut.push_str(&lines[27][..lines[27].len() / 2]);
    let mut resumed = mk("resume-cut");
    std::fs::create_dir_all(&resumed.out).expect("dir");
    let journal = falsify::journal_path(&resumed.out, Shard::ALL);
    std::fs::write(&journal, cut).expect("write");
    // Without --resume the journal is refused, and left alone.
    let refused = falsify::falsify(&world(), &resumed, &|_| {}, &CancelToken::new());
    assert!(refused.is_err_and(|e| e.to_string().contains("--resume")));
    resumed.resume = true;
    let b = run(&resumed);
    assert_eq!(b.journal_dropped, 1);
    assert_eq!(b.search.resumed, 27);
    assert_eq!(trace(&a), trace(&b));
    assert_eq!(
        std::fs::read_to_string(&journal)
            .expect("journal")
            .lines()
            .count(),
        45
    );
}

fn irsbot(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_irsbot"))
        .args(args)
        .output()
        .expect("irsbot")
}

#[test]
fn bad_flags_are_refused_naming_the_flag_and_write_nothing() {
    let out = out_dir("bad-flags");
    let o = out.to_str().expect("utf-8");
    for (args, flag) in [
        (vec!["--budget", "0"], "--budget"),
        (vec!["--budget", "5", "--shard", "3/2"], "--shard"),
        (
            vec!["--budget", "5", "--energy-tolerance", "-1"],
            "--energy-tolerance",
        ),
        (vec!["--budget", "5", "--jobs", "0"], "--jobs"),
        (vec!["--budget", "5", "--objective", "speed"], "--objective"),
    ] {
        let mut all = vec!["falsify", WORLD, "--out", o];
        all.extend(args);
        let r = irsbot(&all);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{all:?}: {err}");
        assert!(err.contains(flag), "{all:?}: {err}");
        assert!(!out.exists(), "{all:?} wrote {}", out.display());
    }
}

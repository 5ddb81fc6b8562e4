//! The falsifier's files: the minimal scenario as a standalone world file
//! `<world>-<objective>-<shard>.toml` (every drawn value pinned, `sim.seed` the episode's) and
//! its expectation `<stem>.expect.toml` in the format of `worlds/regression/`, with
//! `status = "known_failure"` and the expectations that document the failure.
use std::fmt::Write as _;
use std::path::PathBuf;

use super::shrink::ShrinkReport;
use super::{file_stem, Evaluation, FalsifyOptions, Objective};
use crate::experiments::ExperimentError;
use crate::plan::{EnergyModelKind, Starts};
use crate::rate_model::RateModelKind;
use crate::world::{World, WorldFile};

/// The world file of the minimal scenario, named `stem`, with a header saying where it came
/// from.
pub fn world_text(
    world: &World,
    file: &WorldFile,
    stem: &str,
    header: &str,
) -> Result<String, ExperimentError> {
    let mut f = file.clone();
    f.name = stem.to_string();
    let body = toml::to_string(&f).map_err(|e| ExperimentError::Input {
        path: world.source.clone(),
        problem: format!("the minimal world does not serialise: {e}"),
    })?;
    Ok(format!("{header}{body}"))
}

/// The `[[run]]` fields that reproduce the falsifier's planner and episode options, and the
/// options the expectation format cannot carry (named so that the file says so).
fn run_fields(opts: &FalsifyOptions) -> (String, Vec<&'static str>) {
    let mut s = String::new();
    let mut lost = Vec::new();
    let p = &opts.plan;
    let paper = p.rate_model == RateModelKind::Paper
        && p.starts == Starts::Paper
        && p.energy_model == EnergyModelKind::Paper;
    let default = p.rate_model == RateModelKind::LosAware
        && p.starts == Starts::Multi
        && p.energy_model == EnergyModelKind::Drive;
    if paper {
        s.push_str("planner = \"paper\"\n");
    } else if !default {
        lost.push("--rate-model/--starts/--energy-model (only all-default or --paper)");
    }
    let mode = serde_json::to_value(p.obstacles)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default();
    let _ = writeln!(s, "obstacles = \"{mode}\"");
    let _ = writeln!(s, "safety = \"{}\"", opts.episode.safety.name());
    let _ = writeln!(s, "replan = \"{}\"", opts.episode.replan.mode.name());
    if let Some(c) = opts.qos.confidence {
        let _ = writeln!(s, "qos_confidence = {}", c.get());
    }
    if opts.episode.replan.confidence.is_some() {
        lost.push("--replan-confidence");
    }
    if opts.qos.mode != crate::qos::QosMode::Model {
        lost.push("--qos map");
    }
    (s, lost)
}

/// The expectation file of the shrunk failure.
pub fn expect_text(
    opts: &FalsifyOptions,
    stem: &str,
    found: &Evaluation,
    s: &ShrinkReport,
    command: &str,
) -> String {
    let o = &s.outcome;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# Found by `{command}`: evaluation {} (ρ = {:.3e}), shrunk in {} evaluation(s) to {} of {} \
         blocker(s):",
        found.index, found.outcome.rho, s.tried, s.blockers.1, s.blockers.0
    );
    for step in &s.steps {
        let _ = writeln!(t, "# - {step}");
    }
    let (fields, lost) = run_fields(opts);
    if !lost.is_empty() {
        let _ = writeln!(
            t,
            "# Not carried by this format (the case runs with the defaults): {}.",
            lost.join(", ")
        );
    }
    let reason = match opts.objective {
        Objective::Collision => format!(
            "{} collision(s) ({} with blockers), the first at t = {:.3} s",
            o.collisions,
            o.blocker_collisions,
            o.first_collision_s.unwrap_or(f64::NAN)
        ),
        Objective::Qos => format!(
            "QoS missed: {:.2}% of the bits owed delivered",
            100.0 * (1.0 + o.qos_shortfall)
        ),
        Objective::Energy => format!(
            "energy overrun: realised {:.1} J against the plan's {:.1} J (+{:.1}%)",
            o.energy_realised_j,
            o.energy_planned_j,
            100.0 * (o.energy_realised_j / o.energy_planned_j - 1.0)
        ),
    };
    let _ = writeln!(t, "world = \"{stem}.toml\"");
    let _ = writeln!(t, "status = \"known_failure\"");
    let _ = writeln!(t, "reason = \"found by irsbot falsify: {reason}\"\n");
    let _ = writeln!(t, "[[run]]\nname = \"{}: {reason}\"", opts.objective.name());
    t.push_str(&fields);
    t.push_str("[run.expect]\nfeasible = true\n");
    match opts.objective {
        Objective::Collision => {
            let _ = writeln!(t, "collisions_at_least = 1");
            if o.blocker_collisions > 0 {
                let _ = writeln!(t, "blocker_collisions_at_least = 1");
            }
            if let Some(c) = o.first_collision_s {
                let lo = ((c - 0.05) * 100.0).floor() / 100.0;
                let hi = ((c + 0.05) * 100.0).ceil() / 100.0;
                let _ = writeln!(t, "first_collision_s = [{lo:.2}, {hi:.2}]");
            }
        }
        Objective::Qos => {
            let _ = writeln!(t, "qos_met = false");
        }
        Objective::Energy => {
            let _ = writeln!(
                t,
                "energy_overrun_above_pct = {}",
                100.0 * opts.energy_tolerance
            );
        }
    }
    t
}

/// Writes the minimal world and its expectation into `opts.out` (atomically).
pub(super) fn write(
    world: &World,
    opts: &FalsifyOptions,
    found: &Evaluation,
    s: &ShrinkReport,
) -> Result<(PathBuf, PathBuf), ExperimentError> {
    let stem = format!(
        "{}-{}-{}",
        file_stem(world),
        opts.objective.name(),
        opts.shard.index
    );
    let mode = serde_json::to_value(opts.plan.obstacles)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default();
    let command = format!(
        "irsbot falsify {} --budget {} --objective {} --seed {} --shard {}/{} --safety {} \
         --replan {} --obstacles {mode}{}{}",
        world
            .source
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
        opts.budget,
        opts.objective.name(),
        opts.seed,
        opts.shard.index,
        opts.shard.count,
        opts.episode.safety.name(),
        opts.episode.replan.mode.name(),
        if opts.plan.rate_model == RateModelKind::Paper {
            " --rate-model paper"
        } else {
            ""
        },
        if opts.added_person {
            " --added-person"
        } else {
            ""
        },
    );
    let header = format!(
        "# The minimal scenario of a failure found by `{command}` on {} (episode seed {}):\n\
         # every drawn value pinned. Its expectation is {stem}.expect.toml.\n",
        world.name,
        s.scenario.seed()
    );
    let world_file = opts.out.join(format!("{stem}.toml"));
    let expect_file = opts.out.join(format!("{stem}.expect.toml"));
    let wt = world_text(world, &s.scenario.file, &stem, &header)?;
    let et = expect_text(opts, &stem, found, s, &command);
    for (path, text) in [(&world_file, wt), (&expect_file, et)] {
        crate::fsutil::write_atomic(path, text.as_bytes()).map_err(|e| {
            ExperimentError::Output {
                path: path.clone(),
                reason: e.to_string(),
            }
        })?;
    }
    Ok((world_file, expect_file))
}

//! The falsifier (DESIGN §11, docs/falsify.md): a robustness-guided search of a world's
//! scenario space for an episode that fails, shrunk to a minimal scenario and written as a
//! standalone world file with its expectation, ready for `worlds/regression/`.
//!
//! The world is planned once ([`RadioStage`], [`PlanStage`], as a sweep does: the planner
//! knows neither the blockers nor the disturbance, so one plan serves every scenario); each
//! evaluation is one [`crate::pipeline::simulate`] of a variant world ([`space`]). The search is
//! [`search`] (random search, then the cross-entropy method), shrinking is [`shrink`], and
//! every evaluation is journalled ([`journal`]) so that a search is resumable; shard I of N
//! searches the random stream I.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::cancel::CancelToken;
use crate::experiments::sweep::Shard;
use crate::experiments::ExperimentError;
use crate::pipeline::{EpisodeConfig, PlanStage, RadioStage};
use crate::plan::PlanOptions;
use crate::qos::QosOptions;
use crate::world::World;

pub mod eval;
pub mod journal;
mod output;
pub mod search;
pub mod shrink;
pub mod space;

pub use eval::Outcome;
pub use output::{expect_text, world_text};

/// What counts as a failure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Objective {
    /// A collision of the robot; ρ = the least clearance, or minus the penetration.
    #[default]
    Collision,
    /// A missed QoS; ρ = (bits delivered − bits owed)/bits owed.
    Qos,
    /// An energy overrun; ρ = (budget − realised)/budget.
    Energy,
}

impl Objective {
    /// `collision`, `qos` or `energy`.
    pub fn name(self) -> &'static str {
        match self {
            Objective::Collision => "collision",
            Objective::Qos => "qos",
            Objective::Energy => "energy",
        }
    }
}

/// Default `--energy-tolerance`: the energy budget is the plan's energy × 1.2.
pub const DEFAULT_ENERGY_TOLERANCE: f64 = 0.2;

/// How a falsification runs.
#[derive(Debug, Clone)]
pub struct FalsifyOptions {
    /// What a failure is.
    pub objective: Objective,
    /// Evaluations at most (the search stops at the first failure).
    pub budget: usize,
    /// Seed of the search's draws.
    pub seed: u64,
    /// The shard: its index is the stream of the search's draws.
    pub shard: Shard,
    /// Planner options.
    pub plan: PlanOptions,
    /// QoS options.
    pub qos: QosOptions,
    /// How each episode runs (replanning, safety layer); its seed is each scenario's.
    pub episode: EpisodeConfig,
    /// The energy objective's budget is the plan's energy × (1 + this).
    pub energy_tolerance: f64,
    /// Add a person crossing the planned path (two more dimensions).
    pub added_person: bool,
    /// The output directory (journal, minimal world, expectation).
    pub out: PathBuf,
    /// Continue the journal in `out` instead of refusing it.
    pub resume: bool,
}

impl FalsifyOptions {
    /// The identity of a search, in every journal line: a journal belongs to one search.
    pub fn id(&self, world: &World) -> String {
        format!(
            "world={},objective={},seed={},shard={}/{},budget={},energy_tolerance={},added_person={},obstacles={:?},rate_model={},qos_confidence={},replan={},safety={}",
            world.name,
            self.objective.name(),
            self.seed,
            self.shard.index,
            self.shard.count,
            self.budget,
            self.energy_tolerance,
            self.added_person,
            self.plan.obstacles,
            self.plan.rate_model.name(),
            self.qos.confidence.map_or("none".into(), |c| c.get().to_string()),
            self.episode.replan.mode.name(),
            self.episode.safety.name()
        )
    }
}

/// One evaluation: its index, θ and outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// From 0.
    pub index: usize,
    /// θ ∈ [0, 1]^d.
    pub theta: Vec<f64>,
    /// What the episode gave.
    pub outcome: Outcome,
}

/// What a falsification did.
#[derive(Debug, Clone)]
pub struct FalsifyReport {
    /// The dimensions of θ, by name.
    pub dims: Vec<String>,
    /// The search.
    pub search: search::SearchResult,
    /// The shrunk failure, if one was found.
    pub shrink: Option<shrink::ShrinkReport>,
    /// The files written: the minimal world and its expectation.
    pub files: Option<(PathBuf, PathBuf)>,
    /// The journal.
    pub journal: PathBuf,
    /// Torn journal lines dropped on resuming.
    pub journal_dropped: usize,
}

/// The journal of shard `index` in `out`.
pub fn journal_path(out: &Path, shard: Shard) -> PathBuf {
    out.join(format!("falsify-{}.jsonl", shard.index))
}

/// Searches `world` for a failure of `opts.objective` (see the module docs); `progress` is told
/// the evaluations done.
pub fn falsify(
    world: &World,
    opts: &FalsifyOptions,
    progress: &(dyn Fn(usize) + Sync),
    cancel: &CancelToken,
) -> Result<FalsifyReport, ExperimentError> {
    let radio = RadioStage::build_for(world, opts.plan.rate_model, false);
    let plan = PlanStage::build(world, &radio, &opts.plan, &opts.qos);
    if !plan.plan().feasible() {
        return Err(ExperimentError::Input {
            path: world.source.clone(),
            problem: format!(
                "the plan is infeasible ({}): no episode to falsify",
                plan.plan().message
            ),
        });
    }
    let space = space::Space::new(
        world.file(),
        &plan.plan().waypoints,
        world.mission.slot_s,
        opts.added_person,
    );
    std::fs::create_dir_all(&opts.out).map_err(|e| ExperimentError::Output {
        path: opts.out.clone(),
        reason: format!("cannot create the directory: {e}"),
    })?;
    let journal_file = journal_path(&opts.out, opts.shard);
    let mut journal = journal::Journal::open(&journal_file, &opts.id(world), opts.resume)?;
    let ev = eval::Evaluator {
        world,
        radio: &radio,
        plan: &plan,
        config: &EpisodeConfig {
            cancel: cancel.clone(),
            ..opts.episode.clone()
        },
        objective: opts.objective,
        energy_tolerance: opts.energy_tolerance,
    };
    let valid = |f: &crate::world::WorldFile| eval::valid(world, f);
    let evaluate = |theta: &[f64]| ev.evaluate(&space.apply(theta, &valid));
    let result = search::search(
        space.dims().len(),
        opts.budget,
        opts.seed,
        opts.shard.index as u64,
        &evaluate,
        &mut journal,
        progress,
        cancel,
    )?;
    let (mut shrunk, mut files) = (None, None);
    if let Some(f) = result.failure() {
        let sc = space.apply(&f.theta, &valid);
        let s = shrink::shrink(sc, &|sc| ev.evaluate(sc), cancel)?;
        files = Some(output::write(world, opts, f, &s)?);
        shrunk = Some(s);
    }
    Ok(FalsifyReport {
        dims: space.dims().iter().map(space::Dim::name).collect(),
        search: result,
        shrink: shrunk,
        files,
        journal: journal_file,
        journal_dropped: journal.dropped,
    })
}

/// The world's name reduced to `[A-Za-z0-9_-]` (as recordings are named).
pub use crate::pipeline::file_stem;

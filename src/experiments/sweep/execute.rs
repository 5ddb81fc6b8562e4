//! Executing a sweep through the pipeline: the options every episode shares, the check of
//! every override before anything runs, and the stages shared by the episodes that use them.

use std::collections::BTreeMap;
use std::path::Path;

use rayon::prelude::*;

use super::{run, Combination, Grid};
use crate::cancel::CancelToken;
use crate::experiments::ExperimentError;
use crate::pipeline::{self, EpisodeSummary, PlanStage, RadioStage};
use crate::plan::PlanOptions;
use crate::qos::QosOptions;
use crate::world::{Overrides, World};

/// What every episode of a sweep shares beyond its combination.
#[derive(Debug, Clone, Default)]
pub struct SweepOptions {
    /// Planner options.
    pub plan: PlanOptions,
    /// QoS options.
    pub qos: QosOptions,
    /// How every episode runs (tracker gains, replanning); its `seed` and `recording` are
    /// each combination's, and the sweep's cancel token replaces its `cancel`.
    pub episode: pipeline::EpisodeConfig,
    /// Also write each episode's recording to `recordings/` (the default name of
    /// [`pipeline::default_recording_path`]).
    pub record: bool,
}

impl SweepOptions {
    /// The options as they enter [`Grid::options`]: a results file belongs to one set.
    pub fn id(&self) -> String {
        let name = |v: serde_json::Result<serde_json::Value>| {
            v.ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default()
        };
        format!(
            "obstacles={},qos={},qos_confidence={},rate_model={},starts={},energy_model={},replan={}",
            name(serde_json::to_value(self.plan.obstacles)),
            name(serde_json::to_value(self.qos.mode)),
            self.qos
                .confidence
                .map_or("none".to_string(), |p| p.to_string()),
            self.plan.rate_model.name(),
            name(serde_json::to_value(self.plan.starts)),
            self.plan.energy_model.name(),
            self.episode.replan.mode.name()
        ) + &self
            .episode
            .replan
            .confidence
            .map_or(String::new(), |p| format!(",replan_confidence={p}"))
            // The safety layer only when off: on a static world it never acts, so results of
            // the default and of files written before it existed are the same.
            + if self.episode.safety.is_on() {
                ""
            } else {
                ",safety=off"
            }
    }
}

/// Every override of `grid` as a valid world, before anything runs: a bad M or r_min is an
/// error naming the field, not a failure halfway through.
pub fn check_grid(world: &World, grid: &Grid) -> Result<(), ExperimentError> {
    for &m in &grid.irs_elements {
        for &r in &grid.rate_min_gbps {
            world.with_overrides(&Overrides {
                irs_elements: Some(m as i64),
                rate_min_gbps: Some(r),
                seed: None,
            })?;
        }
    }
    Ok(())
}

/// Runs the combinations `todo` of `grid` through the pipeline on the current rayon pool and
/// appends their [`EpisodeSummary`] lines to `out` (see [`run`]). One [`RadioStage`] per M and
/// one [`PlanStage`] per (M, r_min) are shared by the episodes that use them (neither depends
/// on the seed); each episode is [`pipeline::simulate`], the stage `irsbot run` ends with.
/// `done` reports progress; `cancel` stops the sweep after the episodes in flight (an
/// episode in flight stops at its next physics step, and its line is not written).
pub fn execute(
    world: &World,
    grid: &Grid,
    todo: &[Combination],
    out: &Path,
    opts: &SweepOptions,
    done: &(dyn Fn(usize) + Sync),
    cancel: &CancelToken,
) -> Result<usize, ExperimentError> {
    let radios = radio_stages(world, todo, opts)?;
    if cancel.is_cancelled() {
        return Ok(0);
    }
    let plans = plan_stages(&radios, todo, opts)?;
    if cancel.is_cancelled() {
        return Ok(0);
    }
    let stages = SharedStages { radios, plans };
    let job = |c: &Combination| stages.episode(c, opts, cancel);
    run(grid, todo, out, job, done, &|| cancel.is_cancelled())
}

/// Each M's world and radio stage.
type RadioStages = BTreeMap<usize, (World, RadioStage)>;

/// Each (M, r_min)'s world and plan stage, r_min by its bits.
type PlanStages = BTreeMap<(usize, u64), (World, PlanStage)>;

/// One world and [`RadioStage`] per M of `todo` (in parallel).
fn radio_stages(
    world: &World,
    todo: &[Combination],
    opts: &SweepOptions,
) -> Result<RadioStages, ExperimentError> {
    let ms: Vec<usize> = distinct(todo.iter().map(|c| c.irs_elements));
    ms.par_iter()
        .map(|&m| -> Result<_, ExperimentError> {
            let w = world.with_overrides(&Overrides {
                irs_elements: Some(m as i64),
                ..Default::default()
            })?;
            // What the planner needs (no map nor fit for the LOS-aware one), and the map
            // when the episodes are recorded.
            let radio = RadioStage::build_for(&w, opts.plan.rate_model, opts.record);
            Ok((m, (w, radio)))
        })
        .collect::<Result<_, _>>()
}

/// One world and [`PlanStage`] per (M, r_min) of `todo` (in parallel), on the radio stage
/// of its M; r_min is keyed by its bits.
fn plan_stages(
    radios: &RadioStages,
    todo: &[Combination],
    opts: &SweepOptions,
) -> Result<PlanStages, ExperimentError> {
    let pairs: Vec<(usize, u64)> = distinct(
        todo.iter()
            .map(|c| (c.irs_elements, c.rate_min_gbps.to_bits())),
    );
    pairs
        .par_iter()
        .map(|&(m, r)| -> Result<_, ExperimentError> {
            let (wm, radio) = &radios[&m];
            let w = wm.with_overrides(&Overrides {
                rate_min_gbps: Some(f64::from_bits(r)),
                ..Default::default()
            })?;
            let plan = PlanStage::build(&w, radio, &opts.plan, &opts.qos);
            Ok(((m, r), (w, plan)))
        })
        .collect::<Result<_, _>>()
}

/// The stages the episodes of a sweep share: one radio stage per M, one plan stage per
/// (M, r_min), each with its world.
struct SharedStages {
    radios: RadioStages,
    plans: PlanStages,
}

impl SharedStages {
    /// The episode of combination `c` ([`pipeline::simulate`] on its shared stages), recorded
    /// to its default path if the options say so.
    fn episode(
        &self,
        c: &Combination,
        opts: &SweepOptions,
        cancel: &CancelToken,
    ) -> Result<EpisodeSummary, ExperimentError> {
        let (plans, radios) = (&self.plans, &self.radios);
        let (w, plan) = &plans[&(c.irs_elements, c.rate_min_gbps.to_bits())];
        let radio = &radios[&c.irs_elements].1;
        let recording = if opts.record {
            let path = pipeline::default_recording_path(w, c.seed);
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir).map_err(|e| ExperimentError::Output {
                    path: path.clone(),
                    reason: format!("cannot create {}: {e}", dir.display()),
                })?;
            }
            Some(path)
        } else {
            None
        };
        let report = pipeline::simulate(
            w,
            radio,
            plan,
            &pipeline::EpisodeConfig {
                seed: Some(c.seed),
                recording,
                cancel: cancel.clone(),
                ..opts.episode.clone()
            },
        )?;
        Ok(report.summary)
    }
}

/// The distinct values in first-appearance order.
fn distinct<T: PartialEq + Copy>(v: impl Iterator<Item = T>) -> Vec<T> {
    let mut out: Vec<T> = Vec::new();
    for x in v {
        if !out.contains(&x) {
            out.push(x);
        }
    }
    out
}

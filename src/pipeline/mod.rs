//! One closed-loop episode, end to end, in one place: the rate model (by default the exact
//! model of each LOS class; with the paper's, eq. snr_max_est fitted to the exact radio map) →
//! plan (Algorithm 1 with the QoS options) → recorder → the DC-motor robot tracking the plan
//! in rapier2d → an [`EpisodeSummary`].
//!
//! `irsbot run` is [`run`]; `irsbot sweep`, the collision-regression corpus, the benches and
//! the tests call the same stages ([`RadioStage`], [`PlanStage`], [`simulate`]) so that a
//! sweep can share one map per M and one plan per (M, r_min) without running different code.
//! Nothing here prints or knows the command line; cancellation is a [`CancelToken`] checked
//! between stages and at every physics step.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use crate::cancel::CancelToken;
use crate::fit::{fit_map, FitReport};
use crate::plan::{Plan, PlanOptions, Problem, Promise};
use crate::qos::{mean_rate_like_promise_bps, plan_with_qos, QosOptions, QosPlan};
use crate::radiomap::{build_exact, RadioMap};
use crate::rate_model::RateModelKind;
use crate::record::{RecordError, Recorder};
use crate::sim::{
    run_episode_replanning, Episode, EpisodeOptions, PhysicsScene, SimError, TrackerGains,
};
use crate::world::World;

pub mod finite;
mod planned_energy;
mod replan;
mod summary;

pub use planned_energy::PlannedAcceleration;
pub use replan::{
    RecedingHorizon, ReplanMode, ReplanPolicy, ReplanRecord, RESOLVE_ROUNDS, RESOLVE_VERIFY_TRIALS,
};
pub use summary::EpisodeSummary;

/// Why an episode could not be run to its end. An infeasible plan, a collision or a missed
/// QoS are results in the [`EpisodeSummary`], never errors.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The recording could not be written (nothing is left under its name).
    #[error("{}: cannot write: {source}", path.display())]
    Recording {
        /// The recording's file.
        path: PathBuf,
        /// Why.
        source: RecordError,
    },
    /// The simulation refused the plan or the world (for example no drive reproduces the
    /// energy model).
    #[error("episode: {0}")]
    Episode(SimError),
    /// The [`CancelToken`] was raised.
    #[error("interrupted: {stage}")]
    Interrupted {
        /// Where: `during the radio map`, `the episode at t = 3.215 s`, …
        stage: String,
    },
}

/// What a run needs beyond the world file: how to plan, and how to run the episode.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Planner options (obstacle linearisation, solver overrides).
    pub plan: PlanOptions,
    /// The QoS promise of the plan.
    pub qos: QosOptions,
    /// How the episode runs.
    pub episode: EpisodeConfig,
}

/// How an episode runs once it has a plan: the one configuration of [`run`]'s and
/// [`simulate`]'s episodes (a sweep holds one and sets the seed and recording per episode).
#[derive(Debug, Clone, Default)]
pub struct EpisodeConfig {
    /// Fading seed; `None`: the world's `sim.seed`.
    pub seed: Option<u64>,
    /// Where to record the episode (MCAP); `None` records nothing.
    pub recording: Option<PathBuf>,
    /// Tracking-controller gains.
    pub gains: TrackerGains,
    /// Receding-horizon replanning during the episode.
    pub replan: ReplanPolicy,
    /// The safety layer (`--safety`, on by default).
    pub safety: crate::sim::SafetyMode,
    /// Raised to stop the run.
    pub cancel: CancelToken,
}

/// Milliseconds since `t`.
fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn check(cancel: &CancelToken, stage: &str) -> Result<(), PipelineError> {
    if cancel.is_cancelled() {
        Err(PipelineError::Interrupted {
            stage: format!("during {stage}"),
        })
    } else {
        Ok(())
    }
}

/// The radio stage: the exact mean map of a world and, for the paper's rate model, eq.
/// snr_max_est fitted to it. It depends on the world's radio, geometry and M only, so a sweep
/// shares one per M. Either is left out where nothing needs it ([`RadioStage::build_for`]): the LOS-aware planner
/// needs neither, a recording or a figure needs the map.
#[derive(Debug, Clone)]
pub struct RadioStage {
    /// The exact mean radio map.
    pub map: Option<RadioMap>,
    /// The fitted rate model and its residuals (the paper's rate model).
    pub fit: Option<FitReport>,
    /// Time to build the map (ms).
    pub map_ms: f64,
    /// Time to fit the model (ms).
    pub fit_ms: f64,
}

impl RadioStage {
    /// Builds the map and fits the model in the world's fit domain.
    pub fn build(world: &World) -> RadioStage {
        RadioStage::build_for(world, RateModelKind::Paper, true)
    }

    /// What planning with `kind` needs, and the map if `need_map`: the paper's rate model
    /// needs the map and its fit; the LOS-aware one neither (its coefficients are exact).
    pub fn build_for(world: &World, kind: RateModelKind, need_map: bool) -> RadioStage {
        let need_fit = kind == RateModelKind::Paper;
        let t = Instant::now();
        let map = (need_map || need_fit).then(|| build_exact(world));
        let map_ms = ms(t);
        let t = Instant::now();
        let fit = match (&map, need_fit) {
            (Some(m), true) => Some(fit_map(world, m, world.radio_map.fit_domain)),
            _ => None,
        };
        RadioStage {
            map,
            fit,
            map_ms,
            fit_ms: ms(t),
        }
    }

    /// The map, building it if this stage was built without one.
    pub fn ensure_map(&mut self, world: &World) -> &RadioMap {
        if self.map.is_none() {
            let t = Instant::now();
            self.map = Some(build_exact(world));
            self.map_ms += ms(t);
        }
        self.map.as_ref().expect("built above")
    }
}

/// The planning stage: Algorithm 1 on the rate model of the options (the exact per-class one
/// by default, the fitted one for the paper's), wrapped by the QoS options. It does not depend
/// on the fading seed, so a sweep shares one per (M, r_min).
#[derive(Debug, Clone)]
pub struct PlanStage {
    /// The plan with its QoS margin.
    pub qos_plan: QosPlan,
    /// The options it was planned with.
    pub options: PlanOptions,
    /// The `--qos-confidence` P it was planned for, if any.
    pub qos_confidence: Option<crate::stats::Confidence>,
    /// The mean over fading of the rate, E[B·log2(1 + SNR*)], at the promise's samples of the
    /// plan, averaged as the promise averages (bit/s; default fading pool; for the paper's
    /// promise eq. avg_rate at the waypoints).
    pub mean_rate_bps: f64,
    /// The promise planned on.
    pub promise: Promise,
    /// The planning problem of the world (what a replan starts from).
    pub problem: Problem,
    /// Time to build the rate model: the fit's time for the paper's, the exact coefficients'
    /// for the LOS-aware one (ms).
    pub model_ms: f64,
    /// Time to plan (ms).
    pub plan_ms: f64,
}

impl PlanStage {
    /// Plans `world` (its r_min) with `opts.rate_model`: the paper's uses `radio`'s fit (fitted
    /// here if `radio` has none), the LOS-aware one the exact class models of the world.
    pub fn build(
        world: &World,
        radio: &RadioStage,
        opts: &PlanOptions,
        qos: &QosOptions,
    ) -> PlanStage {
        let t = Instant::now();
        let problem = Problem::from_world(world);
        let promise = match opts.rate_model {
            RateModelKind::Paper => {
                let model = match &radio.fit {
                    Some(f) => f.model,
                    None => {
                        let map = radio.map.clone().unwrap_or_else(|| build_exact(world));
                        fit_map(world, &map, world.radio_map.fit_domain).model
                    }
                };
                Promise::paper(model)
            }
            RateModelKind::LosAware => Promise::los_aware_for(&problem),
        };
        let model_ms = match (opts.rate_model, &radio.fit) {
            (RateModelKind::Paper, Some(_)) => radio.fit_ms,
            _ => ms(t),
        };
        let qos_plan = plan_with_qos(&problem, promise, opts, qos);
        let plan_ms = ms(t);
        let mean_rate_bps = qos_plan.mean_rate_like_promise_bps.unwrap_or_else(|| {
            mean_rate_like_promise_bps(&problem.env, &promise, &qos_plan.plan.waypoints)
        });
        PlanStage {
            qos_plan,
            options: opts.clone(),
            qos_confidence: qos.confidence,
            mean_rate_bps,
            promise,
            problem,
            model_ms,
            plan_ms,
        }
    }

    /// The replanner of an episode tracking this plan: the plan's promise and options, with
    /// the LOS-aware promise the chance constraint P′ =
    /// [`P.for_resolves()`](crate::stats::Confidence::for_resolves) for P =
    /// `policy.confidence`, else the plan's own `--qos-confidence` (the same P′ either way: a
    /// re-solve's verification has 300 trials and is reported, not enforced, so the initial
    /// plan's verification power is not asked of it), and otherwise the paper's QoS margin.
    /// Under the chance constraint the first re-solve starts as far above its target, in z,
    /// as the plan was raised above its own (`RecedingHorizon::starting_at`).
    pub fn receding(&self, policy: ReplanPolicy) -> RecedingHorizon {
        let qp = &self.qos_plan;
        let chance = match policy.confidence.or(self.qos_confidence) {
            Some(p) if self.promise.is_los_aware() => Some(p.for_resolves()),
            _ => None,
        };
        let mode = policy.mode;
        RecedingHorizon::new(
            mode,
            self.problem.clone(),
            self.promise,
            PlanOptions {
                chance_confidence: chance.or(self.options.chance_confidence),
                ..self.options.clone()
            },
            if chance.is_some() { 0.0 } else { qp.margin_bps },
        )
        .starting_at(match (chance, &qp.verification, self.qos_confidence) {
            // The raise of the initial plan above its own target (P verified for its trials).
            (Some(_), Some(v), Some(p)) => {
                let target = p.verified(v.trials).unwrap_or(p);
                crate::stats::normal_quantile(v.planned_for)
                    - crate::stats::normal_quantile(target.get())
            }
            _ => 0.0,
        })
    }

    /// The plan.
    pub fn plan(&self) -> &Plan {
        &self.qos_plan.plan
    }
}

/// An episode's outcome: the summary and the data behind it.
#[derive(Debug, Clone)]
pub struct EpisodeReport {
    /// The summary (`irsbot run --json`, one line of a sweep).
    pub summary: EpisodeSummary,
    /// The simulated episode; `None` when the plan is infeasible (nothing to track).
    pub episode: Option<Episode<ReplanRecord>>,
    /// The recording written, if any.
    pub recording: Option<PathBuf>,
    /// Messages in the recording.
    pub messages: usize,
}

/// The episode stage: tracks `plan` in the physics with the fading of `o.seed` (the world's
/// `sim.seed` if none; replanning as `o.replan` says), recording to `o.recording` if given, and
/// summarises. An infeasible plan is not simulated (its summary says
/// `episode_skipped`) but is still recorded: the scene, the maps, the best path found and the
/// planner's events, which is when a user most wants to look.
pub fn simulate(
    world: &World,
    radio: &RadioStage,
    plan: &PlanStage,
    o: &EpisodeConfig,
) -> Result<EpisodeReport, PipelineError> {
    let t = Instant::now();
    let (seed, recording, cancel) = (
        o.seed.unwrap_or(world.sim.seed),
        o.recording.as_deref(),
        &o.cancel,
    );
    let p = plan.plan();
    let mut summary = EpisodeSummary::new(world, seed, radio, plan);
    summary.setup.replan = o.replan.mode;
    summary.scenario.safety = o.safety;
    summary.setup.replan_confidence = o.replan.confidence.map(crate::stats::Confidence::get);
    let mut receding = plan.receding(o.replan);
    let eo = EpisodeOptions {
        averaging: Some(plan.promise.average),
        ramp_cost: match plan.options.energy_model {
            crate::plan::EnergyModelKind::Drive => {
                plan.problem.acceleration.map(PlannedAcceleration::shared)
            }
            crate::plan::EnergyModelKind::Paper => None,
        },
        seed,
        gains: o.gains,
        cancel: cancel.clone(),
        safety: o.safety,
    };
    let interrupted = |e: SimError| match e {
        SimError::Interrupted { t_s } => PipelineError::Interrupted {
            stage: format!("the episode at t = {t_s:.3} s"),
        },
        e => PipelineError::Episode(e),
    };
    let Some(path) = recording else {
        let episode = if p.feasible() {
            let ep = run_episode_replanning(world, &p.waypoints, &eo, &mut (), &mut receding)
                .map_err(interrupted)?;
            summary.add_episode(&ep, None, ms(t));
            Some(ep)
        } else {
            None
        };
        return Ok(EpisodeReport {
            summary,
            episode,
            recording: None,
            messages: 0,
        });
    };
    let output = |source: RecordError| PipelineError::Recording {
        path: path.to_path_buf(),
        source,
    };
    // On an error the recorder is dropped, which removes its temporary file.
    let mut rec = Recorder::create(path).map_err(output)?;
    let built;
    let map = match &radio.map {
        Some(m) => m,
        None => {
            built = build_exact(world);
            &built
        }
    };
    rec.write_maps(map);
    rec.write_plan(p, world.robot.antenna_height_m * 0.1);
    let episode = if p.feasible() {
        let ep = run_episode_replanning(world, &p.waypoints, &eo, &mut rec, &mut receding)
            .map_err(interrupted)?;
        summary.add_episode(&ep, Some(path), ms(t));
        Some(ep)
    } else {
        let scene = PhysicsScene::new(world, world.robot.start_m);
        rec.write_scene(world, scene.polygons());
        // No episode: the robot stands at its start, facing the best path's first move, so
        // its entity (in the frame `robot`) has a transform.
        let start = world.robot.start_m;
        let heading = p
            .waypoints
            .iter()
            .map(|q| *q - start)
            .find(|d| d.norm() > 1e-3)
            .map_or(0.0, |d| d.y.atan2(d.x));
        rec.write_robot_at_rest(start, heading);
        summary.recording = Some(path.display().to_string());
        None
    };
    check(cancel, "the recording")?;
    record_episode_metadata(&mut rec, world, &summary, &plan.promise.describe()).map_err(output)?;
    let messages = rec.message_count();
    let written = rec.finish().map_err(output)?;
    summary.recording = Some(written.display().to_string());
    Ok(EpisodeReport {
        summary,
        episode,
        recording: Some(written),
        messages,
    })
}

/// The recording's Metadata record `irsbot.episode` and its attachments: the world file (its
/// exact bytes, `application/toml`, named after the file) and the summary
/// (`application/json`) without what is not the episode's own (the wall-clock timings, keys
/// ending in `_ms`, and the recording's path), so that the same episode records the same
/// bytes wherever and whenever it is written.
fn record_episode_metadata(
    rec: &mut Recorder,
    world: &World,
    s: &EpisodeSummary,
    plan_rate_model: &str,
) -> Result<(), RecordError> {
    let opt = |x: Option<f64>| x.map_or_else(|| "none".to_string(), |v| v.to_string());
    let entries: BTreeMap<String, String> = [
        ("world", s.setup.world.clone()),
        // The file's name, not the path as typed: the same episode, run from anywhere,
        // records the same bytes.
        (
            "world_file",
            world
                .source
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
        ),
        ("irs_elements", s.setup.irs_elements.to_string()),
        ("rate_min_gbps", s.setup.rate_min_gbps.to_string()),
        ("seed", s.setup.seed.to_string()),
        ("rate_model", plan_rate_model.to_string()),
        ("qos", s.setup.qos.clone()),
        (
            "plan_status",
            format!("{:?}", s.plan.plan_status).to_lowercase(),
        ),
        ("feasible", s.plan.feasible.to_string()),
        ("energy_planned_j", s.energy_planned_j.to_string()),
        ("energy_realised_j", opt(s.energy.energy_realised_j)),
        ("avg_rate_bps_realised", opt(s.radio.avg_rate_bps_realised)),
        ("avg_rate_bps_map", opt(s.radio.avg_rate_bps_map)),
        (
            "qos_met",
            s.radio
                .qos_met
                .map_or_else(|| "none".to_string(), |b| b.to_string()),
        ),
        ("irsbot_version", env!("CARGO_PKG_VERSION").to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    rec.write_metadata("irsbot.episode", entries)?;
    let name = world.source.file_name().map_or_else(
        || "world.toml".to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    rec.attach(&name, "application/toml", world.text().as_bytes())?;
    let mut v = serde_json::to_value(s).expect("a summary serialises");
    if let Some(o) = v.as_object_mut() {
        o.retain(|k, _| !k.ends_with("_ms") && k != "recording");
    }
    let json = serde_json::to_vec_pretty(&v).expect("a summary serialises");
    rec.attach("summary.json", "application/json", &json)
}

/// Everything [`run`] computed: the stages and the episode.
#[derive(Debug, Clone)]
pub struct Run {
    /// Map and fit.
    pub radio: RadioStage,
    /// The plan.
    pub plan: PlanStage,
    /// The episode and its summary.
    pub report: EpisodeReport,
}

impl Run {
    /// The summary.
    pub fn summary(&self) -> &EpisodeSummary {
        &self.report.summary
    }
}

/// Runs one closed-loop episode of `world` (its M, r_min and seed): map, fit, plan with QoS,
/// then the simulation, recorded to `opts.episode.recording`. The summary's `elapsed_ms` is the whole
/// run's.
pub fn run(world: &World, opts: &Options) -> Result<Run, PipelineError> {
    let t0 = Instant::now();
    let radio = RadioStage::build_for(
        world,
        opts.plan.rate_model,
        opts.episode.recording.is_some(),
    );
    check(&opts.episode.cancel, "the radio map")?;
    let plan = PlanStage::build(world, &radio, &opts.plan, &opts.qos);
    check(&opts.episode.cancel, "planning")?;
    let mut report = simulate(
        world,
        &radio,
        &plan,
        &EpisodeConfig {
            seed: Some(opts.episode.seed.unwrap_or(world.sim.seed)),
            ..opts.episode.clone()
        },
    )?;
    report.summary.timings.elapsed_ms = ms(t0);
    Ok(Run {
        radio,
        plan,
        report,
    })
}

/// The world's name reduced to `[A-Za-z0-9_-]`: what its output files are named after.
pub fn file_stem(world: &World) -> String {
    world
        .name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The default recording path of an episode, `recordings/<world>-M<M>-r<rmin>-s<seed>.mcap`,
/// with the world's name reduced to `[A-Za-z0-9_-]`.
pub fn default_recording_path(world: &World, seed: u64) -> PathBuf {
    PathBuf::from("recordings").join(format!(
        "{}-M{}-r{}-s{}.mcap",
        file_stem(world),
        world.irs.elements,
        world.mission.rate_min_gbps(),
        seed
    ))
}

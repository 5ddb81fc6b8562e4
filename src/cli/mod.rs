//! The command line. Only this module knows the terminal: it parses flags (clap), calls the
//! library, prints results to stdout and errors to stderr, and maps failures to exit codes.
//!
//! Exit codes: 0 success (an infeasible plan is a result, not a failure); 1 internal error;
//! 2 bad input (world file or command-line value); 3 an output could not be written;
//! 130 interrupted (SIGINT/SIGTERM).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use irsbot::internals::world::{Overrides, World, WorldError};

pub mod check;
pub mod falsify;
pub mod figures;
pub mod plan;
pub mod probe;
pub mod progress;
pub mod radiomap;
pub mod run;
pub mod sweep;
pub mod world_args;

pub use world_args::{EpisodeOverrides, IrsOverride, NoOverrides, PlanOverrides, WorldArgs};

/// Exit code of an internal error.
pub const EXIT_INTERNAL: u8 = 1;
/// Exit code of bad input: a world file or a command-line value.
pub const EXIT_INPUT: u8 = 2;
/// Exit code of an output that could not be written.
pub const EXIT_OUTPUT: u8 = 3;
/// Exit code of an interrupted run.
pub const EXIT_INTERRUPTED: u8 = 130;

/// A failure the command line reports with a specific exit code.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// A command-line value is not acceptable.
    #[error("<command line>: {flag}: {problem}")]
    Usage {
        /// The flag.
        flag: String,
        /// Why.
        problem: String,
    },
    /// An output file could not be written.
    #[error("{}: cannot write: {reason}", path.display())]
    Output {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The run was interrupted.
    #[error("interrupted: {0}")]
    Interrupted(String),
}

/// irsbot: plan energy-efficient robot paths under an IRS-assisted mm-wave QoS constraint,
/// track them in a physics simulation, and record what really happened.
#[derive(Debug, Parser)]
#[command(name = "irsbot", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Validate a world file and print a one-screen summary.
    Check(check::CheckArgs),
    /// Build the radio map of a world (exact mean or Monte Carlo), fit eq. snr_max_est to it.
    Radiomap(radiomap::RadiomapArgs),
    /// Report the links, LOS state, SNR and rate at one point.
    Probe(probe::ProbeArgs),
    /// Plan a trajectory: time-expanded-graph initial path, then Algorithm 1 (SCO).
    Plan(plan::PlanArgs),
    /// Run a closed-loop episode: plan, simulate the robot tracking it, record to MCAP.
    Run(run::RunArgs),
    /// Run every combination of M × r_min × seed as an episode (parallel, resumable, shardable).
    Sweep(sweep::SweepArgs),
    /// Search the scenario space for a failing episode, shrink it, write it as a regression case.
    Falsify(falsify::FalsifyArgs),
    /// Concatenate sweep shards and check that every combination is there exactly once.
    Merge(sweep::MergeArgs),
    /// Draw the paper's figures and the study's (from a sweep's results), PNG and SVG.
    Figures(figures::FiguresArgs),
}

/// Entry point of the binary.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { EXIT_INPUT } else { 0 });
        }
    };
    let result = match &cli.command {
        Command::Check(a) => check::run(a),
        Command::Radiomap(a) => radiomap::run(a),
        Command::Probe(a) => probe::run(a),
        Command::Plan(a) => plan::run(a),
        Command::Run(a) => run::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Falsify(a) => falsify::run(a),
        Command::Merge(a) => sweep::merge(a),
        Command::Figures(a) => figures::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            ExitCode::from(exit_code(&e))
        }
    }
}

/// The message of an error and its causes, joined by ": ".
pub fn error_chain(e: &anyhow::Error) -> String {
    let mut parts: Vec<String> = Vec::new();
    for cause in e.chain() {
        let s = cause.to_string();
        if !parts.iter().any(|p| p.contains(&s)) {
            parts.push(s);
        }
    }
    parts.join(": ")
}

/// The exit code for an error (see the module docs): the library's error types say what
/// kind of failure it was; this is the only place that turns them into numbers.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    use irsbot::experiments::ExperimentError as X;
    use irsbot::pipeline::PipelineError as P;
    let of_pipeline = |p: &P| match p {
        P::Recording { .. } => EXIT_OUTPUT,
        P::Interrupted { .. } => EXIT_INTERRUPTED,
        P::Episode(_) => EXIT_INTERNAL,
    };
    for cause in e.chain() {
        if cause.downcast_ref::<WorldError>().is_some() {
            return EXIT_INPUT;
        }
        if let Some(p) = cause.downcast_ref::<P>() {
            return of_pipeline(p);
        }
        if let Some(x) = cause.downcast_ref::<X>() {
            return match x {
                X::World(_) | X::Input { .. } | X::InputLine { .. } | X::Merge(_) => EXIT_INPUT,
                X::Output { .. } | X::Figure(_) => EXIT_OUTPUT,
                X::Pipeline(p) => of_pipeline(p),
                X::Graph(_) => EXIT_INTERNAL,
            };
        }
        if cause
            .downcast_ref::<irsbot::experiments::figures::FigureError>()
            .is_some()
        {
            return EXIT_OUTPUT;
        }
        if let Some(c) = cause.downcast_ref::<CliError>() {
            return match c {
                CliError::Usage { .. } => EXIT_INPUT,
                CliError::Output { .. } => EXIT_OUTPUT,
                CliError::Interrupted(_) => EXIT_INTERRUPTED,
            };
        }
    }
    EXIT_INTERNAL
}

/// `--obstacles`: the obstacle linearisation of P4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ObstaclesArg {
    /// Segment-safe half-planes and the blended reference's corners: the path the robot
    /// drives stays outside (docs/planner.md).
    Reference,
    /// Segment-safe half-planes (DESIGN §3.2): every straight segment stays outside.
    Segments,
    /// The paper's waypoint-only form (with the corrected gradient).
    Waypoints,
}

/// `--chance-tail`: how a `--qos-confidence` plan's tail is judged on its time integral
/// before it is verified (docs/planner.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ChanceTailArg {
    /// The normal approximation: the z-score (E A − r_min)/σ_A against Φ⁻¹(P′).
    Normal,
    /// The empirical quantile over 20 000 pool episodes (distribution-free).
    Empirical,
}

/// `--p4-distances`: how P4 writes the link distances of its rate and chance rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum P4DistancesArg {
    /// A quadratic upper bound of each distance over the trust region (docs/planner.md).
    Majorised,
    /// Each distance its own epigraph and second-order cone (exact).
    Cones,
}

/// `--rate-model`: the rate model the planner promises on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RateModelArg {
    /// The paper's LOS-blind fit of eq. snr_max_est, with the paper's average.
    Paper,
    /// The exact model of each LOS class (DESIGN §6), the trapezoid average, sub-sampled
    /// segments and shadow constraints.
    LosAware,
}

/// `--starts`: the initial paths of Algorithm 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StartsArg {
    /// ME, the Lagrangian DP and MR; SCO from each feasible one, the cheapest wins.
    Multi,
    /// The paper's rule: ME if feasible, else MR.
    Paper,
}

/// `--energy-model`: the energy the planner minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum EnergyModelArg {
    /// Eq. en_mot plus the acceleration term of the blended reference (plan::accel).
    Drive,
    /// Eq. en_mot alone, the paper's.
    Paper,
}

/// `--replan`: receding-horizon replanning during an episode (docs/sim.md, "Replanning").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ReplanArg {
    /// Open loop: the initial plan is tracked to the end.
    #[default]
    Off,
    /// Re-solve the remaining slots at every slot boundary.
    Slot,
    /// Re-solve only where the plan in force no longer meets the bit budget left.
    Shortfall,
}

impl From<ReplanArg> for irsbot::pipeline::ReplanMode {
    fn from(a: ReplanArg) -> Self {
        match a {
            ReplanArg::Off => irsbot::pipeline::ReplanMode::Off,
            ReplanArg::Slot => irsbot::pipeline::ReplanMode::Slot,
            ReplanArg::Shortfall => irsbot::pipeline::ReplanMode::Shortfall,
        }
    }
}

/// `--safety`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum SafetyArg {
    /// The reactive layer slows and stops the robot for what its sensor and map show.
    #[default]
    On,
    /// The plan is tracked whatever is in the way.
    Off,
}

/// The closed-loop flags shared by `run`, `sweep` and `falsify`: replanning and the safety
/// layer.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplanArgs {
    /// The safety layer (DESIGN §11): on (default: slow and stop within the free distance the
    /// range sensor and the map show, so that the robot never hits a blocker, an obstacle or a
    /// wall) or off (track the plan whatever is in the way).
    #[arg(long, value_enum, default_value_t = SafetyArg::On)]
    pub safety: SafetyArg,
    /// Receding-horizon replanning: off (default), slot (re-solve the remaining slots at every
    /// slot boundary from the robot's true position with the bit budget left) or shortfall
    /// (only where the plan in force no longer meets that budget).
    #[arg(long, value_enum, default_value_t = ReplanArg::Off)]
    pub replan: ReplanArg,
    /// The probability the re-solves keep for the remaining slots (default: the plan's
    /// --qos-confidence); with `--replan shortfall` and `--qos-confidence off`, a plan on the mean
    /// repaired with a margin only where it falls short.
    #[arg(long, allow_hyphen_values = true)]
    pub replan_confidence: Option<f64>,
}

impl ReplanArgs {
    /// The safety layer's mode.
    pub fn safety(&self) -> irsbot::internals::sim::SafetyMode {
        match self.safety {
            SafetyArg::On => irsbot::internals::sim::SafetyMode::On,
            SafetyArg::Off => irsbot::internals::sim::SafetyMode::Off,
        }
    }

    /// The policy, or the flag that is wrong.
    pub fn policy(
        &self,
        planner: &PlannerArgs,
    ) -> Result<irsbot::pipeline::ReplanPolicy, CliError> {
        if let Some(x) = self.replan_confidence {
            if planner.rate_model() == RateModelArg::Paper {
                return Err(usage(
                    "--replan-confidence",
                    "needs the LOS-aware rate model (the chance constraint); with \
                     --rate-model paper the re-solves keep the plan's QoS margin",
                ));
            }
            if let Err(e) = irsbot::internals::stats::Confidence::new(x) {
                return Err(usage("--replan-confidence", e));
            }
            if self.replan == ReplanArg::Off {
                return Err(usage(
                    "--replan-confidence",
                    "needs --replan slot or --replan shortfall",
                ));
            }
        }
        Ok(irsbot::pipeline::ReplanPolicy {
            mode: self.replan.into(),
            confidence: self
                .replan_confidence
                .map(|x| irsbot::internals::stats::Confidence::new(x).expect("checked above")),
        })
    }
}

/// `--qos`: the promise the plan must keep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum QosArg {
    /// r_min by the planner's rate model (the paper's promise with --rate-model paper).
    Model,
    /// r_min on the exact map of the mean rate E[B·log2(1 + SNR*)].
    Map,
}

/// The planner and QoS flags shared by `plan`, `run`, `sweep` and `figures`.
#[derive(Debug, Clone, clap::Args)]
pub struct PlannerArgs {
    /// Rate model of the QoS constraint: los-aware (default: exact per LOS class, DESIGN §6)
    /// or paper (the LOS-blind fit; with --starts paper, the paper's planner bit for bit).
    #[arg(long, value_enum, default_value_t = RateModelArg::LosAware)]
    pub rate_model: RateModelArg,
    /// Initial paths: multi (default: ME, Lagrangian DP, MR; the cheapest SCO result wins) or
    /// paper (ME if feasible, else MR).
    #[arg(long, value_enum, default_value_t = StartsArg::Multi)]
    pub starts: StartsArg,
    /// Energy minimised: drive (default: eq. en_mot plus the copper loss of the reference's
    /// velocity changes, what the simulated robot spends) or paper (eq. en_mot alone).
    #[arg(long, value_enum, default_value_t = EnergyModelArg::Drive)]
    pub energy_model: EnergyModelArg,
    /// Obstacle linearisation in P4: reference (segment-safe half-planes and the blended
    /// reference's corners: the path the robot drives stays outside), segments (DESIGN §3.2)
    /// or the paper's waypoint-only form. Default: reference, or segments with `--energy-model
    /// paper` (the paper's planner plans the straight segments).
    #[arg(long, value_enum)]
    pub obstacles: Option<ObstaclesArg>,
    /// QoS promise of the plan: model (r_min by the rate model in force) or map (the exact
    /// mean-rate map).
    #[arg(long, value_enum, default_value_t = QosArg::Model)]
    pub qos: QosArg,
    /// The fraction P of episodes that must meet r_min, certified by a one-sided 95%
    /// Clopper–Pearson bound over --qos-trials independent verification episodes (docs/qos.md);
    /// `off` plans on the mean alone (no probability is promised).
    #[arg(long, allow_hyphen_values = true, default_value = DEFAULT_QOS_CONFIDENCE)]
    pub qos_confidence: String,
    /// The paper's planner as published: --rate-model paper --starts paper --energy-model paper
    /// --qos-confidence off (its fitted model, its start rule, eq. en_mot, r_min on the mean).
    #[arg(long, conflicts_with_all = ["rate_model", "starts", "energy_model", "qos_confidence"])]
    pub paper: bool,
    /// Verification episodes of a --qos-confidence plan (default 1000); a P they cannot
    /// certify (P above 0.05^(1/N)) is refused with the number needed.
    #[arg(long, default_value_t = irsbot::internals::qos::VERIFY_TRIALS)]
    pub qos_trials: usize,
    /// With --qos-confidence (LOS-aware): how the plan's tail is judged on its time integral,
    /// the initial plan's and every re-solve's: empirical (default: the fraction of pool
    /// episodes meeting r_min) or normal (the z-score of the normal approximation).
    #[arg(long, value_enum, default_value_t = ChanceTailArg::Empirical)]
    pub chance_tail: ChanceTailArg,
    /// How P4 writes the link distances of its rate and chance rows (LOS-aware model):
    /// majorised (default: a quadratic upper bound of each distance over the trust region, a
    /// few cones per row) or cones (each distance its own exact cone, ~1.5x the plan time).
    /// The paper's fitted model always uses cones.
    #[arg(long, value_enum, default_value_t = P4DistancesArg::Majorised)]
    pub p4_distances: P4DistancesArg,
}

/// The QoS target of `plan`, `run`, `sweep` and `figures` when no `--qos-confidence` is given:
/// a plan certified to meet r_min in at least 95% of episodes.
pub const DEFAULT_QOS_CONFIDENCE: &str = "0.95";

impl PlannerArgs {
    /// The rate model in force (`--paper` sets the paper's).
    pub fn rate_model(&self) -> RateModelArg {
        if self.paper {
            RateModelArg::Paper
        } else {
            self.rate_model
        }
    }

    /// The initial paths in force (`--paper` sets the paper's rule).
    pub fn starts(&self) -> StartsArg {
        if self.paper {
            StartsArg::Paper
        } else {
            self.starts
        }
    }

    /// The energy model in force (`--paper` sets eq. en_mot alone).
    pub fn energy_model(&self) -> EnergyModelArg {
        if self.paper {
            EnergyModelArg::Paper
        } else {
            self.energy_model
        }
    }

    /// `--qos-confidence`: a probability strictly between 0 and 1, or `off` (also with
    /// `--paper`) for a plan on the mean alone.
    pub fn qos_confidence(&self) -> Result<Option<irsbot::internals::stats::Confidence>, CliError> {
        let text = self.qos_confidence.trim();
        if self.paper || text.eq_ignore_ascii_case("off") {
            return Ok(None);
        }
        let p: f64 = text.parse().map_err(|_| {
            usage(
                "--qos-confidence",
                format!("expected a probability strictly between 0 and 1, or `off`, got {text:?}"),
            )
        })?;
        irsbot::internals::stats::Confidence::new(p)
            .map(Some)
            .map_err(|e| usage("--qos-confidence", e))
    }

    /// The planner options.
    pub fn plan_options(&self) -> irsbot::internals::plan::PlanOptions {
        irsbot::internals::plan::PlanOptions {
            obstacles: match self.obstacles {
                Some(ObstaclesArg::Reference) => irsbot::internals::plan::ObstacleMode::Reference,
                Some(ObstaclesArg::Segments) => irsbot::internals::plan::ObstacleMode::Segments,
                Some(ObstaclesArg::Waypoints) => irsbot::internals::plan::ObstacleMode::Waypoints,
                None if self.energy_model() == EnergyModelArg::Paper => {
                    irsbot::internals::plan::ObstacleMode::Segments
                }
                None => irsbot::internals::plan::ObstacleMode::Reference,
            },
            rate_model: match self.rate_model() {
                RateModelArg::Paper => irsbot::internals::rate_model::RateModelKind::Paper,
                RateModelArg::LosAware => irsbot::internals::rate_model::RateModelKind::LosAware,
            },
            starts: match self.starts() {
                StartsArg::Multi => irsbot::internals::plan::Starts::Multi,
                StartsArg::Paper => irsbot::internals::plan::Starts::Paper,
            },
            energy_model: match self.energy_model() {
                EnergyModelArg::Drive => irsbot::internals::plan::EnergyModelKind::Drive,
                EnergyModelArg::Paper => irsbot::internals::plan::EnergyModelKind::Paper,
            },
            chance_tail: match self.chance_tail {
                ChanceTailArg::Normal => irsbot::internals::plan::chance::ChanceTail::Normal,
                ChanceTailArg::Empirical => irsbot::internals::plan::chance::ChanceTail::Empirical,
            },
            p4_distances: match self.p4_distances {
                P4DistancesArg::Majorised => irsbot::internals::plan::P4Distances::Majorised,
                P4DistancesArg::Cones => irsbot::internals::plan::P4Distances::Cones,
            },
            ..Default::default()
        }
    }

    /// The QoS options; `--qos-confidence` must be a probability strictly between 0 and 1
    /// that `--qos-trials` (at least 1) verification episodes can certify.
    pub fn qos_options(&self) -> Result<irsbot::internals::qos::QosOptions, CliError> {
        let confidence = self.qos_confidence()?;
        if self.qos_trials == 0 {
            return Err(usage(
                "--qos-trials",
                "0 verification episodes certify nothing: give at least 1",
            ));
        }
        let q = irsbot::internals::qos::QosOptions {
            mode: match self.qos {
                QosArg::Model => irsbot::internals::qos::QosMode::Model,
                QosArg::Map => irsbot::internals::qos::QosMode::Map,
            },
            confidence,
            trials: self.qos_trials,
            ..Default::default()
        };
        q.check().map_err(|e| usage("--qos-confidence", e))?;
        Ok(q)
    }
}

/// A command-line value that is not acceptable: the flag and why.
pub fn usage(flag: &str, problem: impl std::fmt::Display) -> CliError {
    CliError::Usage {
        flag: flag.to_string(),
        problem: problem.to_string(),
    }
}

/// Reads a world and applies command-line overrides.
pub fn load_world(path: &Path, overrides: &Overrides) -> anyhow::Result<World> {
    let world = World::from_file(path)?;
    Ok(world.with_overrides(overrides)?)
}

/// Parses `X,Y` (metres) for flags such as `--at`.
pub fn parse_point(flag: &str, s: &str) -> Result<[f64; 2], CliError> {
    let usage = |problem: String| CliError::Usage {
        flag: flag.to_string(),
        problem,
    };
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 2 {
        return Err(usage(format!(
            "expected two numbers X,Y in metres, got {} value(s) in {s:?}",
            parts.len()
        )));
    }
    let mut out = [0.0; 2];
    for (o, p) in out.iter_mut().zip(&parts) {
        let v: f64 = p
            .trim()
            .parse()
            .map_err(|_| usage(format!("{p:?} is not a number")))?;
        if !v.is_finite() {
            return Err(usage(format!("{p:?} is not a finite number")));
        }
        *o = v;
    }
    Ok(out)
}

/// Writes `bytes` to `path` atomically ([`irsbot::internals::fsutil::write_atomic`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CliError> {
    irsbot::internals::fsutil::write_atomic(path, bytes).map_err(|e| CliError::Output {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

/// The token the SIGINT/SIGTERM handler raises; set once by [`cancel_on_signals`].
static SIGNAL_TOKEN: std::sync::OnceLock<irsbot::CancelToken> = std::sync::OnceLock::new();

#[cfg(unix)]
extern "C" fn on_signal(_sig: libc::c_int) {
    // Only an atomic load of the initialised cell and an atomic store: async-signal-safe.
    if let Some(t) = SIGNAL_TOKEN.get() {
        t.cancel();
    }
}

/// A cancellation token raised by SIGINT and SIGTERM (the handler is installed once).
pub fn cancel_on_signals() -> irsbot::CancelToken {
    let token = SIGNAL_TOKEN.get_or_init(irsbot::CancelToken::new).clone();
    #[cfg(unix)]
    {
        let handler = on_signal as extern "C" fn(libc::c_int);
        // SAFETY: the handler only reads an initialised OnceLock and stores to an atomic.
        unsafe {
            libc::signal(libc::SIGINT, handler as libc::sighandler_t);
            libc::signal(libc::SIGTERM, handler as libc::sighandler_t);
        }
    }
    token
}

/// Prints a value as one JSON object on stdout, refusing NaN or infinite numbers.
pub fn print_json(value: &serde_json::Value) -> anyhow::Result<()> {
    // serde_json writes NaN/inf as null; refuse rather than silently emit them.
    fn finite(v: &serde_json::Value) -> bool {
        match v {
            serde_json::Value::Number(n) => n.as_f64().is_none_or(f64::is_finite),
            serde_json::Value::Array(a) => a.iter().all(finite),
            serde_json::Value::Object(o) => o.values().all(finite),
            _ => true,
        }
    }
    anyhow::ensure!(
        finite(value),
        "internal error: a result is not a finite number"
    );
    println!("{}", serde_json::to_string(value)?);
    Ok(())
}

//! `irsbot falsify`: search a world's scenario space for a failing episode, shrink it and
//! write it as a regression case (docs/falsify.md).
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use super::{usage, CliError};
use irsbot::experiments::falsify::{self, FalsifyOptions, FalsifyReport, Objective};
use irsbot::experiments::sweep::Shard;
use irsbot::experiments::ExperimentError;

/// What counts as a failure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ObjectiveArg {
    /// A collision of the robot (ρ: least clearance, or minus the penetration).
    Collision,
    /// A missed QoS (ρ: (bits delivered − bits owed)/bits owed).
    Qos,
    /// An energy overrun (ρ: (budget − realised)/budget).
    Energy,
}

/// Flags of `irsbot falsify`.
#[derive(Debug, clap::Args)]
pub struct FalsifyArgs {
    /// The world.
    #[command(flatten)]
    pub world: super::WorldArgs<super::NoOverrides>,
    /// Evaluations (episodes) at most; the search stops at the first failure.
    #[arg(long)]
    pub budget: usize,
    /// What counts as a failure.
    #[arg(long, value_enum, default_value_t = ObjectiveArg::Collision)]
    pub objective: ObjectiveArg,
    /// Directory of the journal and of the minimal world and its expectation.
    #[arg(long, default_value = "falsify")]
    pub out: PathBuf,
    /// Seed of the search's draws.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Search shard I of N: the random stream I (default: from SLURM_ARRAY_TASK_ID/COUNT or
    /// JOB_COMPLETION_INDEX with IRSBOT_SHARD_COUNT, else 0/1).
    #[arg(long)]
    pub shard: Option<String>,
    /// Continue the journal in --out (what it holds is not run again).
    #[arg(long)]
    pub resume: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// The energy objective's budget: the planned energy × (1 + this).
    #[arg(long, allow_hyphen_values = true, default_value_t = falsify::DEFAULT_ENERGY_TOLERANCE)]
    pub energy_tolerance: f64,
    /// Also search where and when an added person crosses the planned path.
    #[arg(long)]
    pub added_person: bool,
    /// Replanning and the safety layer.
    #[command(flatten)]
    pub replanning: super::ReplanArgs,
    /// Planner and QoS options.
    #[command(flatten)]
    pub planner: super::PlannerArgs,
}

/// The options the flags describe (every value checked, naming its flag).
fn options(args: &FalsifyArgs) -> Result<FalsifyOptions, CliError> {
    if args.budget == 0 {
        return Err(usage("--budget", "must be at least 1 evaluation"));
    }
    if let Some(0) = args.jobs {
        return Err(usage("--jobs", "must be at least 1"));
    }
    let tol = args.energy_tolerance;
    if !(tol.is_finite() && tol >= 0.0) {
        return Err(usage(
            "--energy-tolerance",
            format!("expected a finite fraction ≥ 0 (0.2: 20% over the plan), got {tol}"),
        ));
    }
    let shard = match &args.shard {
        Some(s) => Shard::parse(s).map_err(|e| usage("--shard", e))?,
        None => Shard::from_env(|k| std::env::var(k).ok())
            .map_err(|e| usage("environment", e))?
            .unwrap_or(Shard::ALL),
    };
    if args.out.exists() && !args.out.is_dir() {
        return Err(usage(
            "--out",
            format!("{} exists and is not a directory", args.out.display()),
        ));
    }
    Ok(FalsifyOptions {
        objective: match args.objective {
            ObjectiveArg::Collision => Objective::Collision,
            ObjectiveArg::Qos => Objective::Qos,
            ObjectiveArg::Energy => Objective::Energy,
        },
        budget: args.budget,
        seed: args.seed,
        shard,
        plan: args.planner.plan_options(),
        qos: args.planner.qos_options()?,
        episode: irsbot::EpisodeConfig {
            replan: args.replanning.policy(&args.planner)?,
            safety: args.replanning.safety(),
            ..Default::default()
        },
        energy_tolerance: tol,
        added_person: args.added_person,
        out: args.out.clone(),
        resume: args.resume,
    })
}

/// Runs `irsbot falsify`.
pub fn run(args: &FalsifyArgs) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let cancel = super::cancel_on_signals();
    let opts = options(args)?;
    let world = args.world.load()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs.unwrap_or(0))
        .build()?;
    let bar = indicatif::ProgressBar::new(opts.budget as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} evaluations, {per_sec}, ETA {eta}",
        )
        .expect("valid template"),
    );
    eprintln!(
        "falsify: {} for {}, budget {}, shard {}/{}, journal {}",
        world.name,
        opts.objective.name(),
        opts.budget,
        opts.shard.index,
        opts.shard.count,
        falsify::journal_path(&opts.out, opts.shard).display()
    );
    let result =
        pool.install(|| falsify::falsify(&world, &opts, &|n| bar.set_position(n as u64), &cancel));
    bar.finish_and_clear();
    let report = match result {
        Err(ExperimentError::Pipeline(irsbot::PipelineError::Interrupted { stage })) => {
            return Err(CliError::Interrupted(format!(
                "{stage}; the evaluations done are in {}, rerun with --resume to continue",
                falsify::journal_path(&opts.out, opts.shard).display()
            ))
            .into())
        }
        r => r?,
    };
    eprint!("{}", summary(&report, &opts));
    eprintln!("falsify: done in {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}

/// ρ to 4 decimals, or 3 significant digits when smaller.
fn rho(x: f64) -> String {
    if x != 0.0 && x.abs() < 1e-3 {
        format!("{x:.2e}")
    } else {
        format!("{x:.4}")
    }
}

/// What the search tried and found, for a person.
fn summary(r: &FalsifyReport, opts: &FalsifyOptions) -> String {
    let mut s = String::new();
    let sr = &r.search;
    let _ = writeln!(
        s,
        "searched   {} dimension(s): {}",
        r.dims.len(),
        r.dims.join(", ")
    );
    let _ = writeln!(
        s,
        "evaluated  {} of a budget of {} ({} from the journal{}), {} cross-entropy generation(s)",
        sr.evaluations.len(),
        opts.budget,
        sr.resumed,
        if r.journal_dropped > 0 {
            format!(", {} torn line(s) dropped", r.journal_dropped)
        } else {
            String::new()
        },
        sr.cem_generations
    );
    if opts.added_person {
        let with = sr
            .evaluations
            .iter()
            .filter(|e| e.outcome.added_person)
            .count();
        let _ = writeln!(
            s,
            "           the added person was in {with} of them (the others: refused by the \
             validator, left out)"
        );
    }
    if let Some(b) = sr.best() {
        let _ = writeln!(
            s,
            "best       ρ = {} at evaluation {} (episode seed {})",
            rho(b.outcome.rho),
            b.index,
            b.outcome.seed
        );
    }
    match (sr.failure(), &r.shrink, &r.files) {
        (Some(f), Some(sh), Some((w, e))) => {
            let _ = writeln!(
                s,
                "failure    evaluation {}: {} collision(s), first at {}, QoS {}, ρ = {}",
                f.index,
                f.outcome.collisions,
                f.outcome
                    .first_collision_s
                    .map_or("-".into(), |t| format!("t = {t:.3} s")),
                if f.outcome.qos_met { "met" } else { "missed" },
                rho(f.outcome.rho)
            );
            let _ = writeln!(
                s,
                "shrunk     {} step(s) kept of {} evaluation(s): {} → {} blocker(s), ρ = {}",
                sh.steps.len(),
                sh.tried,
                sh.blockers.0,
                sh.blockers.1,
                rho(sh.outcome.rho)
            );
            for step in &sh.steps {
                let _ = writeln!(s, "           - {step}");
            }
            let _ = writeln!(s, "wrote      {} and {}", w.display(), e.display());
        }
        _ => {
            let _ = writeln!(
                s,
                "no failure in {} evaluation(s) (which is not a proof that there is none)",
                sr.evaluations.len()
            );
        }
    }
    s
}

//! `irsbot sweep`: every combination of M × r_min × seed as a closed-loop episode, in parallel,
//! resumable and shardable; `irsbot merge`: concatenate shards and check them.
use std::path::PathBuf;
use std::time::Instant;

use super::{usage, CliError};
use irsbot::experiments::sweep::{self, Combination, Grid, Shard, SweepOptions};
use irsbot::experiments::ExperimentError;
use irsbot::internals::world::World;

/// Flags of `irsbot sweep`.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// The world (the grid's flags below override it per combination).
    #[command(flatten)]
    pub world: super::WorldArgs<super::NoOverrides>,
    /// IRS sizes M, comma-separated (default: the world's).
    #[arg(long, allow_hyphen_values = true)]
    pub irs_elements: Option<String>,
    /// r_min values in Gbit/s, comma-separated (default: the world's).
    #[arg(long, allow_hyphen_values = true)]
    pub rmin_gbps: Option<String>,
    /// Seeds: `A..B` (B excluded), `A..=B` or a comma-separated list (default: the world's).
    #[arg(long, allow_hyphen_values = true)]
    pub seeds: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Results, one JSON line per combination; rerunning with the same file resumes.
    #[arg(long, default_value = "results.jsonl")]
    pub out: PathBuf,
    /// Run only shard I of N (default: from SLURM_ARRAY_TASK_ID/COUNT or JOB_COMPLETION_INDEX
    /// with IRSBOT_SHARD_COUNT, else the whole grid).
    #[arg(long)]
    pub shard: Option<String>,
    /// Also write each episode's MCAP recording to `recordings/`.
    #[arg(long)]
    pub record: bool,
    /// Replanning.
    #[command(flatten)]
    pub replanning: super::ReplanArgs,
    /// Planner and QoS options.
    #[command(flatten)]
    pub planner: super::PlannerArgs,
}

/// Flags of `irsbot merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// The shard result files.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Write the merged lines here (default: stdout).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The grid a sweep's flags describe (flag values are checked here and by the world's
/// validation of each override).
pub fn grid_of(world: &World, args: &SweepArgs, options: &SweepOptions) -> Result<Grid, CliError> {
    let irs = match &args.irs_elements {
        None => vec![world.irs.elements],
        Some(s) => sweep::parse_list(s, |p| {
            p.parse::<usize>()
                .map_err(|_| format!("{p:?} is not a number of IRS elements"))
        })
        .map_err(|e| usage("--irs-elements", e))?,
    };
    let rmin = match &args.rmin_gbps {
        None => vec![world.mission.rate_min_gbps()],
        Some(s) => sweep::parse_list(s, |p| match p.parse::<f64>() {
            Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
            _ => Err(format!(
                "{p:?} is not a rate in Gbit/s (a finite number ≥ 0)"
            )),
        })
        .map_err(|e| usage("--rmin-gbps", e))?,
    };
    let seeds = match &args.seeds {
        None => vec![world.sim.seed],
        Some(s) => sweep::parse_seeds(s).map_err(|e| usage("--seeds", e))?,
    };
    Ok(Grid {
        world: world.name.clone(),
        irs_elements: dedup(irs),
        rate_min_gbps: dedup(rmin),
        seeds: dedup(seeds),
        options: options.id(),
    })
}

fn dedup<T: PartialEq + Copy>(v: Vec<T>) -> Vec<T> {
    let mut out: Vec<T> = Vec::with_capacity(v.len());
    for x in v {
        if !out.contains(&x) {
            out.push(x);
        }
    }
    out
}

/// Runs `irsbot sweep`.
pub fn run(args: &SweepArgs) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let cancel = super::cancel_on_signals();
    let world = args.world.load()?;
    let options = SweepOptions {
        plan: args.planner.plan_options(),
        qos: args.planner.qos_options()?,
        episode: irsbot::EpisodeConfig {
            replan: args.replanning.policy(&args.planner)?,
            safety: args.replanning.safety(),
            ..Default::default()
        },
        record: args.record,
    };
    let grid = grid_of(&world, args, &options)?;
    let shard = shard_of(args)?;
    if let Some(0) = args.jobs {
        return Err(usage("--jobs", "must be at least 1").into());
    }
    sweep::check_grid(&world, &grid)?;
    let todo = combinations_to_run(args, &grid, shard)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs.unwrap_or(0))
        .build()?;
    let bar = indicatif::ProgressBar::new(todo.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} episodes, {per_sec}, ETA {eta}",
        )
        .expect("valid template"),
    );
    let result = pool.install(|| {
        sweep::execute(
            &world,
            &grid,
            &todo,
            &args.out,
            &options,
            &|n| bar.set_position(n as u64),
            &cancel,
        )
    });
    bar.finish_and_clear();
    let interrupted = || {
        CliError::Interrupted(format!(
            "the sweep; complete lines are in {}, rerun the same command to resume",
            args.out.display()
        ))
    };
    match result {
        Err(ExperimentError::Pipeline(irsbot::PipelineError::Interrupted { .. })) => {
            return Err(interrupted().into())
        }
        Err(e) => return Err(e.into()),
        Ok(_) if cancel.is_cancelled() => return Err(interrupted().into()),
        Ok(_) => {}
    }
    eprintln!(
        "sweep: done in {:.1} s, results in {}",
        t0.elapsed().as_secs_f64(),
        args.out.display()
    );
    print!(
        "{}",
        cell_table(&irsbot::experiments::stats::read_rows(&args.out)?)
    );
    Ok(())
}

/// Per (M, r_min) of a results file: the success fractions with their exact bounds and the
/// distributions of energy and throughput.
fn cell_table(rows: &[irsbot::EpisodeSummary]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    for c in irsbot::experiments::stats::cell_stats(rows) {
        let _ = writeln!(
            s,
            "M = {}, r_min = {} Gbit/s: {} episode(s) of {} seed(s); QoS met {}/{} (95% \
             Clopper–Pearson lower bound {:.4}); collision-free {}/{} (bound {:.4}), {} with a \
             blocker collision; stopped by the safety layer {:.2} s on average; {}/{} at the goal \
             (within 0.1 m) by the deadline",
            c.irs_elements,
            c.rate_min_gbps,
            c.episodes,
            c.seeds,
            c.met,
            c.seeds,
            c.met_lower_bound,
            c.collision_free,
            c.episodes,
            c.collision_free_lower_bound,
            c.blocker_collision_episodes,
            c.stopped_mean_s.unwrap_or(0.0),
            c.goal_reached,
            c.episodes
        );
        for (name, unit, d) in [
            ("energy", "J", c.energy_realised_dist_j),
            ("throughput", "Gbit/s", c.rate_realised_dist_gbps),
        ] {
            if let Some(d) = d {
                let _ = writeln!(
                    s,
                    "  {name:<10} mean {:.4} {unit}, p5 {:.4}, p50 {:.4}, p95 {:.4} (min {:.4}, max {:.4})",
                    d.mean, d.p5, d.p50, d.p95, d.min, d.max
                );
            }
        }
    }
    s
}

/// The shard to run: `--shard`, else the cluster's environment, else the whole grid.
fn shard_of(args: &SweepArgs) -> Result<Shard, CliError> {
    Ok(match &args.shard {
        Some(s) => Shard::parse(s).map_err(|e| usage("--shard", e))?,
        None => Shard::from_env(|k| std::env::var(k).ok())
            .map_err(|e| usage("environment", e))?
            .unwrap_or(Shard::ALL),
    })
}

/// The combinations of this shard not yet in `--out` (which is resumed: torn lines dropped,
/// and created if missing), announced on stderr.
fn combinations_to_run(
    args: &SweepArgs,
    grid: &Grid,
    shard: Shard,
) -> Result<Vec<Combination>, CliError> {
    let (done_keys, dropped) = sweep::resume(&args.out, &grid.id()).map_err(|e| {
        if e.kind() == std::io::ErrorKind::InvalidData {
            usage("--out", format!("{}: {e}", args.out.display()))
        } else {
            CliError::Output {
                path: args.out.clone(),
                reason: e.to_string(),
            }
        }
    })?;
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&args.out)
        .map_err(|e| CliError::Output {
            path: args.out.clone(),
            reason: e.to_string(),
        })?;
    let mine = shard.select(grid);
    let todo: Vec<Combination> = mine
        .iter()
        .filter(|c| !done_keys.contains(&c.key()))
        .copied()
        .collect();
    eprintln!(
        "sweep: {} combinations, shard {}/{} has {}, {} already done{}, {} to run",
        grid.len(),
        shard.index,
        shard.count,
        mine.len(),
        mine.len() - todo.len(),
        if dropped > 0 {
            format!(" ({dropped} incomplete line(s) dropped)")
        } else {
            String::new()
        },
        todo.len()
    );
    Ok(todo)
}

/// Runs `irsbot merge`.
pub fn merge(args: &MergeArgs) -> anyhow::Result<()> {
    let report = sweep::merge(&args.files).map_err(|e| usage("merge", e.to_string()))?;
    let mut text = report.lines.join("\n");
    text.push('\n');
    match &args.out {
        Some(p) => super::write_atomic(p, text.as_bytes())?,
        None => print!("{text}"),
    }
    eprintln!(
        "merge: {} combinations of {:?}, each exactly once",
        report.lines.len(),
        report.grid.world
    );
    Ok(())
}

//! `irsbot sweep`: every combination of M × r_min × seed as a closed-loop episode, in parallel,
//! resumable and shardable; `irsbot merge`: concatenate shards and check them.
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;

use super::run::{default_recording_path, install_signal_handler, summary_json, INTERRUPTED};
use super::CliError;
use crate::fit::{fit_map, FitReport};
use crate::plan::PlanOptions;
use crate::radiomap::{build_exact, RadioMap};
use crate::record::Recorder;
use crate::sim::{run_episode, EpisodeOptions};
use crate::sweep::{self, Combination, Grid, Shard};
use crate::world::{Overrides, World};

/// Flags of `irsbot sweep`.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// The world file.
    pub world: PathBuf,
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

fn usage(flag: &str, problem: impl Into<String>) -> CliError {
    CliError::Usage {
        flag: flag.to_string(),
        problem: problem.into(),
    }
}

/// The grid a sweep's flags describe (flag values are checked here and by the world's
/// validation of each override).
pub fn grid_of(world: &World, args: &SweepArgs) -> Result<Grid, CliError> {
    let irs = match &args.irs_elements {
        None => vec![world.irs.elements],
        Some(s) => sweep::parse_list(s, |p| {
            p.parse::<usize>()
                .map_err(|_| format!("{p:?} is not a number of IRS elements"))
        })
        .map_err(|e| usage("--irs-elements", e))?,
    };
    let rmin = match &args.rmin_gbps {
        None => vec![world.file.mission.rate_min_gbps],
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
        options: format!(
            "obstacles={},qos={},qos_confidence={}",
            serde_json::to_value(args.planner.obstacles)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default(),
            serde_json::to_value(args.planner.qos)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default(),
            args.planner
                .qos_confidence
                .map_or("none".to_string(), |p| p.to_string())
        ),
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

/// The map and fit of one M, shared by every episode that uses it.
struct RadioModel {
    world: World,
    map: RadioMap,
    fit: FitReport,
}

/// Runs `irsbot sweep`.
pub fn run(args: &SweepArgs) -> anyhow::Result<()> {
    let t0 = Instant::now();
    install_signal_handler();
    let world = super::load_world(&args.world, &Overrides::default())?;
    let grid = grid_of(&world, args)?;
    let shard = match &args.shard {
        Some(s) => Shard::parse(s).map_err(|e| usage("--shard", e))?,
        None => Shard::from_env(|k| std::env::var(k).ok())
            .map_err(|e| usage("environment", e))?
            .unwrap_or(Shard::ALL),
    };
    if let Some(0) = args.jobs {
        return Err(usage("--jobs", "must be at least 1").into());
    }
    // Every override must be a valid world before anything runs.
    for &m in &grid.irs_elements {
        for &r in &grid.rate_min_gbps {
            world.with_overrides(&Overrides {
                irs_elements: Some(m as i64),
                rate_min_gbps: Some(r),
                seed: None,
            })?;
        }
    }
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
    let mine = shard.select(&grid);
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
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs.unwrap_or(0))
        .build()?;
    pool.install(|| execute(args, &world, &grid, &todo))?;
    if INTERRUPTED.load(Ordering::SeqCst) {
        return Err(CliError::Interrupted(format!(
            "the sweep; complete lines are in {}, rerun the same command to resume",
            args.out.display()
        ))
        .into());
    }
    eprintln!(
        "sweep: done in {:.1} s, results in {}",
        t0.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}

fn execute(
    args: &SweepArgs,
    world: &World,
    grid: &Grid,
    todo: &[Combination],
) -> anyhow::Result<()> {
    // One map and fit per M, one plan per (M, r_min): the plan does not depend on the seed.
    let ms: Vec<usize> = dedup(todo.iter().map(|c| c.irs_elements).collect());
    let models: BTreeMap<usize, Arc<RadioModel>> = ms
        .par_iter()
        .map(|&m| -> anyhow::Result<(usize, Arc<RadioModel>)> {
            let w = world.with_overrides(&Overrides {
                irs_elements: Some(m as i64),
                ..Default::default()
            })?;
            let map = build_exact(&w);
            let fit = fit_map(&w, &map, w.radio_map.fit_domain);
            Ok((m, Arc::new(RadioModel { world: w, map, fit })))
        })
        .collect::<anyhow::Result<_>>()?;
    let pairs: Vec<(usize, u64)> = dedup(
        todo.iter()
            .map(|c| (c.irs_elements, c.rate_min_gbps.to_bits()))
            .collect(),
    );
    let opts = PlanOptions {
        obstacles: args.planner.obstacles,
        ..Default::default()
    };
    let qos_opts = crate::qos::QosOptions {
        mode: args.planner.qos,
        confidence: super::figures::check_confidence(args.planner.qos_confidence)?,
        ..Default::default()
    };
    let plans: BTreeMap<(usize, u64), Arc<(World, crate::qos::QosPlan)>> = pairs
        .par_iter()
        .map(|&(m, r)| -> anyhow::Result<_> {
            let rm = &models[&m];
            let w = rm.world.with_overrides(&Overrides {
                rate_min_gbps: Some(f64::from_bits(r)),
                ..Default::default()
            })?;
            let qp = crate::qos::plan_with_qos(&w, &rm.fit.model, &opts, &qos_opts);
            Ok(((m, r), Arc::new((w, qp))))
        })
        .collect::<anyhow::Result<_>>()?;

    let bar = indicatif::ProgressBar::new(todo.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} episodes, {per_sec}, ETA {eta}",
        )
        .expect("valid template"),
    );
    let job = |c: &Combination| -> anyhow::Result<serde_json::Value> {
        let t = Instant::now();
        let (w, qp) = &*plans[&(c.irs_elements, c.rate_min_gbps.to_bits())];
        let p = &qp.plan;
        let w = w.with_overrides(&Overrides {
            seed: Some(c.seed),
            ..Default::default()
        })?;
        let eo = EpisodeOptions {
            seed: c.seed,
            interrupt: Some(&INTERRUPTED),
            ..Default::default()
        };
        let mut outcome = None;
        if p.feasible {
            if args.record {
                let path = default_recording_path(&w);
                if let Some(dir) = path.parent() {
                    std::fs::create_dir_all(dir).map_err(|e| CliError::Output {
                        path: path.clone(),
                        reason: e.to_string(),
                    })?;
                }
                let mut rec = Recorder::create(&path).map_err(|e| CliError::Output {
                    path: path.clone(),
                    reason: e.to_string(),
                })?;
                rec.write_maps(&models[&c.irs_elements].map);
                rec.write_plan(p, w.robot.antenna_height_m * 0.1);
                let ep = run_episode(&w, &p.waypoints, &eo, &mut rec)?;
                let n = rec.message_count();
                let written = rec.finish().map_err(|e| CliError::Output {
                    path: path.clone(),
                    reason: e.to_string(),
                })?;
                outcome = Some((ep, written, n));
            } else {
                let ep = run_episode(&w, &p.waypoints, &eo, &mut ())?;
                outcome = Some((ep, PathBuf::new(), 0));
            }
        }
        let mut v = summary_json(&w, p, outcome.as_ref(), t.elapsed().as_secs_f64() * 1e3);
        let obj = v.as_object_mut().expect("summary is an object");
        obj.insert("rate_min_gbps".into(), c.rate_min_gbps.into());
        obj.insert(
            "obstacles".into(),
            serde_json::to_value(args.planner.obstacles)?,
        );
        obj.insert("qos".into(), qp.qos.clone().into());
        obj.insert("qos_margin_gbps".into(), (qp.margin_bps / 1e9).into());
        obj.insert("qos_plans_computed".into(), qp.plans_computed.into());
        obj.insert(
            "avg_rate_bps_mean_planned".into(),
            crate::qos::mean_rate_average_bps(&w, &p.waypoints).into(),
        );
        if !args.record {
            obj.insert("recording".into(), serde_json::Value::Null);
        }
        Ok(v)
    };
    let result = sweep::run(
        grid,
        todo,
        &args.out,
        job,
        &|n| bar.set_position(n as u64),
        &|| INTERRUPTED.load(Ordering::SeqCst),
    );
    bar.finish_and_clear();
    result.map(|_| ())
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

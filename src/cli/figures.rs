//! `irsbot figures`: the paper's figures (Init, Path2, Path2_5, En_it) and the radio map
//! recomputed on a world, plus, from a sweep's results, planned vs realised energy, realised
//! rate vs r_min and the QoS frontier. PNG and SVG, and the numbers behind them as JSON.
use std::path::PathBuf;
use std::time::Instant;

use super::{usage, CliError};
use irsbot::experiments::paper::{self, StudyConfig};
use irsbot::experiments::{figures, stats, sweep};
use irsbot::internals::world::Overrides;

/// Flags of `irsbot figures`.
#[derive(Debug, clap::Args)]
pub struct FiguresArgs {
    /// The world (no override).
    #[command(flatten)]
    pub world: super::WorldArgs<super::NoOverrides>,
    /// A sweep's results (JSON lines) for the figures beyond the paper.
    #[arg(long)]
    pub from: Option<PathBuf>,
    /// Directory of the figures (created if missing).
    #[arg(long, default_value = "figures")]
    pub out_dir: PathBuf,
    /// IRS sizes M of the paper's figures, comma-separated.
    #[arg(long, default_value = "0,64,128")]
    pub irs_elements: String,
    /// r_min values (Gbit/s) of the Path figures and of En_it, comma-separated.
    #[arg(long, default_value = "2,2.5")]
    pub rmin_gbps: String,
    /// Confidence level of the QoS frontier (fraction of seeds that must meet r_min).
    #[arg(long, default_value_t = 0.95)]
    pub frontier_confidence: f64,
    /// Planner and QoS options.
    #[command(flatten)]
    pub planner: super::PlannerArgs,
}

/// Runs `irsbot figures`.
pub fn run(args: &FiguresArgs) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let world = args.world.load()?;
    let ms = sweep::parse_list(&args.irs_elements, |p| {
        p.parse::<usize>()
            .map_err(|_| format!("{p:?} is not a number of IRS elements"))
    })
    .map_err(|e| usage("--irs-elements", e))?;
    let rs = sweep::parse_list(&args.rmin_gbps, |p| match p.parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
        _ => Err(format!(
            "{p:?} is not a rate in Gbit/s (a finite number ≥ 0)"
        )),
    })
    .map_err(|e| usage("--rmin-gbps", e))?;
    if !(args.frontier_confidence > 0.0 && args.frontier_confidence <= 1.0) {
        return Err(usage("--frontier-confidence", "must be in (0, 1]").into());
    }
    for &m in &ms {
        for &r in &rs {
            world.with_overrides(&Overrides {
                irs_elements: Some(m as i64),
                rate_min_gbps: Some(r),
                seed: None,
            })?;
        }
    }
    let rows = match &args.from {
        Some(p) => Some(stats::read_rows(p).map_err(|e| usage("--from", e.to_string()))?),
        None => None,
    };
    // Every flag is checked before anything is created on disk.
    let cfg = StudyConfig {
        irs_elements: ms,
        rate_min_gbps: rs,
        plan: args.planner.plan_options(),
        qos: args.planner.qos_options()?,
    };
    std::fs::create_dir_all(&args.out_dir).map_err(|e| CliError::Output {
        path: args.out_dir.clone(),
        reason: e.to_string(),
    })?;
    let s = paper::compute(&world, &cfg)?;
    let mut files = figures::write_paper_figures(&s, &args.out_dir)?;
    let summary = serde_json::json!({
        "world": world.name,
        "source": world.source.display().to_string(),
        "qos": cfg.qos.name(),
        "cases": s.summary(),
    });
    let p = args.out_dir.join("summary.json");
    super::write_atomic(&p, serde_json::to_string_pretty(&summary)?.as_bytes())?;
    files.push(p);
    if let Some(rows) = &rows {
        let name = rows
            .first()
            .map(|r| r.setup.world.clone())
            .filter(|n| !n.is_empty())
            .unwrap_or_else(|| world.name.clone());
        files.extend(figures::write_sweep_figures(
            rows,
            &name,
            args.frontier_confidence,
            &args.out_dir,
        )?);
        let sweep_summary = serde_json::json!({
            "world": name,
            "cells": stats::cell_stats(rows),
            "frontier_confidence": args.frontier_confidence,
            "frontier": stats::frontier(rows, args.frontier_confidence),
        });
        let p = args.out_dir.join("sweep_summary.json");
        super::write_atomic(&p, serde_json::to_string_pretty(&sweep_summary)?.as_bytes())?;
        files.push(p);
    }
    for f in &files {
        println!("{}", f.display());
    }
    eprintln!(
        "figures: {} files in {} ({:.1} s)",
        files.len(),
        args.out_dir.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

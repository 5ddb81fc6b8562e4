//! `irsbot radiomap`: build and fit the radio map.
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};

use super::CliError;
use irsbot::experiments::figures::{draw_map_png, PathOverlay};
use irsbot::internals::fit::{fit_map, FitReport};
use irsbot::internals::radio::LosClass;
use irsbot::internals::radiomap::{build_exact, build_monte_carlo, MapMethod, RadioMap};
use irsbot::internals::world::{linear_to_db, FitDomain, World};

/// Largest `--monte-carlo N` accepted (the world file's own limit).
pub const MAX_MONTE_CARLO: i64 = 100_000_000;

/// Flags of `irsbot radiomap`.
#[derive(Debug, clap::Args)]
pub struct RadiomapArgs {
    /// The world and `--irs-elements`.
    #[command(flatten)]
    pub world: super::WorldArgs<super::IrsOverride>,
    /// Build the map by Monte Carlo with N fading draws per cell instead of the exact mean.
    #[arg(long, allow_hyphen_values = true)]
    pub monte_carlo: Option<i64>,
    /// Seed of the Monte Carlo map (overrides `radio_map.seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Fit domain, `db` or `linear` (overrides `radio_map.fit_domain`).
    #[arg(long, value_parser = parse_domain)]
    pub fit_domain: Option<FitDomain>,
    /// Draw the map with LOS shading and the obstacles to this PNG file.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

fn parse_domain(s: &str) -> Result<FitDomain, String> {
    match s {
        "db" => Ok(FitDomain::Db),
        "linear" => Ok(FitDomain::Linear),
        _ => Err(format!("expected `db` or `linear`, got {s:?}")),
    }
}

/// The name of a fit domain as written in world files.
pub fn domain_name(d: FitDomain) -> &'static str {
    match d {
        FitDomain::Db => "db",
        FitDomain::Linear => "linear",
    }
}

/// The fit as the JSON object of `irsbot radiomap --json`.
pub fn fit_json(r: &FitReport) -> serde_json::Value {
    serde_json::json!({
        "a": r.model.a,
        "b": r.model.b,
        "c": r.model.c,
        "nu": r.model.nu,
        "mu": r.model.mu,
        "domain": domain_name(r.domain),
        "cells": r.cells,
        "rms_db": r.rms_db,
        "mean_db": r.mean_db,
        "max_abs_db": r.max_abs_db,
        "rms_rel": r.rms_rel,
        "rms_rate_bps": r.rms_rate_bps,
        "mean_rate_bps": r.mean_rate_bps,
    })
}

/// Runs `f` with a spinner on stderr (shown only on a terminal) saying `what`.
pub fn with_spinner<T>(what: &str, f: impl FnOnce() -> T) -> T {
    let bar = ProgressBar::new_spinner();
    bar.set_message(what.to_string());
    bar.enable_steady_tick(std::time::Duration::from_millis(120));
    let out = f();
    bar.finish_and_clear();
    out
}

/// Builds the map the flags ask for, with a progress bar on stderr for Monte Carlo.
fn build(world: &World, monte_carlo: Option<usize>, seed: u64) -> RadioMap {
    match monte_carlo {
        None => build_exact(world),
        Some(n) => {
            let (nx, ny) = world.map_cells();
            let bar = ProgressBar::new((nx * ny) as u64);
            bar.set_style(
                ProgressStyle::with_template(
                    "{msg} [{bar:40}] {pos}/{len} cells, {elapsed} elapsed, ETA {eta}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            bar.set_message(format!("Monte Carlo map, {n} draws per cell"));
            let cb = |done: usize, _total: usize| bar.set_position(done as u64);
            let map = build_monte_carlo(world, n, seed, Some(&cb));
            bar.finish_and_clear();
            map
        }
    }
}

/// Runs `irsbot radiomap`.
pub fn run(args: &RadiomapArgs) -> anyhow::Result<()> {
    let monte_carlo = match args.monte_carlo {
        None => None,
        Some(n) if (1..=MAX_MONTE_CARLO).contains(&n) => Some(n as usize),
        Some(n) => {
            return Err(CliError::Usage {
                flag: "--monte-carlo".into(),
                problem: format!("must be an integer from 1 to {MAX_MONTE_CARLO}, got {n}"),
            }
            .into())
        }
    };
    let world = args.world.load()?;
    let seed = args.seed.unwrap_or(world.radio_map.seed);
    let domain = args.fit_domain.unwrap_or(world.radio_map.fit_domain);

    let t0 = Instant::now();
    let map = build(&world, monte_carlo, seed);
    let map_ms = t0.elapsed().as_secs_f64() * 1e3;
    let t1 = Instant::now();
    let fit = with_spinner("fitting eq. snr_max_est", || fit_map(&world, &map, domain));
    let fit_ms = t1.elapsed().as_secs_f64() * 1e3;
    let elapsed_ms = t0.elapsed().as_secs_f64() * 1e3;

    if let Some(png) = &args.png {
        draw_figure(&world, &map, png)?;
    }
    let report = MapReport {
        world: &world,
        map: &map,
        fit: &fit,
        stats: MapStats::of(&map),
        map_ms,
        fit_ms,
        elapsed_ms,
    };
    if args.json {
        return super::print_json(&report.json(args.png.as_deref()));
    }
    report.print_text(args.png.as_deref());
    Ok(())
}

/// The `--png` figure: the map with LOS shading, the obstacles and the straight line.
fn draw_figure(world: &World, map: &RadioMap, png: &Path) -> anyhow::Result<()> {
    let method = match map.method {
        MapMethod::Exact => "exact mean".to_string(),
        MapMethod::MonteCarlo { realizations, .. } => {
            format!("Monte Carlo, {realizations} draws")
        }
    };
    let title = format!(
        "{}: mean SNR*, M = {} ({method})",
        world.name, map.irs_elements
    );
    let straight = [world.robot.start_m, world.robot.goal_m];
    let overlays = [PathOverlay {
        label: "straight start-goal line",
        points: &straight,
        color: (255, 255, 255),
    }];
    draw_map_png(world, map, &overlays, &title, png)?;
    Ok(())
}

/// What the report says of the map beyond its fit.
struct MapStats {
    /// The fraction of free cells in each LOS class, in [`LosClass::ALL`] order.
    frac: [f64; 4],
    /// The smallest and largest mean SNR* over the free cells (linear).
    snr_min: f64,
    snr_max: f64,
    /// The mean over free cells of the Monte Carlo standard error relative to the mean.
    mean_se_rel: Option<f64>,
}

impl MapStats {
    fn of(map: &RadioMap) -> MapStats {
        let frac = map.los_fraction();
        let (snr_min, snr_max) = map
            .snr_mean
            .iter()
            .zip(&map.free)
            .filter(|(_, f)| **f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (s, _)| {
                (lo.min(*s), hi.max(*s))
            });
        let mean_se_rel = map.snr_std_err.as_ref().map(|se| {
            let (mut s, mut n) = (0.0, 0usize);
            for ((e, m), f) in se.iter().zip(&map.snr_mean).zip(&map.free) {
                if *f {
                    s += e / m;
                    n += 1;
                }
            }
            s / n.max(1) as f64
        });
        MapStats {
            frac,
            snr_min,
            snr_max,
            mean_se_rel,
        }
    }
}

/// What `irsbot radiomap` reports.
struct MapReport<'a> {
    world: &'a World,
    map: &'a RadioMap,
    fit: &'a FitReport,
    stats: MapStats,
    map_ms: f64,
    fit_ms: f64,
    elapsed_ms: f64,
}

impl MapReport<'_> {
    /// The report as the one JSON object of `--json`; `png` is the figure written, if any.
    fn json(&self, png: Option<&Path>) -> serde_json::Value {
        let MapReport {
            world,
            map,
            fit,
            map_ms,
            fit_ms,
            elapsed_ms,
            ..
        } = *self;
        let MapStats {
            frac,
            snr_min,
            snr_max,
            mean_se_rel,
        } = self.stats;
        let env = irsbot::internals::radio::RadioEnv::new(world);
        let mut los = serde_json::Map::new();
        for c in LosClass::ALL {
            los.insert(c.name().into(), frac[c as usize].into());
        }
        let mut v = serde_json::json!({
            "world": world.name,
            "irs_elements": map.irs_elements,
            "method": match map.method { MapMethod::Exact => "exact", MapMethod::MonteCarlo { .. } => "monte_carlo" },
            "cells": map.len(),
            "grid": [map.nx, map.ny],
            "resolution_m": map.resolution_m,
            "free_cells": map.free_cells(),
            "fit": fit_json(fit),
            "los_fraction": los,
            "snr_min_db": linear_to_db(snr_min),
            "snr_max_db": linear_to_db(snr_max),
            "rate_max_bps": env.rate_bps(snr_max),
            "map_ms": map_ms,
            "fit_ms": fit_ms,
            "elapsed_ms": elapsed_ms,
        });
        if let MapMethod::MonteCarlo { realizations, seed } = map.method {
            v["realizations"] = realizations.into();
            v["seed"] = seed.into();
            v["mean_rel_std_err"] = mean_se_rel.unwrap_or(0.0).into();
        }
        if let Some(p) = png {
            v["png"] = p.display().to_string().into();
        }
        v
    }

    /// The report as text for a person; `png` is the figure written, if any.
    fn print_text(&self, png: Option<&Path>) {
        let MapReport {
            world,
            map,
            fit,
            map_ms,
            fit_ms,
            ..
        } = *self;
        let MapStats {
            frac,
            snr_min,
            snr_max,
            mean_se_rel,
        } = self.stats;
        let env = irsbot::internals::radio::RadioEnv::new(world);
        println!(
            "radio map of {:?}, M = {}: {} × {} cells of {} m ({} free), {}",
            world.name,
            map.irs_elements,
            map.nx,
            map.ny,
            map.resolution_m,
            map.free_cells(),
            match map.method {
                MapMethod::Exact => "exact mean".to_string(),
                MapMethod::MonteCarlo { realizations, seed } => format!(
                    "Monte Carlo, {realizations} draws per cell, seed {seed}, mean relative standard error {:.2e}",
                    mean_se_rel.unwrap_or(0.0)
                ),
            }
        );
        println!(
            "  LOS classes  los {:.1}%  nlos_ap {:.1}%  nlos_irs {:.1}%  nlos_both {:.1}% (of free cells)",
            100.0 * frac[0],
            100.0 * frac[1],
            100.0 * frac[2],
            100.0 * frac[3]
        );
        println!(
            "  mean SNR     {:.1} .. {:.1} dB, best rate {:.3} Gbit/s",
            linear_to_db(snr_min),
            linear_to_db(snr_max),
            env.rate_bps(snr_max) / 1e9
        );
        let m = &fit.model;
        println!(
            "  fit ({} domain, {} cells): A = {:.4e}, B = {:.4e}, C = {:.4e}, ν = {:.4}, μ = {:.4}",
            domain_name(fit.domain),
            fit.cells,
            m.a,
            m.b,
            m.c,
            m.nu,
            m.mu
        );
        println!(
            "  fit error    RMS {:.2} dB, mean {:+.2} dB, max {:.1} dB; rate RMS {:.3} Gbit/s, mean {:+.3} Gbit/s",
            fit.rms_db,
            fit.mean_db,
            fit.max_abs_db,
            fit.rms_rate_bps / 1e9,
            fit.mean_rate_bps / 1e9
        );
        println!("  time         map {map_ms:.0} ms, fit {fit_ms:.0} ms");
        if let Some(p) = png {
            println!("  figure       {}", p.display());
        }
    }
}

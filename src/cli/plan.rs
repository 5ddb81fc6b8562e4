//! `irsbot plan`: plan a trajectory.
//!
//! Runs the planner ([`irsbot::internals::plan::plan`]) with the rate model the flags choose: the exact
//! model of each LOS class by default, or, with `--rate-model paper`, eq. snr_max_est fitted to
//! the exact radio map (in the world's `radio_map.fit_domain`). The map is built only where the
//! fit or `--png` needs it. An infeasible plan is a result (exit 0), reported with the best
//! rate found.
use std::path::{Path, PathBuf};
use std::time::Instant;

use irsbot::experiments::figures::{draw_plan_png, PathOverlay};
use irsbot::internals::world::World;
use irsbot::pipeline::{PlanStage, RadioStage};

/// Flags of `irsbot plan`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// The world and the overrides of a plan.
    #[command(flatten)]
    pub world: super::WorldArgs<super::PlanOverrides>,
    /// Planner and QoS options.
    #[command(flatten)]
    pub planner: super::PlannerArgs,
    /// Draw the map with LOS shading, the obstacles, the initial path and the plan to this PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Progress of a plan over one second, on stderr: `auto` (a spinner when stderr is a
    /// terminal), `lines` (one line per stage or SCO iteration) or `off`.
    #[arg(long, value_enum, default_value_t = super::progress::ProgressArg::Auto)]
    pub progress: super::progress::ProgressArg,
}

fn xy(points: &[irsbot::internals::geometry::Vec2]) -> Vec<[f64; 2]> {
    points.iter().map(|p| [p.x, p.y]).collect()
}

/// Runs `irsbot plan`.
pub fn run(args: &PlanArgs) -> anyhow::Result<()> {
    let t_all = Instant::now();
    let cancel = super::cancel_on_signals();
    let w = args.world.load()?;
    let qos_opts = args.planner.qos_options()?;
    let mut opts = args.planner.plan_options();
    let display = super::progress::Display::new(args.progress, cancel.clone());
    opts.watch = display.watch.clone();
    // The map only where something needs it: the paper's fit, or the figure.
    let mut radio = RadioStage::build_for(&w, opts.rate_model, false);
    let stage = PlanStage::build(&w, &radio, &opts, &qos_opts);
    display.finish();
    // Interrupted: nothing is printed or written (the figure included).
    if cancel.is_cancelled() {
        return Err(super::CliError::Interrupted(format!(
            "the plan of {} was stopped by a signal after {:.1} s; nothing was written",
            w.source.display(),
            t_all.elapsed().as_secs_f64()
        ))
        .into());
    }
    // The stage timings, before the figure's map (if any) is built.
    let timings = Timings {
        map_ms: radio.map_ms,
        model_ms: stage.model_ms,
        plan_ms: stage.plan_ms,
    };
    if let Some(png) = &args.png {
        draw_figure(&w, &mut radio, &stage, png)?;
    }
    let p = &stage.qos_plan.plan;
    let initial_map_rate = p.iterations.first().map(|i| {
        let problem = irsbot::internals::plan::Problem::from_world(&w);
        irsbot::internals::plan::PathAverage::new(
            irsbot::internals::plan::PathRate::MeanMap(&problem.env),
            irsbot::internals::plan::Sampling::Waypoints,
        )
        .bps(&i.waypoints)
    });
    let report = PlanReport {
        world: &w,
        radio: &radio,
        stage: &stage,
        timings,
        initial_map_rate,
        elapsed_ms: t_all.elapsed().as_secs_f64() * 1e3,
    };
    if args.json {
        return super::print_json(&report.json());
    }
    report.print_text(args.png.as_deref());
    Ok(())
}

/// The `--png` figure: the map with LOS shading, the initial path and the plan.
fn draw_figure(
    w: &World,
    radio: &mut RadioStage,
    stage: &PlanStage,
    png: &Path,
) -> anyhow::Result<()> {
    let p = &stage.qos_plan.plan;
    let initial_label = p.initial.map_or_else(
        || format!("best path found ({})", p.status.name()),
        |i| format!("initial ({})", i.name()),
    );
    let initial: &[irsbot::internals::geometry::Vec2] = p
        .iterations
        .first()
        .map(|i| i.waypoints.as_slice())
        .unwrap_or(&[]);
    let mut overlays = vec![PathOverlay {
        label: &initial_label,
        points: initial,
        color: (230, 120, 20),
    }];
    if p.feasible() {
        overlays.push(PathOverlay {
            label: "plan (Algorithm 1)",
            points: &p.waypoints,
            color: (200, 0, 40),
        });
    }
    let title = format!(
        "{}: M = {}, r_min = {:.2} Gbit/s, {:?}",
        w.name,
        w.irs.elements,
        w.mission.rate_min_bps / 1e9,
        p.status
    );
    let map = radio.ensure_map(w);
    draw_plan_png(w, map, &overlays, &title, png)?;
    Ok(())
}

/// How long the stages took (ms).
struct Timings {
    map_ms: f64,
    model_ms: f64,
    plan_ms: f64,
}

/// What `irsbot plan` reports: the world, the stages and what was measured of them.
struct PlanReport<'a> {
    world: &'a World,
    radio: &'a RadioStage,
    stage: &'a PlanStage,
    timings: Timings,
    /// The initial path's time-average rate on the exact map (bit/s).
    initial_map_rate: Option<f64>,
    elapsed_ms: f64,
}

impl PlanReport<'_> {
    /// The report as the one JSON object of `--json`.
    fn json(&self) -> serde_json::Value {
        let PlanReport {
            world: w,
            radio,
            stage,
            initial_map_rate,
            elapsed_ms,
            ..
        } = *self;
        let Timings {
            map_ms,
            model_ms,
            plan_ms,
        } = self.timings;
        let qp = &stage.qos_plan;
        let p = &qp.plan;
        let iterations: Vec<serde_json::Value> = p
            .iterations
            .iter()
            .map(|i| {
                serde_json::json!({
                    "energy_j": i.energy_j,
                    "avg_rate_bps": i.avg_rate_bps,
                    "solve_ms": i.solve_ms,
                })
            })
            .collect();
        serde_json::json!({
            "world": w.name,
            "irs_elements": w.irs.elements,
            "rate_min_bps": w.mission.rate_min_bps,
            "obstacles": stage.options.obstacles,
            "feasible": p.feasible(),
            "rate_model": stage.options.rate_model,
            "average": stage.promise.average,
            "subsamples": stage.promise.subsamples,
            "initial": p.initial,
            "starts": p.starts,
            "rate_bound_bps": p.rate_bound_bps,
            "status": p.status,
            "message": p.message,
            "iterations": iterations,
            "energy_j": p.energy_j,
            "avg_rate_bps_model": p.avg_rate_bps_model,
            "avg_rate_bps_map": p.avg_rate_bps_map,
            "avg_rate_bps_map_waypoints": p.avg_rate_bps_map_waypoints,
            "avg_rate_bps_map_integral": p.avg_rate_bps_map_integral,
            "avg_rate_bps_mean": stage.mean_rate_bps,
            "qos": qp.qos,
            "qos_margin_bps": qp.margin_bps,
            "qos_success_estimate": qp.success_estimate,
            "qos_success": qp.verification.map(|v| v.success),
            "qos_success_lower_bound": qp.verification.map(|v| v.lower_bound),
            "qos_success_lower_bound_wilson": qp.verification.map(|v| v.lower_bound_wilson),
            "qos_held": qp.qos_held(),
            "qos_trials": qp.verification.map(|v| v.trials),
            "qos_planned_for": qp.verification.map(|v| v.planned_for),
            "waypoints": xy(&p.waypoints),
            "initial_waypoints": p.iterations.first().map(|i| xy(&i.waypoints)),
            "initial_avg_rate_bps_model": p.iterations.first().map(|i| i.avg_rate_bps),
            "initial_avg_rate_bps_map": initial_map_rate,
            "fit": radio.fit.as_ref().map(|fit| serde_json::json!({
                "domain": fit.domain,
                "model": fit.model,
                "rms_db": fit.rms_db,
                "mean_db": fit.mean_db,
            })),
            "map_ms": map_ms,
            "model_ms": model_ms,
            "graph_ms": p.graph_ms,
            "sco_ms": p.sco_ms,
            "plan_ms": plan_ms,
            "elapsed_ms": elapsed_ms,
        })
    }

    /// The report as text for a person; `png` is the figure written, if any.
    fn print_text(&self, png: Option<&Path>) {
        self.print_setup();
        self.print_result();
        let p = &self.stage.qos_plan.plan;
        let Timings {
            model_ms, plan_ms, ..
        } = self.timings;
        let elapsed_ms = self.elapsed_ms;
        println!(
            "  time        model {model_ms:.1} ms, graph {:.1} ms, SCO {:.1} ms, plan {plan_ms:.1} ms, total {elapsed_ms:.0} ms; {} waypoints",
            p.graph_ms,
            p.sco_ms,
            p.waypoints.len()
        );
        if let Some(png) = png {
            println!("  figure      {}", png.display());
        }
    }

    /// The world, the promise, the fit and the starts of Algorithm 1.
    fn print_setup(&self) {
        let (w, radio, stage) = (self.world, self.radio, self.stage);
        let p = &stage.qos_plan.plan;
        let Timings {
            map_ms, model_ms, ..
        } = self.timings;
        println!(
            "plan {:?} ({}): M = {}, r_min = {:.3} Gbit/s, obstacles {:?}",
            w.name,
            w.source.display(),
            w.irs.elements,
            gbps(w.mission.rate_min_bps),
            stage.options.obstacles
        );
        println!("  promise     {}", stage.promise.describe());
        if let Some(fit) = &radio.fit {
            println!(
                "  fit         {} domain, RMS {:.2} dB, bias {:+.2} dB (map {:.0} ms, fit {:.0} ms)",
                format!("{:?}", fit.domain).to_lowercase(),
                fit.rms_db,
                fit.mean_db,
                map_ms,
                model_ms
            );
        }
        for s in &p.starts {
            println!(
                "  start       {:<10} {:>9.2} J, promised {:.4} Gbit/s{}",
                s.initial.name(),
                s.initial_energy_j,
                gbps(s.initial_avg_rate_bps),
                match &s.status {
                    Some(st) => format!(
                        " → SCO {:.2} J in {} iteration(s), {:?}",
                        s.energy_j, s.iterations, st
                    ),
                    None if s.feasible => " (not optimised)".to_string(),
                    None => " (below r_min)".to_string(),
                }
            );
        }
    }

    /// The verdict, the initial path, the iterations and the final plan.
    fn print_result(&self) {
        let (w, p) = (self.world, &self.stage.qos_plan.plan);
        let initial_map_rate = self.initial_map_rate;
        let initial = p.initial.map_or("none", |i| i.name());
        println!(
            "  result      {} — initial {initial}, status {:?}",
            p.verdict(),
            p.status
        );
        println!("  why         {}", p.message);
        println!(
            "  promise     {}",
            self.stage.qos_plan.promise(w.mission.rate_min_bps)
        );
        if let (Some(first), Some(map_rate)) = (p.iterations.first(), initial_map_rate) {
            println!(
                "  initial     energy {:.2} J, average rate {:.4} Gbit/s by the model, {:.4} Gbit/s on the exact map",
                first.energy_j,
                gbps(first.avg_rate_bps),
                gbps(map_rate)
            );
        }
        if !p.iterations.is_empty() {
            println!("  iterations  j   energy (J)   model rate (Gbit/s)   P4 solve (ms)");
            for (j, it) in p.iterations.iter().enumerate() {
                println!(
                    "              {j:<3} {:>10.2}   {:>8.4}              {:>8.2}",
                    it.energy_j,
                    gbps(it.avg_rate_bps),
                    it.solve_ms
                );
            }
        }
        println!(
            "  final       energy {:.2} J, average rate {:.4} Gbit/s by the model, {:.4} Gbit/s on the exact map ({:.4} at the waypoints, {:.4} as the time integral)",
            p.energy_j,
            gbps(p.avg_rate_bps_model),
            gbps(p.avg_rate_bps_map),
            gbps(p.avg_rate_bps_map_waypoints),
            gbps(p.avg_rate_bps_map_integral)
        );
        if p.feasible() && p.avg_rate_bps_map < w.mission.rate_min_bps {
            let why = match self.stage.options.rate_model {
                irsbot::internals::rate_model::RateModelKind::Paper => {
                    " (the paper's fitted model is blind to LOS/NLOS)"
                }
                irsbot::internals::rate_model::RateModelKind::LosAware => "",
            };
            println!(
                "  note        the exact map rate misses r_min by {:.4} Gbit/s{why}",
                gbps(w.mission.rate_min_bps - p.avg_rate_bps_map)
            );
        }
    }
}

/// Gbit/s from bit/s.
fn gbps(r: f64) -> f64 {
    r / 1e9
}

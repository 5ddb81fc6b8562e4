//! `irsbot run`: a closed-loop episode. Exact radio map → fit (eq. snr_max_est) → plan
//! (Algorithm 1) → the DC-motor robot tracks it in rapier2d → MCAP recording + summary.
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde_json::json;

use super::CliError;
use crate::fit::fit_map;
use crate::plan::{plan, Plan, PlanOptions};
use crate::radiomap::build_exact;
use crate::record::Recorder;
use crate::sim::{run_episode, Episode, EpisodeOptions, SimError};
use crate::world::{Overrides, World};

/// Flags of `irsbot run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The world file.
    pub world: PathBuf,
    /// Number of IRS elements M (overrides the world).
    #[arg(long, allow_hyphen_values = true)]
    pub irs_elements: Option<i64>,
    /// Minimum average rate r_min in Gbit/s (overrides the world).
    #[arg(long, allow_hyphen_values = true)]
    pub rmin_gbps: Option<f64>,
    /// Seed of the fading draws (overrides the world).
    #[arg(long, allow_hyphen_values = true)]
    pub seed: Option<u64>,
    /// Planner and QoS options.
    #[command(flatten)]
    pub planner: super::PlannerArgs,
    /// Recording file (default `recordings/<world>-M<M>-r<rmin>-s<seed>.mcap`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Raised by SIGINT/SIGTERM; the episode loop and the stages check it.
pub(crate) static INTERRUPTED: AtomicBool = AtomicBool::new(false);

#[cfg(unix)]
extern "C" fn on_signal(_sig: libc::c_int) {
    // Only an atomic store: async-signal-safe.
    INTERRUPTED.store(true, Ordering::SeqCst);
}

/// Installs the SIGINT/SIGTERM handler that raises [`INTERRUPTED`].
pub(crate) fn install_signal_handler() {
    #[cfg(unix)]
    {
        let handler = on_signal as extern "C" fn(libc::c_int);
        // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
        unsafe {
            libc::signal(libc::SIGINT, handler as libc::sighandler_t);
            libc::signal(libc::SIGTERM, handler as libc::sighandler_t);
        }
    }
}

fn check_interrupt(stage: &str) -> Result<(), CliError> {
    if INTERRUPTED.load(Ordering::SeqCst) {
        Err(CliError::Interrupted(format!("during {stage}")))
    } else {
        Ok(())
    }
}

/// The default recording path `recordings/<world>-M<M>-r<rmin>-s<seed>.mcap`.
pub fn default_recording_path(world: &World) -> PathBuf {
    let name: String = world
        .name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    PathBuf::from("recordings").join(format!(
        "{}-M{}-r{}-s{}.mcap",
        name, world.irs.elements, world.file.mission.rate_min_gbps, world.sim.seed
    ))
}

/// Stage timings (ms).
#[derive(Debug, Default, Clone, Copy)]
struct Timings {
    map_ms: f64,
    fit_ms: f64,
    plan_ms: f64,
    episode_ms: f64,
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Runs `irsbot run`.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let t0 = Instant::now();
    install_signal_handler();
    let overrides = Overrides {
        irs_elements: args.irs_elements,
        rate_min_gbps: args.rmin_gbps,
        seed: args.seed,
    };
    let world = super::load_world(&args.world, &overrides)?;
    let mut tm = Timings::default();

    let t = Instant::now();
    let map = build_exact(&world);
    tm.map_ms = ms(t);
    check_interrupt("the radio map")?;
    let t = Instant::now();
    let fit = fit_map(&world, &map, world.radio_map.fit_domain);
    tm.fit_ms = ms(t);
    check_interrupt("the fit")?;
    let t = Instant::now();
    let qos_opts = crate::qos::QosOptions {
        mode: args.planner.qos,
        confidence: super::figures::check_confidence(args.planner.qos_confidence)?,
        ..Default::default()
    };
    let the_plan = crate::qos::plan_with_qos(
        &world,
        &fit.model,
        &PlanOptions {
            obstacles: args.planner.obstacles,
            ..Default::default()
        },
        &qos_opts,
    )
    .plan;
    tm.plan_ms = ms(t);
    check_interrupt("planning")?;

    let mut outcome: Option<(Episode, PathBuf, usize)> = None;
    if the_plan.feasible {
        let path = args
            .out
            .clone()
            .unwrap_or_else(|| default_recording_path(&world));
        // Only the default `recordings/` folder is created; a mistyped --out directory is an
        // error rather than a new folder somewhere.
        if let Some(dir) = path.parent().filter(|_| args.out.is_none()) {
            if !dir.as_os_str().is_empty() && !dir.exists() {
                std::fs::create_dir_all(dir).map_err(|e| CliError::Output {
                    path: path.clone(),
                    reason: format!("cannot create {}: {e}", dir.display()),
                })?;
            }
        }
        let output = |e: crate::record::RecordError| CliError::Output {
            path: path.clone(),
            reason: e.to_string(),
        };
        let mut rec = Recorder::create(&path).map_err(output)?;
        rec.write_maps(&map);
        rec.write_plan(&the_plan, world.robot.antenna_height_m * 0.1);
        let t = Instant::now();
        let opts = EpisodeOptions {
            seed: world.sim.seed,
            interrupt: Some(&INTERRUPTED),
            ..Default::default()
        };
        let ep = match run_episode(&world, &the_plan.waypoints, &opts, &mut rec) {
            Ok(ep) => ep,
            // Dropping the recorder removes its temporary file.
            Err(SimError::Interrupted { t_s }) => {
                drop(rec);
                return Err(CliError::Interrupted(format!("the episode at t = {t_s:.3} s")).into());
            }
            Err(e) => {
                drop(rec);
                return Err(anyhow::Error::new(e).context("episode"));
            }
        };
        tm.episode_ms = ms(t);
        let messages = rec.message_count();
        check_interrupt("the recording")?;
        let written = rec.finish().map_err(output)?;
        outcome = Some((ep, written, messages));
    }
    let elapsed_ms = ms(t0);

    if args.json {
        super::print_json(&summary_json(
            &world,
            &the_plan,
            outcome.as_ref(),
            elapsed_ms,
        ))
    } else {
        print!(
            "{}",
            summary_text(&world, &the_plan, outcome.as_ref(), elapsed_ms, &tm, &fit)
        );
        Ok(())
    }
}

pub(crate) fn summary_json(
    world: &World,
    p: &Plan,
    outcome: Option<&(Episode, PathBuf, usize)>,
    elapsed_ms: f64,
) -> serde_json::Value {
    let ep = outcome.map(|o| &o.0);
    json!({
        "world": world.name,
        "irs_elements": world.irs.elements,
        "seed": world.sim.seed,
        "feasible": p.feasible,
        "initial": p.initial,
        "plan_status": p.status,
        "plan_message": p.message,
        "plan_iterations": p.iterations.len(),
        "episode_skipped": ep.is_none(),
        "energy_planned_j": p.energy_j,
        "energy_realised_j": ep.map(|e| e.energy_realised_j),
        "energy_gap_j": ep.map(|e| e.energy_gap_j()),
        "waiting_slots": ep.map(|e| e.waiting_slots),
        "energy_gap_waiting_j": ep.map(|e| e.energy_gap_waiting_j()),
        "energy_regenerated_j": ep.map(|e| e.energy_regenerated_j),
        "avg_rate_bps_model": p.avg_rate_bps_model,
        "avg_rate_bps_map_planned": p.avg_rate_bps_map,
        "avg_rate_bps_map": ep.map(|e| e.avg_rate_bps_map),
        "avg_rate_bps_realised": ep.map(|e| e.avg_rate_bps_realised),
        "rate_min_bps": world.mission.rate_min_bps,
        "qos_met": ep.map(|e| e.qos_met),
        "collisions": ep.map(|e| e.collision_count()),
        "obstacle_collisions": ep.map(|e| e.obstacle_collisions),
        "wall_collisions": ep.map(|e| e.wall_collisions),
        "first_collision_s": ep.and_then(|e| e.first_collision_s),
        "deepest_penetration_m": ep.map(|e| e.deepest_penetration_m),
        "min_clearance_m": ep.and_then(|e| e.min_clearance_m),
        "rms_tracking_error_m": ep.map(|e| e.rms_tracking_error_m),
        "max_tracking_error_m": ep.map(|e| e.max_tracking_error_m),
        "max_waypoint_error_m": ep.map(|e| e.max_waypoint_error_m),
        "sim_steps": ep.map(|e| e.sim_steps),
        "recording": outcome.map(|o| o.1.display().to_string()),
        "elapsed_ms": elapsed_ms,
    })
}

fn gbps(x: f64) -> String {
    format!("{:.3}", x / 1e9)
}

fn summary_text(
    world: &World,
    p: &Plan,
    outcome: Option<&(Episode, PathBuf, usize)>,
    elapsed_ms: f64,
    tm: &Timings,
    fit: &crate::fit::FitReport,
) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let m = &world.mission;
    let _ = writeln!(
        s,
        "irsbot run: world \"{}\" (M = {}, N = {}, r_min = {} Gbit/s, K = {} slots of {} s, seed {})",
        world.name,
        world.irs.elements,
        world.access_point.antennas,
        gbps(m.rate_min_bps),
        m.timeslots,
        m.slot_s,
        world.sim.seed
    );
    let _ = writeln!(
        s,
        "fit         eq. snr_max_est in the {} domain over {} free cells: RMS error {:.1} dB",
        format!("{:?}", fit.domain).to_lowercase(),
        fit.cells,
        fit.rms_db
    );
    let initial = match p.initial {
        Some(i) => format!("{i:?}").to_uppercase(),
        None => "none".into(),
    };
    let _ = writeln!(
        s,
        "plan        {}, initial path {}: {}",
        if p.feasible { "feasible" } else { "INFEASIBLE" },
        initial,
        p.message
    );
    let Some((ep, path, messages)) = outcome else {
        let _ = writeln!(
            s,
            "episode     skipped: no path meets r_min by the fitted model (best model rate {} Gbit/s, \
             exact map {} Gbit/s, r_min {} Gbit/s); nothing recorded",
            gbps(p.avg_rate_bps_model),
            gbps(p.avg_rate_bps_map),
            gbps(m.rate_min_bps)
        );
        let _ = writeln!(s, "elapsed     {elapsed_ms:.0} ms");
        return s;
    };
    let gap = ep.energy_gap_j();
    let _ = writeln!(
        s,
        "energy      planned {:.1} J, realised {:.1} J: gap {:+.1} J ({:+.2}%)",
        ep.energy_planned_j,
        ep.energy_realised_j,
        gap,
        100.0 * gap / ep.energy_planned_j
    );
    let _ = writeln!(
        s,
        "            waiting slots: {} ({:+.1} J of the gap: at rest the drive draws P0 = {:.2} W, \
         the plan charges c3 = {:.2} W); moving slots {:+.1} J (speed changes: m·a work, i²R)",
        ep.waiting_slots,
        ep.energy_gap_waiting_j(),
        ep.electronics_power_w,
        world.robot.energy.c3,
        gap - ep.energy_gap_waiting_j()
    );
    let _ = writeln!(
        s,
        "rate        model {} | exact map along the realised path {} (plan: {}) | realised {} \
         Gbit/s vs r_min {}: QoS {}",
        gbps(p.avg_rate_bps_model),
        gbps(ep.avg_rate_bps_map),
        gbps(p.avg_rate_bps_map),
        gbps(ep.avg_rate_bps_realised),
        gbps(ep.rate_min_bps),
        if ep.qos_met { "met" } else { "MISSED" }
    );
    let clearance = match (ep.min_clearance_m, ep.min_clearance_s) {
        (Some(c), Some(t)) => format!("min clearance to the true ellipses {c:.3} m (t = {t:.2} s)"),
        _ => "no obstacles".into(),
    };
    let collisions = match ep.first_collision_s {
        None => "0 collisions".to_string(),
        Some(t) => format!(
            "{} COLLISIONS ({} obstacle, {} wall; first at t = {t:.3} s, deepest {:.1} mm)",
            ep.collision_count(),
            ep.obstacle_collisions,
            ep.wall_collisions,
            ep.deepest_penetration_m * 1e3
        ),
    };
    let _ = writeln!(s, "safety      {collisions}; {clearance}");
    let _ = writeln!(
        s,
        "tracking    error RMS {:.3} m, max {:.3} m; at the slot times max {:.3} m; final {:.3} m",
        ep.rms_tracking_error_m, ep.max_tracking_error_m, ep.max_waypoint_error_m, ep.final_error_m
    );
    let _ = writeln!(
        s,
        "simulation  {} steps of {} ms, telemetry {} Hz",
        ep.sim_steps,
        ep.step_s * 1e3,
        world.sim.telemetry_hz
    );
    let _ = writeln!(
        s,
        "recording   {} ({} messages); open it in Foxglove with foxglove/irsbot-layout.json",
        path.display(),
        messages
    );
    let _ = writeln!(
        s,
        "elapsed     {:.0} ms (map {:.0}, fit {:.0}, plan {:.0}, episode + recording {:.0})",
        elapsed_ms, tm.map_ms, tm.fit_ms, tm.plan_ms, tm.episode_ms
    );
    s
}

/// Runs the pipeline of `irsbot run` without the command line: plan with `opts`, then the
/// episode recorded to `path` (if `Some`). Used by tests and benches.
pub fn plan_and_run(
    world: &World,
    opts: &PlanOptions,
    path: Option<&Path>,
) -> anyhow::Result<(Plan, Option<Episode>)> {
    let map = build_exact(world);
    let fit = fit_map(world, &map, world.radio_map.fit_domain);
    let the_plan = plan(world, &fit.model, opts);
    if !the_plan.feasible {
        return Ok((the_plan, None));
    }
    let eo = EpisodeOptions {
        seed: world.sim.seed,
        ..Default::default()
    };
    let ep = match path {
        Some(path) => {
            let mut rec = Recorder::create(path)?;
            rec.write_maps(&map);
            rec.write_plan(&the_plan, world.robot.antenna_height_m * 0.1);
            let ep = run_episode(world, &the_plan.waypoints, &eo, &mut rec)?;
            rec.finish()?;
            ep
        }
        None => run_episode(world, &the_plan.waypoints, &eo, &mut ())?,
    };
    Ok((the_plan, Some(ep)))
}

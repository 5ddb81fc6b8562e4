//! `irsbot run`: a closed-loop episode ([`pipeline::run`]): plan (Algorithm 1, on the rate
//! model the flags choose: the exact model of each LOS class by default, eq. snr_max_est fitted
//! to the exact radio map with `--rate-model paper`) → the DC-motor robot tracks it in
//! rapier2d → MCAP recording + summary.
use std::fmt::Write;
use std::path::{Path, PathBuf};

use super::CliError;
use irsbot::internals::plan::PlanStatus;
use irsbot::internals::sim::Episode;
use irsbot::internals::world::World;
use irsbot::pipeline::{self, ReplanRecord, Run};

/// Flags of `irsbot run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The world and the overrides of an episode.
    #[command(flatten)]
    pub world: super::WorldArgs<super::EpisodeOverrides>,
    /// Planner and QoS options.
    #[command(flatten)]
    pub planner: super::PlannerArgs,
    /// Recording file (default `recordings/<world>-M<M>-r<rmin>-s<seed>.mcap`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Replanning.
    #[command(flatten)]
    pub replanning: super::ReplanArgs,
    /// Progress of a plan or replan over one second, on stderr: `auto` (a spinner when stderr
    /// is a terminal), `lines` (one line per stage or SCO iteration) or `off`.
    #[arg(long, value_enum, default_value_t = super::progress::ProgressArg::Auto)]
    pub progress: super::progress::ProgressArg,
}

/// Runs `irsbot run`: [`pipeline::run`], then the summary on stdout.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let cancel = super::cancel_on_signals();
    let world = args.world.load()?;
    let path = args
        .out
        .clone()
        .unwrap_or_else(|| pipeline::default_recording_path(&world, world.sim.seed));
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
    let display = super::progress::Display::new(args.progress, cancel.clone());
    let opts = pipeline::Options {
        plan: irsbot::internals::plan::PlanOptions {
            watch: display.watch.clone(),
            ..args.planner.plan_options()
        },
        qos: args.planner.qos_options()?,
        episode: pipeline::EpisodeConfig {
            recording: Some(path),
            replan: args.replanning.policy(&args.planner)?,
            safety: args.replanning.safety(),
            cancel,
            ..Default::default()
        },
    };
    let run = pipeline::run(&world, &opts);
    display.finish();
    let run = run?;
    if args.json {
        println!("{}", run.summary().to_json_line()?);
    } else {
        print!("{}", summary_text(&world, &run));
    }
    Ok(())
}

fn gbps(x: f64) -> String {
    format!("{:.3}", x / 1e9)
}

/// The summary for a person: what `--json` says, in words, with the stage timings.
fn summary_text(world: &World, run: &Run) -> String {
    let mut s = String::new();
    write_setup(&mut s, world, run);
    match run
        .report
        .episode
        .as_ref()
        .zip(run.report.recording.as_ref())
    {
        None => write_skipped(&mut s, world, run),
        Some((ep, path)) => {
            write_energy(&mut s, world, run, ep);
            write_outcome(&mut s, world, run, ep, path);
        }
    }
    s
}

/// The world, the rate model and the plan's verdict.
fn write_setup(s: &mut String, world: &World, run: &Run) {
    let p = run.plan.plan();
    let fit = &run.radio.fit;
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
    match fit {
        Some(fit) => {
            let _ = writeln!(
                s,
                "model       {}: eq. snr_max_est fitted in the {} domain over {} free cells, RMS error {:.1} dB",
                run.plan.promise.describe(),
                format!("{:?}", fit.domain).to_lowercase(),
                fit.cells,
                fit.rms_db
            );
        }
        None => {
            let _ = writeln!(
                s,
                "model       {}: the exact eq. snr_max_est of each LOS class (DESIGN §6)",
                run.plan.promise.describe()
            );
        }
    }
    let initial = p.initial.map_or("none", |i| i.name());
    let _ = writeln!(
        s,
        "plan        {}, initial path {}: {}",
        p.verdict(),
        initial,
        p.message
    );
    let _ = writeln!(s, "promise     {}", run.summary().plan.qos_promise);
}

/// No episode: the plan met r_min by no path.
fn write_skipped(s: &mut String, world: &World, run: &Run) {
    let p = run.plan.plan();
    let sm = run.summary();
    let m = &world.mission;
    let elapsed_ms = sm.timings.elapsed_ms;
    let _ = writeln!(
        s,
        "episode     skipped: {} by the promise in force ({}; best model rate {} Gbit/s, \
         exact map {} Gbit/s, r_min {} Gbit/s)",
        if p.status == PlanStatus::Infeasible {
            "no path can meet r_min (certified)"
        } else {
            "no path meeting r_min was found (not proven infeasible)"
        },
        sm.setup.qos,
        gbps(p.avg_rate_bps_model),
        gbps(p.avg_rate_bps_map),
        gbps(m.rate_min_bps)
    );
    if let Some(path) = &run.report.recording {
        let _ = writeln!(
            s,
            "recording   {} (scene, maps, the best path found and the planner's events; \
             {} messages); open it in Foxglove with foxglove/irsbot-layout.json",
            path.display(),
            run.report.messages
        );
    }
    let _ = writeln!(s, "elapsed     {elapsed_ms:.0} ms");
}

/// Replanning and the energy planned and realised, by cause.
fn write_energy(s: &mut String, world: &World, run: &Run, ep: &Episode<ReplanRecord>) {
    let sm = run.summary();
    let gap = ep.energy_gap_j();
    if sm.setup.replan != pipeline::ReplanMode::Off {
        let times: Vec<f64> = ep.replans.iter().map(|r| r.solve_ms).collect();
        let _ = writeln!(
            s,
            "replanning  {}: {} replan(s) ({} short of the budget left), re-solve mean {:.1} ms, \
             max {:.1} ms; the initial plan was {:.1} J, the slots as executed {:.1} J",
            sm.setup.replan.name(),
            ep.replans.len(),
            ep.replans.iter().filter(|r| !r.feasible).count(),
            times.iter().sum::<f64>() / times.len().max(1) as f64,
            times.iter().copied().fold(0.0, f64::max),
            ep.energy_planned_initial_j,
            ep.energy_planned_j
        );
    }
    let _ = writeln!(
        s,
        "energy      planned {:.1} J, realised {:.1} J: gap {:+.1} J ({:+.2}%)",
        ep.energy_planned_j,
        ep.energy_realised_j,
        gap,
        100.0 * gap / ep.energy_planned_j
    );
    let b = &ep.energy_breakdown;
    if ep.energy_planned_acceleration_j > 0.0 {
        let _ = writeln!(
            s,
            "            planned = eq. en_mot {:.1} J + velocity changes {:.1} J (--energy-model \
             drive); realised beyond en_mot: copper + work + braking = {:.1} J",
            ep.energy_planned_j - ep.energy_planned_acceleration_j,
            ep.energy_planned_acceleration_j,
            b.copper_j + b.work_j + b.braking_j
        );
    }
    let _ = writeln!(
        s,
        "            by cause (realised − en_mot): speed profile {:+.1} J (the speeds driven vs the plan's constant \
         ones), copper {:+.1} J (i²R of accelerating and correcting), work {:+.1} J (m·a·v), \
         braking {:+.1} J (not regenerated), waiting slots {:+.1} J ({} slot(s): at rest the \
         drive draws P0 = {:.2} W, the plan charges c3 = {:.2} W)",
        b.speed_profile_j,
        b.copper_j,
        b.work_j,
        b.braking_j,
        b.waiting_j,
        ep.waiting_slots,
        ep.electronics_power_w,
        world.robot.energy.c3
    );
}

/// The blockers, the safety layer and the disturbance, when the world has them.
fn write_scenario(s: &mut String, world: &World, ep: &Episode<ReplanRecord>) {
    if !world.blockers.is_empty() {
        let clear = ep
            .min_clearance_blockers_m
            .map_or("-".into(), |c| format!("{c:.3} m"));
        let _ = writeln!(
            s,
            "blockers    {} moving: {} collision(s) while the robot moved, {} passive contact(s) (a blocker walked into the stopped robot); min clearance {clear}; the AP link was blocked by them for {:.2} s",
            world.blockers.len(),
            ep.blocker_collisions,
            ep.passive_contacts,
            ep.blockage_s
        );
    }
    if world.blockers.is_empty() && ep.safety_interventions == 0 && ep.disturbance.is_none() {
        return;
    }
    let _ = writeln!(
        s,
        "            safety layer: {} intervention(s), stopped {:.2} s, reference {:.2} s behind the plan at the end",
        ep.safety_interventions, ep.stopped_s, ep.reference_delay_s
    );
    if let Some(d) = &ep.disturbance {
        let _ = writeln!(
            s,
            "disturbance payload {:+.2} kg, friction ×{:.3}, k_t ×{:.3}, R ×{:.3}, R_int {:.3} Ω, slip {:.3}, initial error ({:+.3}, {:+.3}) m",
            d.payload_kg,
            d.rolling_friction_scale,
            d.torque_constant_scale,
            d.resistance_scale,
            d.battery_resistance_ohm,
            d.wheel_slip,
            d.initial_error_m[0],
            d.initial_error_m[1]
        );
    }
}

/// The rate, safety, tracking, simulation, recording and timings of the episode.
fn write_outcome(
    s: &mut String,
    world: &World,
    run: &Run,
    ep: &Episode<ReplanRecord>,
    path: &Path,
) {
    let p = run.plan.plan();
    let sm = run.summary();
    let messages = run.report.messages;
    let elapsed_ms = sm.timings.elapsed_ms;
    let _ = writeln!(
        s,
        "rate        promised {} | exact map along the realised path {} (plan: {}) | realised {} \
         Gbit/s (bits delivered over K·Δt; {} at the slot instants) vs r_min {}: QoS {}",
        gbps(p.avg_rate_bps_model),
        gbps(ep.avg_rate_bps_map),
        gbps(p.avg_rate_bps_map),
        gbps(ep.avg_rate_bps_realised),
        gbps(ep.avg_rate_bps_realised_waypoints),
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
            "{} COLLISIONS ({} obstacle, {} wall, {} blocker; first at t = {t:.3} s, deepest {:.1} mm)",
            ep.collision_count(),
            ep.obstacle_collisions,
            ep.wall_collisions,
            ep.blocker_collisions,
            ep.deepest_penetration_m * 1e3
        ),
    };
    let _ = writeln!(s, "safety      {collisions}; {clearance}");
    write_scenario(s, world, ep);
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
        "elapsed     {:.0} ms (map {:.0}, model {:.0}, plan {:.0} [graph {:.0}, SCO {:.0}], episode + recording {:.0})",
        elapsed_ms, sm.timings.map_ms, sm.timings.model_ms, sm.timings.plan_ms, sm.timings.graph_ms, sm.timings.sco_ms, sm.timings.episode_ms
    );
}

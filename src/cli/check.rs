//! `irsbot check`: validate a world file and print a one-screen summary.
use irsbot::internals::radio::{LosClass, RadioEnv};
use irsbot::internals::world::{linear_to_db, World};

/// Flags of `irsbot check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// The world (no override).
    #[command(flatten)]
    pub world: super::WorldArgs<super::NoOverrides>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `irsbot check`.
pub fn run(args: &CheckArgs) -> anyhow::Result<()> {
    let w = args.world.load()?;
    let env = RadioEnv::new(&w);
    if args.json {
        return super::print_json(&summary_json(&w, &env));
    }
    print_summary(&w, &env);
    Ok(())
}

/// The summary as the one JSON object of `--json`.
fn summary_json(w: &World, env: &RadioEnv) -> serde_json::Value {
    let start_link = env.link(w.robot.start_m);
    let goal_link = env.link(w.robot.goal_m);
    let straight = (w.robot.goal_m - w.robot.start_m).norm();
    let (nx, ny) = w.map_cells();
    serde_json::json!({
        "world": w.name,
        "file": w.source.display().to_string(),
        "room_m": w.room_m,
        "obstacles": w.obstacles.len(),
        "timeslots": w.mission.timeslots,
        "slot_s": w.mission.slot_s,
        "deadline_s": w.deadline_s(),
        "d_max_m": w.d_max_m(),
        "straight_line_m": straight,
        "irs_elements": w.irs.elements,
        "ap_antennas": w.access_point.antennas,
        "rate_min_bps": w.mission.rate_min_bps,
        "map_cells": [nx, ny],
        "start_class": LosClass::of(start_link.los).name(),
        "goal_class": LosClass::of(goal_link.los).name(),
    })
}

/// The one-screen summary for a person.
fn print_summary(w: &World, env: &RadioEnv) {
    let start_link = env.link(w.robot.start_m);
    let goal_link = env.link(w.robot.goal_m);
    let straight = (w.robot.goal_m - w.robot.start_m).norm();
    let (nx, ny) = w.map_cells();
    let r = &w.robot;
    println!("world {:?} ({}): valid", w.name, w.source.display());
    println!(
        "  room        {} × {} m, {} obstacle(s), radio map {} × {} cells of {} m",
        w.room_m[0],
        w.room_m[1],
        w.obstacles.len(),
        nx,
        ny,
        w.radio_map.resolution_m
    );
    println!(
        "  robot       start ({}, {}) → goal ({}, {}), {:.2} m straight; radius {} m, {} kg, v_max {} m/s",
        r.start_m.x, r.start_m.y, r.goal_m.x, r.goal_m.y, straight, r.radius_m, r.mass_kg, r.v_max_mps
    );
    println!(
        "  energy      P(v) = {}·v² + {}·v + {} W",
        r.energy.c1, r.energy.c2, r.energy.c3
    );
    println!(
        "  mission     K = {} slots of {} s (deadline {} s, D_max {} m), r_min {} Gbit/s",
        w.mission.timeslots,
        w.mission.slot_s,
        w.deadline_s(),
        w.d_max_m(),
        w.mission.rate_min_bps / 1e9
    );
    println!(
        "  AP          ({}, {}) at {} m, N = {} antennas",
        w.access_point.site.position_m.x,
        w.access_point.site.position_m.y,
        w.access_point.site.height_m,
        w.access_point.antennas
    );
    println!(
        "  IRS         ({}, {}) at {} m, M = {} elements",
        w.irs.site.position_m.x, w.irs.site.position_m.y, w.irs.site.height_m, w.irs.elements
    );
    println!(
        "  radio       B = {} MHz, p_t/σ² = {:.1} dB, ρ = {:.1} dB, γ² = {:.1} dB",
        w.radio.bandwidth_hz / 1e6,
        linear_to_db(w.radio.snr_scale()),
        linear_to_db(w.radio.rho),
        linear_to_db(env.gamma2)
    );
    for (label, q, l) in [
        ("start", r.start_m, start_link),
        ("goal", r.goal_m, goal_link),
    ] {
        let snr = env.mean_snr(&l);
        println!(
            "  {label:<11} ({}, {}): {}, d_a {:.2} m, d_i {:.2} m, mean SNR {:.1} dB, {:.3} Gbit/s",
            q.x,
            q.y,
            LosClass::of(l.los).name(),
            l.d_a_m,
            l.d_i_m,
            linear_to_db(snr),
            env.rate_bps(snr) / 1e9
        );
    }
}

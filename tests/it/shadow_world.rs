//! `worlds/shadow.toml` (issue 11 §2): a post's AP shadow crosses the straight start-goal line
//! between two waypoints. The slot instants never see it; the throughput integrated over the
//! physics does, by the time the robot spends in the shadow.

use irsbot::internals::geometry::shadow::shadows_of;
use irsbot::internals::geometry::Vec2;
use irsbot::internals::radio::RadioEnv;
use irsbot::internals::rate_model::Averaging;
use irsbot::internals::sim::{run_episode, EpisodeOptions};
use irsbot::internals::world::World;

#[test]
fn the_integral_sees_the_shadow_the_slot_instants_miss() {
    let w = World::from_file("worlds/shadow.toml").expect("world");
    let k = w.mission.timeslots;
    let (a, b) = (w.robot.start_m, w.robot.goal_m);
    let wps: Vec<Vec2> = (0..=k)
        .map(|i| a + (b - a) * (i as f64 / k as f64))
        .collect();
    let opts = EpisodeOptions {
        averaging: Some(Averaging::Trapezoid),
        ..EpisodeOptions::default()
    };
    let ep = run_episode(&w, &wps, &opts, &mut ()).expect("episode");
    assert_eq!(ep.collision_count(), 0);
    // Every slot instant sees the AP.
    assert!(
        ep.slots.iter().all(|s| s.los_ap),
        "a slot instant is in the shadow"
    );

    // The expected dip, from the geometry alone: the shadow's width on the line (sampled every
    // mm with the exact cone test), crossed at the nominal speed |b − a|/(KΔt), costs
    // (dwell)·(r_LOS − r_NLOS)/(KΔt) of the time average; r_LOS and r_NLOS are the exact-map
    // rates just outside and inside the shadow.
    let env = RadioEnv::new(&w);
    let sh = shadows_of(&w.obstacles, env.ap, w.robot.antenna_height_m);
    assert_eq!(sh.len(), 1);
    let s = &sh[0].1;
    let n = 40_000;
    let inside: Vec<f64> = (0..=n)
        .map(|i| a.x + (b.x - a.x) * i as f64 / n as f64)
        .filter(|&x| s.contains(Vec2::new(x, a.y)))
        .collect();
    let (x0, x1) = (inside[0], *inside.last().unwrap());
    let width = x1 - x0;
    let speed = (b - a).norm() / (k as f64 * w.mission.slot_s);
    let dwell = width / speed;
    let r_los = 0.5
        * (env.mean_map_rate_bps(Vec2::new(x0 - 0.05, a.y))
            + env.mean_map_rate_bps(Vec2::new(x1 + 0.05, a.y)));
    let r_nlos = env.mean_map_rate_bps(Vec2::new(0.5 * (x0 + x1), a.y));
    let expected = dwell * (r_los - r_nlos) / (k as f64 * w.mission.slot_s);
    assert!(expected > 2e7, "{expected}");

    // On the exact map: trapezoid of the slot instants minus the time integral. Besides the
    // dip, the two differ by the trapezoid's error on the smooth rate between waypoints and by
    // the tracker's lag at the start: a quarter of the dip is allowed for both.
    let gap_map = ep.avg_rate_bps_map_waypoints - ep.avg_rate_bps_map;
    assert!(
        (gap_map - expected).abs() <= 0.25 * expected,
        "map: slot instants {} vs integral {}: gap {gap_map}, expected {expected} \
         (shadow {x0:.3}..{x1:.3} m)",
        ep.avg_rate_bps_map_waypoints,
        ep.avg_rate_bps_map
    );
    // The realised throughput loses the same dip (the slot's fading scales both sides alike).
    assert!(
        ep.avg_rate_bps_realised < ep.avg_rate_bps_realised_waypoints - 0.5 * expected,
        "realised: integral {} vs slot instants {}",
        ep.avg_rate_bps_realised,
        ep.avg_rate_bps_realised_waypoints
    );
    assert!(
        (ep.bits_delivered / (k as f64 * w.mission.slot_s) - ep.avg_rate_bps_realised).abs()
            < 1e-6 * ep.avg_rate_bps_realised
    );
}

/// Both SCO runs on the shadow world (the Lagrangian and MR starts; ME misses r_min and runs
/// none) converge under the CLI's chance constraint
/// (P′ = 0.969 for P = 0.95): there the Lagrangian run's first P4, with majorised distances and
/// without iterative refinement, ends in `InsufficientProgress`, and P4 repeats such a solve
/// with refinement instead of reporting a solver failure (which would lose the winning start:
/// 1920.8 J from MR instead of 1878.9 J).
#[test]
fn both_sco_runs_converge_on_the_shadow_world() {
    use irsbot::internals::plan::{
        plan_with_spare, PlanOptions, PlanStatus, Problem, Promise, Spare,
    };
    use irsbot::internals::stats::Confidence;
    let w = World::from_file("worlds/shadow.toml").expect("world");
    let problem = Problem::from_world(&w);
    let pc = 0.969;
    let opts = PlanOptions {
        chance_confidence: Some(Confidence::new(pc).expect("a probability")),
        ..PlanOptions::default()
    };
    let p = plan_with_spare(
        &problem,
        Promise::los_aware_for(&problem),
        &opts,
        &Spare::new(&[]),
    );
    assert_eq!(p.starts.len(), 3);
    for s in &p.starts[1..] {
        assert_eq!(
            s.status,
            Some(PlanStatus::Converged),
            "{:?}: {:?}",
            s.initial,
            s.status
        );
    }
}

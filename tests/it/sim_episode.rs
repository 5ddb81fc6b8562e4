//! Closed-loop episodes on plain waypoints: the DC-motor energy, tracking, collisions and
//! determinism of `sim::run_episode`.

use irsbot::internals::geometry::Vec2;
use irsbot::internals::sim::{run_episode, Contact, Episode, EpisodeOptions, SafetyMode};
use irsbot::internals::world::World;

fn paper() -> World {
    World::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/paper.toml")).expect("paper")
}

/// The paper world with the slots, start and goal of `wps`.
fn paper_for(wps: &[Vec2]) -> World {
    let w = paper();
    let mut file = w.file().clone();
    file.mission.timeslots = (wps.len() - 1) as i64;
    file.robot.start_m = [wps[0].x, wps[0].y];
    let g = wps[wps.len() - 1];
    file.robot.goal_m = [g.x, g.y];
    let text = toml::to_string(&file).expect("serialise");
    World::from_str_named(&text, std::path::Path::new("paper-k.toml")).expect("valid")
}

fn line(a: Vec2, b: Vec2, k: usize) -> Vec<Vec2> {
    (0..=k)
        .map(|i| a + (b - a) * (i as f64 / k as f64))
        .collect()
}

fn run(world: &World, wps: &[Vec2]) -> Episode {
    run_episode(world, wps, &EpisodeOptions::default(), &mut ()).expect("episode")
}

#[test]
fn constant_speed_power_matches_the_energy_model() {
    // y = 15 is clear of every obstacle of the paper world; 2 m/s for 20 slots.
    let wps = line(Vec2::new(5.0, 15.0), Vec2::new(45.0, 15.0), 20);
    let world = paper_for(&wps);
    let ep = run(&world, &wps);
    assert_eq!(ep.collision_count(), 0);
    let e = world.robot.energy;
    let v = 2.0;
    // After the start transient (ω_n = 8 rad/s: e^-8t is 1e-14 by slot 5) the speed is
    // constant and the drive power is the model's, up to the blend into the last segment
    // (the blended reference drives it at d/(Δt − τ) to ramp down to rest on time, and
    // speeds up over [19 − τ, 19 + τ]: slot 18→19 is the last steady one).
    for s in &ep.slots[6..19] {
        let p = s.energy_j / ep.slot_s;
        let rel = (p - e.power_w(v)).abs() / e.power_w(v);
        assert!(rel < 1e-3, "slot {}: {p} W vs {} W", s.k, e.power_w(v));
    }
    // The start from rest to 2 m/s saturates the drive for a moment.
    assert!(ep.max_tracking_error_m < 0.3, "{}", ep.max_tracking_error_m);
    // After the transient the robot is on the reference, which passes through the waypoints
    // where the velocity does not change (a blend cuts a corner by |Δv|·blend_s/8 only where
    // it does: at slot 19, and the final waypoint is reached at rest).
    for s in ep.slots[6..19].iter().chain(&ep.slots[20..]) {
        let d = Vec2::new(s.position[0] - s.waypoint[0], s.position[1] - s.waypoint[1]);
        assert!(d.norm() < 1e-3, "slot {} off by {}", s.k, d.norm());
    }
}

#[test]
fn speeding_up_costs_at_least_the_kinetic_energy() {
    // 1 m/s for 8 slots, then 3 m/s for 8: the realised energy exceeds the plan by at least
    // the extra kinetic energy ½m(v2² − v1²) of the step (plus ½m·v1² of the start).
    let mut wps = line(Vec2::new(5.0, 15.0), Vec2::new(13.0, 15.0), 8);
    wps.extend(
        line(Vec2::new(13.0, 15.0), Vec2::new(37.0, 15.0), 8)
            .into_iter()
            .skip(1),
    );
    let world = paper_for(&wps);
    let ep = run(&world, &wps);
    let m = world.robot.mass_kg;
    let e = world.robot.energy;
    // Window around the step: slots 8..11 (the step happens at t = 8 s).
    let realised: f64 = ep.slots[8..12].iter().map(|s| s.energy_j).sum();
    let planned: f64 = ep.slots[8..12].iter().map(|s| s.energy_planned_j).sum();
    let ke = 0.5 * m * (9.0 - 1.0);
    let extra = realised - planned;
    assert!(extra > ke, "extra {extra} J vs ½mΔv² = {ke} J");
    // The copper loss of the acceleration is bounded by α·(F_max² − F_ss²)·t_acc with
    // F_max the 100 N current limit over at most 1 s.
    let d = ep.drive;
    let bound = ke + d.alpha() * (100.0f64.powi(2)) * 1.0 + 0.05 * e.power_w(3.0);
    assert!(extra < bound, "extra {extra} J above {bound} J");
}

#[test]
fn waiting_slots_cost_only_the_electronics_power() {
    let a = Vec2::new(5.0, 15.0);
    let mut wps = line(a, Vec2::new(9.0, 15.0), 4);
    wps.extend(std::iter::repeat_n(Vec2::new(9.0, 15.0), 6));
    let world = paper_for(&wps);
    let ep = run(&world, &wps);
    assert_eq!(ep.waiting_slots, 6);
    // The last 4 waiting slots: the robot has settled (stiction), the drive draws P0.
    for s in &ep.slots[7..] {
        assert!(s.waiting);
        let p = s.energy_j / ep.slot_s;
        assert!(
            (p - ep.electronics_power_w).abs() < 1e-9 * ep.electronics_power_w + 1e-9,
            "slot {}: {p} W",
            s.k
        );
    }
    assert!(ep.energy_gap_waiting_j() < 0.0);
}

#[test]
fn a_straight_line_through_an_obstacle_collides() {
    // O1 is centred at (25, 19) with semi-axes (3, 2): the robot front reaches x = 22 at
    // t ≈ (22 − 0.25 − 20)/1 = 1.75 s.
    let wps = line(Vec2::new(20.0, 19.0), Vec2::new(30.0, 19.0), 10);
    let world = paper_for(&wps);
    let off = EpisodeOptions {
        safety: SafetyMode::Off,
        ..Default::default()
    };
    let ep = run_episode(&world, &wps, &off, &mut ()).expect("episode");
    assert!(ep.obstacle_collisions >= 1);
    assert_eq!(ep.collisions[0].contact, Contact::Obstacle(0));
    let t0 = ep.first_collision_s.expect("collision");
    assert!((t0 - 1.75).abs() < 0.15, "first contact at {t0}");
    assert!(ep.deepest_penetration_m > 0.0 && ep.deepest_penetration_m < 0.05);
    // The polygon is within 5 mm of the ellipse: the robot stopped at it.
    let c = ep.min_clearance_m.expect("obstacles");
    assert!(c < 0.01 && c > -0.02, "min clearance {c}");
}

#[test]
fn the_safety_layer_stops_a_straight_line_short_of_an_obstacle() {
    // The line of the test above: at 1 m/s the stopping distance is v·t_r + v²/(2a) =
    // 0.3 + 0.25 = 0.55 m (robot.safety defaults), so the layer brakes about 0.55 m before the
    // disc meets O1 and holds the robot there; the tracker's overshoot is far below that.
    let wps = line(Vec2::new(20.0, 19.0), Vec2::new(30.0, 19.0), 10);
    let world = paper_for(&wps);
    let ep = run(&world, &wps);
    assert_eq!(ep.collision_count(), 0, "{:?}", ep.collisions);
    assert!(ep.safety_interventions >= 1);
    let c = ep.min_clearance_m.expect("obstacles");
    assert!(c > 0.0 && c < 0.6, "min clearance {c}");
    // It never gets past: the rest of the slots it is held stopped.
    assert!(ep.stopped_s > 5.0, "stopped {} s", ep.stopped_s);
}

/// The layer's wall band is r + `WALL_CLEARANCE_M` = 0.25 + 0.05 = 0.30 m from a wall
/// (`sim::safety`). A reference that starts inside it (a re-solve starts where the disturbed
/// robot is) may leave the band or run along it, but not go deeper: before this rule the
/// layer held such a robot for the rest of the episode.
#[test]
fn the_safety_layer_lets_a_robot_leave_the_wall_band_but_not_go_deeper() {
    // Away from the wall at about 1 m/s (0.02 m into the band at the start, clear after
    // 2 cm), and along it at the same depth (not deeper): both run undelayed.
    for end in [Vec2::new(5.0, 6.3), Vec2::new(11.0, 0.28)] {
        let wps = line(Vec2::new(5.0, 0.28), end, 6);
        let ep = run(&paper_for(&wps), &wps);
        assert_eq!(ep.collision_count(), 0, "to {end:?}: {:?}", ep.collisions);
        assert_eq!(ep.stopped_s, 0.0, "to {end:?}");
        assert!(
            ep.final_error_m < 0.05,
            "to {end:?}: final error {} m",
            ep.final_error_m
        );
    }
    // Toward the wall, from 0.29 m to 0.26 m: every point ahead is deeper, so the layer holds
    // the robot where it starts, and it never touches the wall.
    let deeper = line(Vec2::new(5.0, 0.29), Vec2::new(11.0, 0.26), 6);
    let ep = run(&paper_for(&deeper), &deeper);
    assert_eq!(ep.wall_collisions, 0, "{:?}", ep.collisions);
    // It is held at the start (the reference there is at rest, so `stopped_s`, which counts
    // a stopped reference that should move, stays 0): the whole episode is delay.
    assert!(ep.safety_interventions >= 1);
    assert!(
        ep.reference_delay_s > 5.9,
        "delay {} s",
        ep.reference_delay_s
    );
    assert!(ep.final_error_m > 5.9, "final error {} m", ep.final_error_m);
}

/// The exception is per wall: a reference that starts 2 cm into the left wall's band may not
/// go 2 cm into the bottom wall's band (it starts clear of that one). So a robot driving down
/// along the left wall toward the bottom one stops where the same drive 3 cm further right
/// (clear of every band) stops: the bottom band's rule alone decides both.
#[test]
fn the_wall_band_exception_is_per_wall() {
    let stop_at = |x: f64| {
        let wps = line(Vec2::new(x, 3.0), Vec2::new(x, 0.27), 3);
        let ep = run(&paper_for(&wps), &wps);
        assert_eq!(ep.collision_count(), 0, "x = {x}: {:?}", ep.collisions);
        assert!(ep.safety_interventions >= 1, "x = {x}");
        // Straight down: the distance to the goal is the height above y = 0.27.
        ep.final_error_m
    };
    let (inside, clear) = (stop_at(0.28), stop_at(0.31));
    // It stops above the bottom band (y = 0.30), the same height from either start; a rule
    // taken over all walls together let the first one stop 2 cm lower.
    assert!(clear > 0.03, "stopped {clear} m above the goal");
    assert!(
        (inside - clear).abs() < 1e-3,
        "from inside the left band {inside} m, clear {clear} m"
    );
}

#[test]
fn same_seed_same_episode_bit_for_bit() {
    let wps = line(Vec2::new(20.0, 14.0), Vec2::new(30.0, 16.0), 10);
    let world = paper_for(&wps);
    let opts = EpisodeOptions {
        seed: 7,
        ..Default::default()
    };
    let a = run_episode(&world, &wps, &opts, &mut ()).expect("a");
    let b = run_episode(&world, &wps, &opts, &mut ()).expect("b");
    assert_eq!(a.energy_realised_j.to_bits(), b.energy_realised_j.to_bits());
    for (x, y) in a.slots.iter().zip(&b.slots) {
        assert_eq!(x.rate_bps.to_bits(), y.rate_bps.to_bits());
        assert_eq!(x.position[0].to_bits(), y.position[0].to_bits());
    }
    let c = run_episode(
        &world,
        &wps,
        &EpisodeOptions {
            seed: 8,
            ..Default::default()
        },
        &mut (),
    )
    .expect("c");
    assert_ne!(a.avg_rate_bps_realised, c.avg_rate_bps_realised);
    assert_eq!(a.energy_realised_j.to_bits(), c.energy_realised_j.to_bits());
}

/// `robot.drive.regen_efficiency` η credits η of the braking energy: the realised energy is
/// affine in η, E(η) = E(0) + η·R with R = ∫min(V·i, 0) dt ≤ 0 the braking energy (the motion
/// does not depend on η), and `energy_regenerated_j` is η·R.
#[test]
fn regenerative_braking_is_credited_at_its_efficiency() {
    // Fast, then slow, then fast: the drive brakes in between.
    let a = Vec2::new(10.0, 5.0);
    let mut wps = line(a, Vec2::new(16.0, 5.0), 2);
    wps.extend(
        line(Vec2::new(16.0, 5.0), Vec2::new(16.5, 5.0), 2)
            .into_iter()
            .skip(1),
    );
    wps.extend(
        line(Vec2::new(16.5, 5.0), Vec2::new(22.5, 5.0), 2)
            .into_iter()
            .skip(1),
    );
    let base = paper_for(&wps);
    let with = |eta: f64| {
        let mut f = base.file().clone();
        f.robot.drive.regen_efficiency = eta;
        let text = toml::to_string(&f).expect("serialise");
        let w = World::from_str_named(&text, std::path::Path::new("regen.toml")).expect("valid");
        run(&w, &wps)
    };
    let (e0, e5, e1) = (with(0.0), with(0.5), with(1.0));
    assert_eq!(e0.energy_regenerated_j, 0.0);
    let r = e1.energy_regenerated_j;
    assert!(r < -0.1, "the drive never braked: {r} J");
    let tol = 1e-9 * e0.energy_realised_j;
    assert!((e1.energy_realised_j - (e0.energy_realised_j + r)).abs() <= tol);
    assert!((e5.energy_realised_j - (e0.energy_realised_j + 0.5 * r)).abs() <= tol);
    assert!((e5.energy_regenerated_j - 0.5 * r).abs() <= tol);
}

/// `radio.coherence_s`: given as the slot length it is the default, bit for bit; shorter, the
/// fading block in force is ⌊t/coherence_s⌋ (a new ChaCha8 stream per block), so the slot
/// instants see other draws while the motion is the same.
#[test]
fn coherence_time_sets_the_fading_blocks() {
    #[derive(Default)]
    struct Blocks(Vec<(f64, usize, usize)>);
    impl irsbot::internals::sim::EpisodeObserver for Blocks {
        fn telemetry(&mut self, t: &irsbot::internals::sim::Telemetry) {
            self.0.push((t.t_s, t.slot, t.fading_block));
        }
    }
    let wps = line(Vec2::new(5.0, 15.0), Vec2::new(25.0, 15.0), 10);
    let base = paper_for(&wps);
    let with = |c: f64| {
        let mut f = base.file().clone();
        f.radio.coherence_s = Some(c);
        let text = toml::to_string(&f).expect("serialise");
        World::from_str_named(&text, std::path::Path::new("coh.toml")).expect("valid")
    };
    let same = with(base.mission.slot_s);
    let a = run(&base, &wps);
    let b = run(&same, &wps);
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
    let quarter = with(0.25 * base.mission.slot_s);
    let mut obs = Blocks::default();
    let q = run_episode(&quarter, &wps, &EpisodeOptions::default(), &mut obs).expect("episode");
    for &(t, slot, block) in &obs.0 {
        let want = (t / (0.25 * base.mission.slot_s) + 1e-9).floor() as usize;
        assert_eq!(block, want, "t = {t}");
        assert_eq!(
            slot,
            ((t / base.mission.slot_s + 1e-9).floor() as usize).min(10)
        );
    }
    // Same motion and energy; at t = k·Δt block 4k is in force, which is stream 4k, not k.
    assert_eq!(q.energy_realised_j.to_bits(), a.energy_realised_j.to_bits());
    assert!(q.slots[1..]
        .iter()
        .zip(&a.slots[1..])
        .all(|(x, y)| x.rate_bps != y.rate_bps));
    assert_eq!(q.slots[0].rate_bps.to_bits(), a.slots[0].rate_bps.to_bits());
}

//! Receding-horizon replanning (issue 11 §4) and the planned acceleration energy (§3), on the
//! real pipeline.

use irsbot::internals::plan::PlanOptions;
use irsbot::internals::qos::QosOptions;
use irsbot::internals::world::{Overrides, World};
use irsbot::pipeline::{self, EpisodeConfig, PlanStage, RadioStage, ReplanMode};

fn paper(m: i64, r: f64) -> World {
    World::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/paper.toml"))
        .expect("paper")
        .with_overrides(&Overrides {
            irs_elements: Some(m),
            rate_min_gbps: Some(r),
            ..Default::default()
        })
        .expect("valid")
}

fn episode(w: &World, opts: &PlanOptions, mode: ReplanMode, seed: u64) -> pipeline::EpisodeReport {
    let radio = RadioStage::build_for(w, opts.rate_model, false);
    let plan = PlanStage::build(w, &radio, opts, &QosOptions::default());
    pipeline::simulate(
        w,
        &radio,
        &plan,
        &EpisodeConfig {
            seed: Some(seed),
            replan: irsbot::pipeline::ReplanPolicy::mode(mode),
            ..Default::default()
        },
    )
    .expect("episode")
}

/// `--replan slot` re-solves at every boundary 1 ≤ k < K from the true state, with the bit
/// budget left: r_k = (K·Δt·r_min − B_k)/((K − k)·Δt), B_k the bits delivered before t_k.
#[test]
fn slot_replanning_keeps_the_bit_budget_and_reaches_the_goal() {
    let w = paper(64, 1.5);
    let rep = episode(&w, &PlanOptions::default(), ReplanMode::Slot, 3);
    let ep = rep.episode.expect("simulated");
    let (k_all, dt, r) = (
        w.mission.timeslots,
        w.mission.slot_s,
        w.mission.rate_min_bps,
    );
    assert!(
        ep.replans.len() >= k_all - 2,
        "{} replans",
        ep.replans.len()
    );
    let mut last_bits = 0.0;
    for (i, rec) in ep.replans.iter().enumerate() {
        assert!(rec.k >= 1 && rec.k < k_all);
        assert!(i == 0 || rec.k > ep.replans[i - 1].k);
        assert!((rec.t_s - rec.k as f64 * dt).abs() < 1e-9);
        let want = (k_all as f64 * dt * r - rec.bits_delivered) / ((k_all - rec.k) as f64 * dt);
        assert!((rec.rate_min_remaining_bps - want).abs() <= 1e-9 * want.abs().max(1.0));
        assert!(rec.bits_delivered >= last_bits);
        last_bits = rec.bits_delivered;
        // The slot sample at k is where the robot was when it replanned.
        let s = &ep.slots[rec.k];
        assert_eq!(rec.position, s.position);
    }
    assert!(ep.bits_delivered >= last_bits);
    assert_eq!(ep.collision_count(), 0);
    assert!(
        ep.final_error_m < 0.05,
        "{} m from the goal",
        ep.final_error_m
    );
    assert_eq!(rep.summary.replanning.replans, Some(ep.replans.len()));
    assert_eq!(rep.summary.setup.replan, ReplanMode::Slot);
}

/// `--replan shortfall` never replans a plan that keeps its budget: with r_min far below what
/// ME delivers, the episode is the open-loop one, bit for bit.
#[test]
fn shortfall_without_a_shortfall_is_open_loop() {
    let w = paper(64, 0.5);
    let open = episode(&w, &PlanOptions::default(), ReplanMode::Off, 1);
    let short = episode(&w, &PlanOptions::default(), ReplanMode::Shortfall, 1);
    let (a, b) = (open.episode.unwrap(), short.episode.unwrap());
    assert!(b.replans.is_empty());
    assert_eq!(a.energy_realised_j.to_bits(), b.energy_realised_j.to_bits());
    assert_eq!(a.bits_delivered.to_bits(), b.bits_delivered.to_bits());
}

/// Same seed, same replans and results (the wall-clock `solve_ms` aside).
#[test]
fn replanning_is_deterministic() {
    let w = paper(64, 1.5);
    let run = || {
        let r = episode(&w, &PlanOptions::default(), ReplanMode::Shortfall, 5);
        let e = r.episode.unwrap();
        (
            e.energy_realised_j.to_bits(),
            e.bits_delivered.to_bits(),
            e.replans
                .iter()
                .map(|x| (x.k, x.energy_planned_j.to_bits(), x.message.clone()))
                .collect::<Vec<_>>(),
        )
    };
    assert_eq!(run(), run());
}

/// `--energy-model drive` plans the copper loss of the reference's velocity changes
/// (plan::accel): the planned energy predicts the realised one within ±3% (issue 11 §3), on
/// both paper worlds, where eq. en_mot alone under-predicts it by more than 5%.
#[test]
fn drive_energy_model_predicts_the_realised_energy() {
    for (file, m, r) in [("paper.toml", 64, 1.5), ("paper-calibrated.toml", 64, 2.3)] {
        let w = World::from_file(format!("{}/worlds/{file}", env!("CARGO_MANIFEST_DIR")))
            .unwrap()
            .with_overrides(&Overrides {
                irs_elements: Some(m),
                rate_min_gbps: Some(r),
                ..Default::default()
            })
            .unwrap();
        let drive = episode(&w, &PlanOptions::default(), ReplanMode::Off, 0);
        let ep = drive.episode.unwrap();
        let gap = ep.energy_gap_j() / ep.energy_planned_j;
        assert!(gap.abs() < 0.03, "{file}: gap {:+.2}%", 100.0 * gap);
        assert!(ep.energy_planned_acceleration_j > 0.0);
        let en_mot = ep.energy_planned_j - ep.energy_planned_acceleration_j;
        assert!(
            ep.energy_realised_j > 1.05 * en_mot,
            "{file}: en_mot {en_mot} J already predicts {} J",
            ep.energy_realised_j
        );
        // The breakdown adds up: realised − en_mot, by cause.
        let b = ep.energy_breakdown;
        let total = ep.energy_realised_j - en_mot;
        assert!((b.total_j() - total).abs() < 1e-6 * ep.energy_realised_j);
    }
}

/// A bad `--replan-confidence` is an input error naming the flag (exit 2), and writes no
/// recording.
#[test]
fn a_bad_replan_confidence_is_an_input_error() {
    let out = std::env::temp_dir().join(format!("irsbot-rc-{}.mcap", std::process::id()));
    for args in [
        &["--replan", "slot", "--replan-confidence", "1.5"][..],
        &["--replan-confidence", "0.9"][..],
        &[
            "--replan",
            "shortfall",
            "--replan-confidence",
            "0.9",
            "--rate-model",
            "paper",
        ][..],
    ] {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_irsbot"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["run", "worlds/paper.toml", "--out"])
            .arg(&out)
            .args(args)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("--replan-confidence"));
        assert!(!out.exists());
    }
}

/// The paper world (M = 64, r_min = 1.5) planned with the defaults and run with seed 2 and
/// `--replan shortfall`, recorded to `path`: an episode that replans.
fn recorded_shortfall_episode(path: &std::path::Path) -> pipeline::EpisodeReport {
    let w = paper(64, 1.5);
    let opts = PlanOptions::default();
    let radio = RadioStage::build_for(&w, opts.rate_model, true);
    let plan = PlanStage::build(&w, &radio, &opts, &QosOptions::default());
    pipeline::simulate(
        &w,
        &radio,
        &plan,
        &EpisodeConfig {
            seed: Some(2),
            recording: Some(path.to_path_buf()),
            replan: irsbot::pipeline::ReplanPolicy::mode(ReplanMode::Shortfall),
            ..Default::default()
        },
    )
    .expect("episode")
}

/// A replanning episode's recording: every replan is an `/events` message and a new `/plan`
/// at its slot time, in log-time order.
#[test]
fn replans_are_recorded_on_events_and_plan() {
    let path = std::env::temp_dir().join(format!("irsbot-replan-{}.mcap", std::process::id()));
    let rep = recorded_shortfall_episode(&path);
    let replans = rep.episode.as_ref().unwrap().replans.clone();
    assert!(
        !replans.is_empty(),
        "seed 2 should fall short at least once"
    );
    let bytes = std::fs::read(&path).unwrap();
    let (mut plans, mut events, mut last) = (Vec::new(), 0usize, 0u64);
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert!(m.log_time >= last);
        last = m.log_time;
        match m.channel.topic.as_str() {
            "/plan" => plans.push(m.log_time),
            "/events" => {
                let text = String::from_utf8_lossy(&m.data);
                if text.contains("replan at slot") {
                    events += 1;
                }
            }
            _ => {}
        }
    }
    assert_eq!(events, replans.len());
    // The initial plan at t = 0, then one per replan at its slot time.
    assert_eq!(plans.len(), 1 + replans.len());
    for (t, r) in plans[1..].iter().zip(&replans) {
        assert_eq!(*t, irsbot::internals::record::time_ns(r.t_s));
    }
    let _ = std::fs::remove_file(&path);
}

/// Regression (found while measuring): a replan's fallback must search the Lagrangian walks
/// even when MR misses the budget left, because MR maximises the node rates, not the promise
/// along the blended path. Skipping it made 6 of the 29 re-solves of this episode "short",
/// tracking MR's path (2387.5 J planned as executed instead of 1877.2 J).
#[test]
fn a_replan_fallback_searches_the_lagrangian_walks_when_mr_misses() {
    let w = World::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/worlds/paper-calibrated.toml"
    ))
    .unwrap()
    .with_overrides(&Overrides {
        irs_elements: Some(64),
        rate_min_gbps: Some(2.3),
        ..Default::default()
    })
    .unwrap();
    let opts = PlanOptions::default();
    let radio = RadioStage::build_for(&w, opts.rate_model, false);
    let q = QosOptions {
        confidence: Some(irsbot::internals::stats::Confidence::new(0.95).unwrap()),
        ..QosOptions::default()
    };
    let plan = PlanStage::build(&w, &radio, &opts, &q);
    let rep = pipeline::simulate(
        &w,
        &radio,
        &plan,
        &EpisodeConfig {
            seed: Some(3),
            replan: irsbot::pipeline::ReplanPolicy::mode(ReplanMode::Slot),
            ..Default::default()
        },
    )
    .unwrap();
    let s = rep.summary;
    assert_eq!(s.replanning.replans_short, Some(0), "{s:?}");
    assert!(s.energy_planned_executed_j.unwrap() < 1900.0);
}

/// The paper world with `sim.blend_s` set (in the file, as a user writes it).
fn paper_with_blend(blend_s: f64) -> World {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/paper.toml");
    let mut t: toml::Table = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let sim = t
        .entry("sim")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    sim.as_table_mut()
        .unwrap()
        .insert("blend_s".into(), toml::Value::Float(blend_s));
    let text = toml::to_string(&t).unwrap();
    World::from_str_named(&text, std::path::Path::new("paper-blend.toml")).unwrap()
}

/// The largest velocity change at a slot boundary of the constant-speed segments through
/// `wps` (from rest at the start, to rest at the goal; m/s).
fn largest_velocity_change_mps(wps: &[irsbot::internals::geometry::Vec2], dt: f64) -> f64 {
    let v: Vec<_> = wps.windows(2).map(|s| (s[1] - s[0]) / dt).collect();
    let mut dv = v[0].norm().max(v[v.len() - 1].norm());
    for w in v.windows(2) {
        dv = dv.max((w[1] - w[0]).norm());
    }
    dv
}

/// The reference before issue 11 stays behind `sim.blend_s = 0`: the paper's planner on the
/// paper world, tracked along the straight segments at constant speed. Checked against what
/// the maths says of that episode, not against numbers it once printed:
/// - planned energy = Σ_k Δt·(c1·v_k² + c2·v_k + c3), v_k = |q_{k+1} − q_k|/Δt, with no
///   acceleration term (the paper's energy model);
/// - realised energy = planned + the five parts of the energy breakdown (its contract);
/// - realised throughput = bits delivered / (K·Δt);
/// - the linear reference passes q_k at t = kΔt, so the robot's distance to q_k at the slot
///   times is a tracking error (≤ the largest one); the blended reference (the negative control,
///   blend_s = Δt/2) cuts the corners instead, by at most |Δv|·blend_s/8 at a corner;
/// - the fading realisation averages out: the realised throughput is the exact mean map's
///   along the realised path within 4σ, σ ≤ 300 Mbit/s per coherence block (the `qos` module
///   doc: σ_r is at most a few hundred Mbit/s) over at least K independent blocks.
#[test]
fn the_linear_reference_gives_the_paper_episode_the_maths_predicts() {
    let run_with = |w: &World| {
        let opts = pipeline::Options {
            plan: PlanOptions::paper(),
            ..Default::default()
        };
        let run = pipeline::run(w, &opts).expect("pipeline");
        assert!(run.plan.plan().feasible());
        let wps = run.plan.plan().waypoints.clone();
        (run.report.episode.expect("simulated"), wps)
    };
    let w = paper_with_blend(0.0);
    assert_eq!(w.sim.blend_s, 0.0);
    let (ep, wps) = run_with(&w);
    let (k_all, dt) = (w.mission.timeslots, w.mission.slot_s);
    let e = w.robot.energy;
    assert_eq!(wps.len(), k_all + 1);

    let en_mot: f64 = wps
        .windows(2)
        .map(|s| {
            let v = (s[1] - s[0]).norm() / dt;
            dt * (e.c1 * v * v + e.c2 * v + e.c3)
        })
        .sum();
    assert_eq!(ep.energy_planned_acceleration_j, 0.0);
    assert!(
        (ep.energy_planned_j - en_mot).abs() <= 1e-9 * en_mot,
        "planned {} J, eq. en_mot {en_mot} J",
        ep.energy_planned_j
    );
    let slots: f64 = ep.slots.iter().map(|s| s.energy_planned_j).sum();
    assert!((slots - ep.energy_planned_j).abs() <= 1e-9 * en_mot);

    let by_parts = ep.energy_planned_j + ep.energy_breakdown.total_j();
    assert!(
        (ep.energy_realised_j - by_parts).abs() <= 1e-9 * ep.energy_realised_j,
        "realised {} J, planned + breakdown {by_parts} J",
        ep.energy_realised_j
    );
    // The drive spends at least its electronics' P0 over the episode.
    assert!(ep.energy_realised_j >= ep.electronics_power_w * k_all as f64 * dt);

    let horizon = k_all as f64 * dt;
    assert!(
        (ep.avg_rate_bps_realised * horizon - ep.bits_delivered).abs() <= 1e-12 * ep.bits_delivered
    );
    let fading = 4.0 * 300e6 / (k_all as f64).sqrt();
    assert!(
        (ep.avg_rate_bps_realised - ep.avg_rate_bps_map).abs() <= fading,
        "realised {} vs map {} bit/s",
        ep.avg_rate_bps_realised,
        ep.avg_rate_bps_map
    );

    assert!(
        ep.max_waypoint_error_m <= ep.max_tracking_error_m + 1e-12,
        "linear: {} m from a waypoint at a slot time, tracking error at most {} m",
        ep.max_waypoint_error_m,
        ep.max_tracking_error_m
    );
    assert_eq!(ep.collision_count(), 0);

    // Negative control: the default blend misses the waypoints by its corner cut.
    let wb = paper_with_blend(0.5 * dt);
    let (eb, wpb) = run_with(&wb);
    let cut = largest_velocity_change_mps(&wpb, dt) * wb.sim.blend_s / 8.0;
    assert!(
        eb.max_waypoint_error_m > eb.max_tracking_error_m
            && eb.max_waypoint_error_m <= cut + eb.max_tracking_error_m + 1e-9,
        "blended: {} m from a waypoint, corner cut ≤ {cut} m, tracking error ≤ {} m",
        eb.max_waypoint_error_m,
        eb.max_tracking_error_m
    );
}

/// The telemetry's planned energy (what Foxglove plots against the realised one) carries the
/// acceleration term too: at t = K·Δt it is the episode's planned energy, and the slot samples'
/// planned energies add up to it; with replans as well.
#[test]
fn telemetry_and_slots_plan_the_same_energy_as_the_summary() {
    #[derive(Default)]
    struct Last(Option<irsbot::internals::sim::Telemetry>);
    impl<R> irsbot::internals::sim::EpisodeObserver<R> for Last {
        fn telemetry(&mut self, t: &irsbot::internals::sim::Telemetry) {
            self.0 = Some(*t);
        }
    }
    let w = paper(64, 1.5);
    let opts = PlanOptions::default();
    let radio = RadioStage::build_for(&w, opts.rate_model, false);
    let plan = PlanStage::build(&w, &radio, &opts, &QosOptions::default());
    for mode in [ReplanMode::Off, ReplanMode::Slot] {
        let eo = irsbot::internals::sim::EpisodeOptions {
            averaging: Some(plan.promise.average),
            ramp_cost: plan
                .problem
                .acceleration
                .map(irsbot::pipeline::PlannedAcceleration::shared),
            ..Default::default()
        };
        let mut last = Last::default();
        let mut receding = plan.receding(irsbot::pipeline::ReplanPolicy::mode(mode));
        let ep = irsbot::internals::sim::run_episode_replanning(
            &w,
            &plan.plan().waypoints,
            &eo,
            &mut last,
            &mut receding,
        )
        .unwrap();
        let tel = last.0.unwrap();
        let tol = 1e-9 * ep.energy_planned_j;
        assert!(ep.energy_planned_acceleration_j > 50.0);
        assert!(
            (tel.energy_planned_j - ep.energy_planned_j).abs() < tol,
            "{mode:?}"
        );
        let slots: f64 = ep.slots.iter().map(|s| s.energy_planned_j).sum();
        assert!((slots - ep.energy_planned_j).abs() < tol, "{mode:?}");
    }
}

/// Regression (found in review): the summary attached to a recording drops the wall-clock keys
/// (those ending in `_ms`); the replan timings were named `replan_ms_max`/`_mean` and slipped
/// through, so two recordings of the same replanning episode differed. Same episode, same
/// bytes.
#[test]
fn a_replanning_recording_is_byte_identical() {
    let record = |name: &str| {
        let path = std::env::temp_dir().join(format!("irsbot-{name}-{}.mcap", std::process::id()));
        let rep = recorded_shortfall_episode(&path);
        assert!(rep.summary.replanning.replans.unwrap() > 0);
        let bytes = std::fs::read(&path).unwrap();
        let _ = std::fs::remove_file(&path);
        bytes
    };
    assert!(record("rp-a") == record("rp-b"));
}

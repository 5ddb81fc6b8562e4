//! Criterion benchmarks of the planner (issue 3 §5): one P4 solve, the time-expanded graph,
//! and the whole plan on the paper world for K = 30, 100 and 300 (slot_s scaled so the
//! deadline K·Δt is the same; `paper.toml` at 1.5 Gbit/s starts from MR), and the whole plan on
//! `paper-calibrated.toml` (starts from ME). The radio map and the fit are built once outside the timings
//! (their own cost is the `map_and_fit` benchmark).
use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use irsbot::internals::fit::fit_map;
use irsbot::internals::plan::Problem;
use irsbot::internals::plan::{graph::TimeGraph, plan, sco::solve_p4, ObstacleMode, PlanOptions};
use irsbot::internals::radiomap::build_exact;
use irsbot::internals::rate_model::SnrModel;
use irsbot::internals::world::World;

fn load(name: &str) -> World {
    World::from_file(Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("worlds/{name}.toml")))
        .expect("world")
}

fn with_k(w: &World, k: i64) -> World {
    let mut f = w.file().clone();
    let deadline = f.mission.timeslots as f64 * f.mission.slot_s;
    f.mission.timeslots = k;
    f.mission.slot_s = deadline / k as f64;
    // The grid no coarser than D_max (0.3 m at K = 300), as these benches were first measured
    // (the validator no longer asks for it: the graph coarsens in time).
    f.planner.graph_resolution_m = f
        .planner
        .graph_resolution_m
        .min(f.robot.v_max_mps * f.mission.slot_s);
    World::from_parts(f, String::new(), w.source.clone()).expect("scaled world")
}

fn model(w: &World) -> SnrModel {
    fit_map(w, &build_exact(w), w.radio_map.fit_domain).model
}

fn benches(c: &mut Criterion) {
    let w = load("paper");
    // The planning problems are built outside the timed loops (the planner's input).
    let pw = Problem::from_world(&w);
    let m = model(&w);
    let mut g = c.benchmark_group("plan");
    g.sample_size(20);
    g.bench_function("map_and_fit", |b| {
        b.iter(|| black_box(model(black_box(&w))))
    });
    g.sample_size(50);
    g.bench_function("graph_build_all_edges_k30", |b| {
        b.iter(|| {
            let mut tg = TimeGraph::build(black_box(&pw)).expect("graph");
            tg.build_all_edges();
            black_box(tg.edge_count())
        })
    });
    g.bench_function("graph_build_and_me_k30", |b| {
        b.iter(|| {
            let mut tg = TimeGraph::build(black_box(&pw)).expect("graph");
            black_box(tg.min_energy(&pw))
        })
    });
    let mut tg = TimeGraph::build(&pw).expect("graph");
    let me = tg.min_energy(&pw).expect("ME path");
    g.bench_function("p4_solve_k30", |b| {
        b.iter(|| {
            black_box(solve_p4(
                &pw,
                m,
                black_box(&me),
                ObstacleMode::Segments,
                w.planner.trust_region_m,
            ))
        })
    });
    for k in [30, 100, 300] {
        let wk = with_k(&w, k);
        let pwk = Problem::from_world(&wk);
        if k == 300 {
            g.sample_size(10);
        }
        g.bench_function(format!("plan_k{k}"), |b| {
            b.iter(|| black_box(plan(black_box(&pwk), m, &PlanOptions::paper())))
        });
    }
    // The calibrated world as written (M = 64, r_min = 2 Gbit/s): ME is accepted.
    let wc = load("paper-calibrated");
    let pwc = Problem::from_world(&wc);
    let mc = model(&wc);
    g.sample_size(50);
    g.bench_function("plan_k30_calibrated_me", |b| {
        b.iter(|| black_box(plan(black_box(&pwc), mc, &PlanOptions::paper())))
    });
    g.finish();
}

/// Issue 10 §6: the whole `irsbot plan worlds/paper-calibrated.toml --irs-elements 64
/// --rmin-gbps 2.5` with the default LOS-aware model (problem set-up included: it needs no
/// map and no fit), with `--qos-confidence 0.95`, and the paper's fit and the exact map it
/// needs.
fn issue10(c: &mut Criterion) {
    use irsbot::internals::plan::Promise;
    use irsbot::internals::qos::{plan_with_qos, QosOptions};
    let w = load("paper-calibrated")
        .with_overrides(&irsbot::internals::world::Overrides {
            irs_elements: Some(64),
            rate_min_gbps: Some(2.5),
            seed: None,
        })
        .expect("world");
    let mut g = c.benchmark_group("plan_issue10");
    g.sample_size(20);
    g.bench_function("los_aware_calibrated_m64_r2.5", |b| {
        b.iter(|| {
            let p = Problem::from_world(black_box(&w));
            let promise = Promise::los_aware_for(&p);
            black_box(plan(&p, promise, &PlanOptions::default()))
        })
    });
    g.sample_size(10);
    // At 2.5 Gbit/s the chance-constrained problem is infeasible from the graph's starts on
    // the blended reference (docs/planner.md §5): timed as it is, and at 2.4 Gbit/s where
    // a plan exists.
    let w24 = w
        .with_overrides(&irsbot::internals::world::Overrides {
            rate_min_gbps: Some(2.4),
            ..Default::default()
        })
        .expect("world");
    g.bench_function("los_aware_confidence_0.95_calibrated_m64_r2.4", |b| {
        let q = QosOptions {
            confidence: Some(irsbot::internals::stats::Confidence::new(0.95).unwrap()),
            ..QosOptions::default()
        };
        b.iter(|| {
            let p = Problem::from_world(black_box(&w24));
            let promise = Promise::los_aware_for(&p);
            black_box(plan_with_qos(&p, promise, &PlanOptions::default(), &q))
        })
    });
    g.bench_function("los_aware_confidence_0.95_calibrated_m64_r2.5", |b| {
        let q = QosOptions {
            confidence: Some(irsbot::internals::stats::Confidence::new(0.95).unwrap()),
            ..QosOptions::default()
        };
        b.iter(|| {
            let p = Problem::from_world(black_box(&w));
            let promise = Promise::los_aware_for(&p);
            black_box(plan_with_qos(&p, promise, &PlanOptions::default(), &q))
        })
    });
    let map = build_exact(&w);
    g.sample_size(20);
    g.bench_function("exact_map_calibrated_m64", |b| {
        b.iter(|| black_box(build_exact(black_box(&w))))
    });
    g.bench_function("paper_fit_calibrated_m64", |b| {
        b.iter(|| black_box(fit_map(black_box(&w), &map, w.radio_map.fit_domain)))
    });
    g.finish();
}

/// Issue 11 §4: one receding-horizon replan at the middle slot boundary (k = 15 of 30) of the
/// paper world (M = 64, r_min = 1.5), with the robot on its reference at t_15 (the blended
/// reference's position and velocity) and exactly on budget (the bits the plan's own promise,
/// or chance value, expects by then): the warm-started SCO on the 15 slots left, plain and with the chance
/// constraint of `--qos-confidence 0.95`.
fn issue11(c: &mut Criterion) {
    use irsbot::internals::qos::QosOptions;
    let w = load("paper")
        .with_overrides(&irsbot::internals::world::Overrides {
            irs_elements: Some(64),
            rate_min_gbps: Some(1.5),
            seed: None,
        })
        .expect("world");
    let mut g = c.benchmark_group("replan_issue11");
    g.sample_size(30);
    for (name, conf) in [
        ("paper_m64_r1.5_k15", None),
        ("paper_m64_r1.5_k15_confidence_0.95", Some(0.95)),
    ] {
        let qos = QosOptions {
            confidence: conf.map(|p| irsbot::internals::stats::Confidence::new(p).unwrap()),
            ..QosOptions::default()
        };
        bench_resolve(&mut g, name, &w, &qos, 15);
    }
    g.finish();
}

/// Benchmarks `--replan slot`'s re-solve of `w` at slot `k` (half-way for issue 11 and 21):
/// the robot on its reference at t_k (the blended reference's position and velocity) and
/// exactly on budget (the bits the plan's own promise, or chance value, expects by then); the
/// warm-started SCO on the slots left.
fn bench_resolve(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    w: &World,
    qos: &irsbot::internals::qos::QosOptions,
    k: usize,
) {
    use irsbot::internals::sim::{Replanner, SlotState};
    use irsbot::pipeline::{PlanStage, RadioStage, ReplanMode, ReplanPolicy};
    let opts = PlanOptions::default();
    let radio = RadioStage::build_for(w, opts.rate_model, false);
    let stage = PlanStage::build(w, &radio, &opts, qos);
    let wps = stage.plan().waypoints.clone();
    let dt = w.mission.slot_s;
    let (position, velocity) = irsbot::internals::trajectory::Reference::blended(
        &wps,
        0,
        irsbot::internals::geometry::Vec2::zeros(),
        dt,
        w.sim.blend_s,
    )
    .at(k as f64 * dt);
    let left = (w.mission.timeslots - k) as f64 * dt;
    let sub = stage
        .problem
        .remaining(position, velocity, w.mission.timeslots - k, 0.0);
    let mut tail = wps[k..].to_vec();
    tail[0] = position;
    let promise = stage.promise.with_start_velocity(velocity);
    // On budget by the plan's own test: the promise, or with the chance constraint its
    // chance value E A − z·σ_A.
    let promised = match &stage.qos_plan.verification {
        Some(v) => {
            let ch = irsbot::internals::plan::chance::Chance::for_problem(&sub, v.planned_for);
            irsbot::internals::plan::sco::chance_rate_bps(&sub, &promise, &ch, &tail)
        }
        None => irsbot::internals::plan::PathAverage::promised(&sub, &promise).bps(&tail),
    };
    let budget = w.mission.rate_min_bps * w.mission.timeslots as f64 * dt;
    let state = SlotState {
        k,
        t_s: k as f64 * dt,
        position,
        deviation_m: 0.0,
        velocity,
        bits_delivered: budget - promised * left,
        waypoints: &wps,
    };
    // A fresh replanner for every re-solve: it carries the raise of the last one it made, so
    // reusing one would bench a later re-solve than the first of an episode.
    let receding = stage.receding(ReplanPolicy::mode(ReplanMode::Slot));
    g.bench_function(name, |b| {
        b.iter_batched(
            || receding.clone(),
            |mut r| black_box(r.replan(black_box(&state))),
            criterion::BatchSize::SmallInput,
        )
    });
}

/// Issue 21: `--replan slot`'s re-solve of the 150 slots left half-way ([`bench_resolve`])
/// on the paper world over its 30 s in K = 300 slots of 0.1 s (graph 0.25 m), with the
/// README's default options (`--qos-confidence 0.95`). The whole plan is `issue21`'s
/// `plan_k300`.
fn issue21_resolve(c: &mut Criterion) {
    use irsbot::internals::qos::QosOptions;
    let w = {
        let mut f = with_k(&load("paper"), 300).file().clone();
        f.planner.graph_resolution_m = 0.25;
        World::from_parts(f, String::new(), load("paper").source.clone()).expect("K = 300 world")
    };
    let mut g = c.benchmark_group("long_horizon_issue21");
    g.sample_size(10);
    // The CLI's default `--qos-confidence 0.95`.
    let qos = QosOptions {
        confidence: Some(irsbot::internals::stats::Confidence::new(0.95).unwrap()),
        ..QosOptions::default()
    };
    bench_resolve(&mut g, "resolve_k300", &w, &qos, 150);
    g.finish();
}

/// Issue 19 item 1: the rate certificate (an upper bound on the promised average of every
/// path) and phase one (P4 steps raising MR's score to r_min) on the paper world, M = 64, with
/// the default LOS-aware promise on the blended reference; at 2 Gbit/s the certificate proves
/// infeasibility, at 1.65 Gbit/s no graph start meets r_min and phase one reaches it from MR.
fn issue19(c: &mut Criterion) {
    use irsbot::internals::plan::phase_one::phase_one;
    use irsbot::internals::plan::{rate_certificate, Promise};
    let at = |r: f64| {
        load("paper")
            .with_overrides(&irsbot::internals::world::Overrides {
                irs_elements: Some(64),
                rate_min_gbps: Some(r),
                seed: None,
            })
            .expect("world")
    };
    let mut g = c.benchmark_group("certificate_issue19");
    g.sample_size(30);
    let p20 = Problem::from_world(&at(2.0));
    let promise = Promise::los_aware_for(&p20);
    g.bench_function("certificate_paper_m64", |b| {
        b.iter(|| black_box(rate_certificate(black_box(&p20), &promise)))
    });
    let p165 = Problem::from_world(&at(1.65));
    let opts = PlanOptions::default();
    let mr = plan(&p165, promise, &opts).mr_path.expect("MR");
    g.sample_size(10);
    g.bench_function("phase_one_paper_m64_r1.65_from_mr", |b| {
        b.iter(|| {
            let one = phase_one(black_box(&p165), &promise, &opts, black_box(&mr));
            assert!(one.meets);
            black_box(one)
        })
    });
    g.finish();
}

/// Issue 21: what `irsbot plan benches/worlds/paper-k<K>.toml --json` waits for (the plan
/// stage as the command runs it: LOS-aware promise, multi-start, `--qos-confidence 0.95`),
/// on the paper world over the same 30 s with K = 30 (the README's world, 1 s slots), 100
/// (0.3 s slots, 0.5 m grid), 300 (0.1 s,
/// 0.25 m) and 3 000 (0.01 s, 0.25 m; the graph coarsened in time, m = 24). The peak memory
/// of the K = 3 000 plan: `/usr/bin/time -v target/release/irsbot plan
/// benches/worlds/paper-k3000.toml --json` (BENCHMARKS.md).
fn issue21(c: &mut Criterion) {
    use irsbot::internals::qos::QosOptions;
    use irsbot::pipeline::{PlanStage, RadioStage};
    let mut g = c.benchmark_group("long_horizon_issue21");
    g.sample_size(10);
    // K = 30 is the README's world and its default plan.
    for k in [30, 100, 300, 3000] {
        let file = match k {
            30 => "worlds/paper.toml".to_string(),
            _ => format!("benches/worlds/paper-k{k}.toml"),
        };
        let w = World::from_file(Path::new(env!("CARGO_MANIFEST_DIR")).join(file)).expect("world");
        let opts = PlanOptions::default();
        let qos = QosOptions {
            confidence: Some(irsbot::internals::stats::Confidence::new(0.95).expect("0.95")),
            ..Default::default()
        };
        g.bench_function(format!("plan_k{k}"), |b| {
            b.iter(|| {
                let radio = RadioStage::build_for(black_box(&w), opts.rate_model, false);
                black_box(PlanStage::build(&w, &radio, &opts, &qos))
            })
        });
    }
    g.finish();
}

criterion_group!(
    planner,
    benches,
    issue10,
    issue11,
    issue19,
    issue21,
    issue21_resolve
);
criterion_main!(planner);

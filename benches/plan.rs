//! Criterion benchmarks of the planner (issue 3 §5): one P4 solve, the time-expanded graph,
//! and the whole plan on the paper world for K = 30, 100 and 300 (slot_s scaled so the
//! deadline K·Δt is the same; `paper.toml` at 1.5 Gbit/s starts from MR), and the whole plan on
//! `paper-calibrated.toml` (starts from ME). The radio map and the fit are built once outside the timings
//! (their own cost is the `map_and_fit` benchmark).
use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use irsbot::fit::{fit_map, SnrModel};
use irsbot::plan::Problem;
use irsbot::plan::{graph::TimeGraph, plan, sco::solve_p4, ObstacleMode, PlanOptions};
use irsbot::radiomap::build_exact;
use irsbot::world::World;

fn load(name: &str) -> World {
    World::from_file(Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("worlds/{name}.toml")))
        .expect("world")
}

fn with_k(w: &World, k: i64) -> World {
    let mut f = w.file.clone();
    let deadline = f.mission.timeslots as f64 * f.mission.slot_s;
    f.mission.timeslots = k;
    f.mission.slot_s = deadline / k as f64;
    // The world validator wants the graph grid no coarser than D_max (0.3 m at K = 300).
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
    use irsbot::plan::Promise;
    use irsbot::qos::{plan_with_qos, QosOptions};
    let w = load("paper-calibrated")
        .with_overrides(&irsbot::world::Overrides {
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
    g.bench_function("los_aware_confidence_0.95_calibrated_m64_r2.5", |b| {
        let q = QosOptions {
            confidence: Some(0.95),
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

criterion_group!(planner, benches, issue10);
criterion_main!(planner);

//! CPU-time profile of the planner's stages on the paper world (K = 30), for
//! `BENCHMARKS.md`. Ignored: it measures, it does not assert. CPU time (from
//! /proc/self/stat, 10 ms ticks, averaged over 60 runs) is robust to a loaded machine, unlike
//! wall time. Run single-threaded for per-stage costs:
//!
//! ```text
//! RAYON_NUM_THREADS=1 cargo test --release --test it plan_cpu_profile:: -- --ignored --nocapture
//! ```
use crate::plan_common;

use irsbot::internals::plan::Problem;
use irsbot::internals::plan::{
    graph::TimeGraph, node_map_rates, plan, sco, ObstacleMode, PlanOptions,
};

#[cfg(target_os = "linux")]
fn cpu_ms() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let f: Vec<&str> = s
        .rsplit(')')
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let tick = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) * 10.0
}

#[cfg(not(target_os = "linux"))]
fn cpu_ms() -> f64 {
    0.0
}

fn per<T>(n: usize, mut f: impl FnMut() -> T) -> f64 {
    let t = cpu_ms();
    for _ in 0..n {
        std::hint::black_box(f());
    }
    (cpu_ms() - t) / n as f64
}

#[test]
#[ignore = "measures CPU time per planner stage; prints, does not assert"]
fn cpu_profile() {
    let w = plan_common::paper();
    let map = irsbot::internals::radiomap::build_exact(&w);
    let m = irsbot::internals::fit::fit_map(&w, &map, w.radio_map.fit_domain).model;
    let mut g = TimeGraph::build(&Problem::from_world(&w)).expect("graph");
    let r = node_map_rates(&Problem::from_world(&w), &g.nodes);
    let mr = g.max_rate(&r).expect("MR");
    let n = 60;
    println!(
        "CPU ms per call: graph build (all edges) {:.1}, graph + ME (lazy edges) {:.1}, node rates {:.1}, MR DP {:.1}, \
         one P4 {:.2}, whole plan {:.1}",
        per(n, || {
            let mut t = TimeGraph::build(&Problem::from_world(&w)).expect("graph");
            t.build_all_edges();
            t.edge_count()
        }),
        per(n, || {
            let mut t = TimeGraph::build(&Problem::from_world(&w)).expect("graph");
            t.min_energy(&Problem::from_world(&w))
        }),
        per(n, || node_map_rates(&Problem::from_world(&w), &g.nodes)),
        per(n, || g.max_rate(&r)),
        per(n, || sco::solve_p4(&Problem::from_world(&w),
            m,
            &mr,
            ObstacleMode::Segments,
            1.0
        )),
        per(n, || plan(&Problem::from_world(&w), m, &PlanOptions::paper())),
    );
}

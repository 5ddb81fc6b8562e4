mod plan_common;
use irsbot::plan::*;
#[test]
fn smoke() {
    let w = plan_common::paper();
    for rmin in [0.5, 1.2, 1.5, 1.7] {
        let w = plan_common::edited(&w, |f| f.mission.rate_min_gbps = rmin);
        let m = plan_common::los_model(&w);
        let t = std::time::Instant::now();
        let p = plan(&w, &m, &PlanOptions::default());
        eprintln!(
            "rmin {rmin}: {:?} {:?} {} its={} E={:.2} rm={:.3} rmap={:.3} {:?}",
            p.status,
            p.initial,
            p.message,
            p.iterations.len(),
            p.energy_j,
            p.avg_rate_bps_model / 1e9,
            p.avg_rate_bps_map / 1e9,
            t.elapsed()
        );
        for it in &p.iterations {
            eprint!(
                "{:.2}/{:.3}/{:.1} ",
                it.energy_j,
                it.avg_rate_bps / 1e9,
                it.solve_ms
            );
        }
        eprintln!();
    }
}

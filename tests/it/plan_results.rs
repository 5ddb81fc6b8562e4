//! The results table of issue 3 §6 (ignored: it builds and fits ten radio maps). Run with
//!
//! ```text
//! cargo test --release --test it plan_results:: -- --ignored --nocapture
//! ```
//!
//! and it prints the Markdown table of `docs/planner.md`.
use std::path::Path;

use irsbot::internals::fit::fit_map;
use irsbot::internals::geometry::Vec2;
use irsbot::internals::plan::Problem;
use irsbot::internals::plan::{plan, PlanOptions};
use irsbot::internals::radiomap::build_exact;
use irsbot::internals::world::{Overrides, World};

fn min_irs_distance(w: &World, p: &[Vec2]) -> f64 {
    p.iter()
        .map(|q| (q - w.irs.site.position_m).norm())
        .fold(f64::INFINITY, f64::min)
}

#[test]
#[ignore = "slow: builds and fits ten radio maps; prints the docs/planner.md table"]
fn results_table() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for name in ["paper", "paper-calibrated"] {
        let path = root.join(format!("worlds/{name}.toml"));
        let Ok(base) = World::from_file(&path) else {
            println!("(skipped {name}: {} not found)", path.display());
            continue;
        };
        println!("\n### `worlds/{name}.toml`\n");
        println!("| M | r_min (Gbit/s) | fit RMS (dB) | initial | status | iterations | E_0 (J) | E (J) | model rate (Gbit/s) | map rate (Gbit/s) | min ‖q−q_IRS‖ (m) | plan (ms) |");
        println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
        let mut finals: Vec<(i64, f64, Vec<Vec2>)> = Vec::new();
        for m in [0i64, 16, 32, 64, 128] {
            let wm = base
                .with_overrides(&Overrides {
                    irs_elements: Some(m),
                    ..Overrides::default()
                })
                .expect("M override");
            let fit = fit_map(&wm, &build_exact(&wm), wm.radio_map.fit_domain);
            for r in [1.0, 1.5, 2.0, 2.5] {
                let w = wm
                    .with_overrides(&Overrides {
                        irs_elements: Some(m),
                        rate_min_gbps: Some(r),
                        seed: None,
                    })
                    .expect("r_min override");
                let t = std::time::Instant::now();
                let p = plan(&Problem::from_world(&w), fit.model, &PlanOptions::paper());
                let ms = t.elapsed().as_secs_f64() * 1e3;
                let initial = p.initial.map_or("—", |i| i.name());
                let e0 = p.iterations.first().map_or(f64::NAN, |i| i.energy_j);
                println!(
                    "| {m} | {r:.1} | {:.1} | {initial} | {:?} | {} | {e0:.1} | {:.1} | {:.3} | {:.3} | {:.2} | {ms:.0} |",
                    fit.rms_db,
                    p.status,
                    p.iterations.len().saturating_sub(1),
                    p.energy_j,
                    p.avg_rate_bps_model / 1e9,
                    p.avg_rate_bps_map / 1e9,
                    min_irs_distance(&w, &p.waypoints),
                );
                if p.feasible() {
                    finals.push((m, r, p.waypoints.clone()));
                }
            }
        }
        for r in [2.0, 2.5] {
            let get = |m: i64| finals.iter().find(|f| f.0 == m && f.1 == r).map(|f| &f.2);
            if let (Some(a), Some(b)) = (get(64), get(128)) {
                let d = a
                    .iter()
                    .zip(b)
                    .map(|(p, q)| (p - q).norm())
                    .fold(0.0f64, f64::max);
                println!("\nr_min = {r}: largest waypoint distance between the M = 64 and M = 128 plans: {d:.3} m");
            }
        }
    }
}

/// Deepest entry (m, negative inside) of any segment into any inflated ellipse.
fn worst_cut(w: &World, p: &[Vec2]) -> f64 {
    let s = w.planner.safety.sqrt();
    w.obstacles
        .iter()
        .flat_map(|o| {
            let inflated = o.scaled(s);
            p.windows(2)
                .map(move |seg| inflated.segment_signed_distance(seg[0], seg[1]).1)
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
#[ignore = "slow: compares the two obstacle forms; prints a docs/planner.md table"]
fn obstacle_mode_table() {
    use irsbot::internals::plan::ObstacleMode;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    println!("| world | M | r_min | obstacles | status | iterations | E (J) | deepest segment entry (m) |");
    println!("|---|---|---|---|---|---|---|---|");
    for (name, m, r) in [
        ("regression/corner_cut", 64i64, 0.1),
        ("paper", 64, 1.5),
        ("paper-calibrated", 0, 2.0),
        ("paper-calibrated", 128, 2.5),
    ] {
        let Ok(base) = World::from_file(root.join(format!("worlds/{name}.toml"))) else {
            continue;
        };
        let w = base
            .with_overrides(&Overrides {
                irs_elements: Some(m),
                rate_min_gbps: Some(r),
                seed: None,
            })
            .expect("overrides");
        let fit = fit_map(&w, &build_exact(&w), w.radio_map.fit_domain);
        for mode in [ObstacleMode::Segments, ObstacleMode::Waypoints] {
            let p = plan(
                &Problem::from_world(&w),
                fit.model,
                &PlanOptions {
                    obstacles: mode,
                    ..PlanOptions::paper()
                },
            );
            println!(
                "| {name} | {m} | {r} | {mode:?} | {:?} | {} | {:.1} | {:.3} |",
                p.status,
                p.iterations.len().saturating_sub(1),
                p.energy_j,
                worst_cut(&w, &p.waypoints).min(0.0)
            );
        }
    }
}

//! What the literal parameters imply (issue 2, item 6; DESIGN §3.7), measured, and the same
//! for the calibrated world. The asserted facts run on a 0.25 m grid; the numbers of
//! `docs/radio.md` come from the ignored report on the worlds' own 0.1 m grid:
//!
//! `cargo test --test it radio_findings:: -- --ignored --nocapture`
use irsbot::internals::geometry::Vec2;
use irsbot::internals::plan::Problem;
use irsbot::internals::radio::{paper_average_rate_bps, RadioEnv};
use irsbot::internals::radiomap::{build_exact, RadioMap};
use irsbot::internals::world::{FitDomain, Overrides, World};

fn world(file: &str, resolution: Option<f64>, m: i64) -> World {
    let text = std::fs::read_to_string(file).expect("world file");
    let text = match resolution {
        Some(r) => text.replace("resolution_m = 0.1", &format!("resolution_m = {r}")),
        None => text,
    };
    World::from_str_named(&text, std::path::Path::new(file))
        .expect("valid")
        .with_overrides(&Overrides {
            irs_elements: Some(m),
            ..Default::default()
        })
        .expect("valid override")
}

/// (IRS term/direct term, cross term/direct term) of E[SNR*] at `q` (eq. snr_max's three
/// terms in the mean).
fn irs_ratio(env: &RadioEnv, q: Vec2) -> (f64, f64) {
    let (i, c, d) = env.mean_snr_terms(&env.link(q));
    (i / d, c / d)
}

/// Median and maximum over the free cells of `map` of the IRS-term ratio, the cross-term
/// ratio and their sum.
fn ratio_stats(env: &RadioEnv, map: &RadioMap) -> [(f64, f64); 3] {
    let r: Vec<(f64, f64)> = (0..map.len())
        .filter(|&i| map.free[i])
        .map(|i| irs_ratio(env, map.cell_center(i)))
        .collect();
    let stat = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v[v.len() / 2], v[v.len() - 1])
    };
    [
        stat(r.iter().map(|x| x.0).collect()),
        stat(r.iter().map(|x| x.1).collect()),
        stat(r.iter().map(|x| x.0 + x.1).collect()),
    ]
}

/// Average map rate (eq. avg_rate) of the straight start→goal line at constant speed, the
/// minimum-energy path when it is collision-free (it is in the paper world).
fn straight_line_rate(w: &World) -> f64 {
    let env = RadioEnv::new(w);
    let k = w.mission.timeslots;
    let (s, g) = (w.robot.start_m, w.robot.goal_m);
    let rates: Vec<f64> = (0..=k)
        .map(|j| env.mean_map_rate_bps(s + (g - s) * (j as f64 / k as f64)))
        .collect();
    paper_average_rate_bps(&rates)
}

/// The largest rate gain of the IRS over the free cells: max (rate with M − rate with M = 0)
/// of the mean map (bit/s), and where.
fn max_irs_gain(w: &World, with: &RadioMap, without: &RadioMap) -> (f64, Vec2) {
    let env = RadioEnv::new(w);
    let mut best = (f64::NEG_INFINITY, Vec2::zeros());
    for i in 0..with.len() {
        if with.free[i] {
            let g = env.rate_bps(with.snr_mean[i]) - env.rate_bps(without.snr_mean[i]);
            if g > best.0 {
                best = (g, with.cell_center(i));
            }
        }
    }
    best
}

/// Upper bound on the average map rate (eq. avg_rate, as the paper writes it) of any path:
/// waypoint k lies within k·D_max of the start and (K−k)·D_max of the goal and outside the
/// inflated obstacles (Con_Ob), so its rate is at most the best map rate of that set; the
/// bound takes the best per slot (on the map's grid; obstacles are not in the way of the
/// reach, so the set is a superset of the reachable one).
fn rate_upper_bound(w: &World, map: &RadioMap) -> f64 {
    let env = RadioEnv::new(w);
    let k_slots = w.mission.timeslots;
    let d = w.d_max_m();
    let (s, g) = (w.robot.start_m, w.robot.goal_m);
    let problem = Problem::from_world(w);
    let cells: Vec<(Vec2, f64)> = (0..map.len())
        .map(|i| (map.cell_center(i), env.rate_bps(map.snr_mean[i])))
        .filter(|(q, _)| problem.is_free(*q))
        .collect();
    let mut per_slot = Vec::with_capacity(k_slots + 1);
    for k in 0..=k_slots {
        let (rs, rg) = (k as f64 * d + 1e-9, (k_slots - k) as f64 * d + 1e-9);
        let best = match k {
            0 => env.mean_map_rate_bps(s),
            _ if k == k_slots => env.mean_map_rate_bps(g),
            _ => cells
                .iter()
                .filter(|(q, _)| (q - s).norm() <= rs && (q - g).norm() <= rg)
                .map(|c| c.1)
                .fold(0.0, f64::max),
        };
        per_slot.push(best);
    }
    paper_average_rate_bps(&per_slot)
}

/// The best average map rate of a real path: dynamic programming over the time-expanded graph
/// (grid positions outside the inflated obstacles, edges of length ≤ D_max whose straight
/// segment stays outside them, K+1 layers from the start to the goal). A lower bound on what
/// any planner can reach (a finer graph can only do better), in eq. avg_rate's form.
fn best_graph_path_rate(w: &World, spacing: f64) -> f64 {
    let env = RadioEnv::new(w);
    let (nx, ny) = (
        (w.room_m[0] / spacing).floor() as i64 + 1,
        (w.room_m[1] / spacing).floor() as i64 + 1,
    );
    let pos = |i: i64| Vec2::new((i % nx) as f64 * spacing, (i / nx) as f64 * spacing);
    let n = (nx * ny) as usize;
    let problem = Problem::from_world(w);
    let free: Vec<bool> = (0..n as i64).map(|i| problem.is_free(pos(i))).collect();
    let rate: Vec<f64> = (0..n as i64)
        .map(|i| env.mean_map_rate_bps(pos(i)))
        .collect();
    let d = w.d_max_m();
    let r = (d / spacing).floor() as i64;
    let offsets: Vec<(i64, i64)> = (-r..=r)
        .flat_map(|dx| (-r..=r).map(move |dy| (dx, dy)))
        .filter(|&(dx, dy)| ((dx * dx + dy * dy) as f64).sqrt() * spacing <= d + 1e-9)
        .collect();
    let segment_free = |a: Vec2, b: Vec2| {
        w.obstacles
            .iter()
            .all(|o| o.segment_min_quad_form(a, b).1 >= w.planner.safety)
    };
    let node =
        |q: Vec2| ((q.y / spacing).round() as i64 * nx + (q.x / spacing).round() as i64) as usize;
    let (s, g) = (node(w.robot.start_m), node(w.robot.goal_m));
    // Edges once: for each node, its feasible successors.
    let succ: Vec<Vec<usize>> = (0..n as i64)
        .map(|i| {
            if !free[i as usize] {
                return Vec::new();
            }
            let (ix, iy) = (i % nx, i / nx);
            offsets
                .iter()
                .filter_map(|&(dx, dy)| {
                    let (jx, jy) = (ix + dx, iy + dy);
                    if jx < 0 || jy < 0 || jx >= nx || jy >= ny {
                        return None;
                    }
                    let j = (jy * nx + jx) as usize;
                    (free[j] && segment_free(pos(i), pos(j as i64))).then_some(j)
                })
                .collect()
        })
        .collect();
    let mut value = vec![f64::NEG_INFINITY; n];
    value[s] = rate[s];
    for _ in 0..w.mission.timeslots {
        let mut next = vec![f64::NEG_INFINITY; n];
        for i in 0..n {
            if value[i] > f64::NEG_INFINITY {
                for &j in &succ[i] {
                    next[j] = next[j].max(value[i] + rate[j]);
                }
            }
        }
        value = next;
    }
    // Σ_{k=0..K} r_k / K, as eq. avg_rate writes it.
    value[g] / w.mission.timeslots as f64
}

#[test]
fn literal_parameters_make_the_irs_negligible_and_2_gbps_infeasible() {
    let w0 = world("worlds/paper.toml", Some(0.25), 0);
    let m0 = build_exact(&w0);
    for m in [64, 128] {
        let w = world("worlds/paper.toml", Some(0.25), m);
        let env = RadioEnv::new(&w);
        let map = build_exact(&w);
        let [irs, cross, _] = ratio_stats(&env, &map);
        // The IRS term alone is below 1e-5 of the direct one at typical positions; the cross
        // term, its geometric mean with the direct term, is below 1e-3.
        assert!(irs.0 < 1e-5 && cross.0 < 1e-3, "M={m}: {irs:?} {cross:?}");
        let (gain, _) = max_irs_gain(&w, &map, &m0);
        assert!(gain < 0.01e9, "M={m}: IRS gain {gain}");
        let ub = rate_upper_bound(&w, &map);
        assert!(ub < 2.0e9, "M={m}: bound {ub}");
    }
}

#[test]
fn calibrated_world_gives_the_irs_a_role() {
    let w0 = world("worlds/paper-calibrated.toml", Some(0.25), 0);
    let m0 = build_exact(&w0);
    let w = world("worlds/paper-calibrated.toml", Some(0.25), 128);
    let map = build_exact(&w);
    let (gain, _) = max_irs_gain(&w, &map, &m0);
    assert!(gain > 0.5e9, "IRS gain {gain}");
    assert!(rate_upper_bound(&w, &map) > rate_upper_bound(&w0, &m0));
}

#[test]
#[ignore = "report for docs/radio.md (a few minutes)"]
fn report() {
    for file in ["worlds/paper.toml", "worlds/paper-calibrated.toml"] {
        println!("\n## {file}");
        let w0 = world(file, None, 0);
        let m0 = build_exact(&w0);
        println!("| M | IRS/direct: median, max | cross/direct: median, max | (IRS+cross)/direct at start / (25,15) / goal | max IRS rate gain (Gbit/s) at | straight line (Gbit/s) | best graph path (Gbit/s) | upper bound (Gbit/s) |");
        println!("|---|---|---|---|---|---|---|---|");
        let mut fits = Vec::new();
        for m in [0, 16, 64, 128] {
            let w = world(file, None, m);
            let env = RadioEnv::new(&w);
            let map = if m == 0 { m0.clone() } else { build_exact(&w) };
            let [irs, cross, _] = if m == 0 {
                [(0.0, 0.0); 3]
            } else {
                ratio_stats(&env, &map)
            };
            let pts = [w.robot.start_m, Vec2::new(25.0, 15.0), w.robot.goal_m];
            let at: Vec<String> = pts
                .iter()
                .map(|&q| {
                    let (a, b) = irs_ratio(&env, q);
                    format!("{:.1e}", a + b)
                })
                .collect();
            let (gain, where_) = max_irs_gain(&w, &map, &m0);
            println!(
                "| {m} | {:.1e}, {:.1e} | {:.1e}, {:.1e} | {} | {:.4} at ({:.2}, {:.2}) | {:.3} | {:.3} | {:.3} |",
                irs.0,
                irs.1,
                cross.0,
                cross.1,
                at.join(" / "),
                gain / 1e9,
                where_.x,
                where_.y,
                straight_line_rate(&w) / 1e9,
                best_graph_path_rate(&w, 0.5) / 1e9,
                rate_upper_bound(&w, &map) / 1e9,
            );
            let fd = irsbot::internals::fit::fit_map(&w, &map, FitDomain::Db);
            let fl = irsbot::internals::fit::fit_map(&w, &map, FitDomain::Linear);
            fits.push((m, fd, fl));
        }
        println!("\n| M | domain | A | B | C | ν | μ | RMS (dB) | mean (dB) | max abs (dB) | rate RMS (Gbit/s) | rate mean (Gbit/s) |");
        println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
        for (m, fd, fl) in fits {
            for (name, f) in [("dB", fd), ("linear", fl)] {
                println!(
                    "| {m} | {name} | {:.3e} | {:.3e} | {:.3e} | {:.3} | {:.3} | {:.2} | {:+.2} | {:.1} | {:.3} | {:+.3} |",
                    f.model.a,
                    f.model.b,
                    f.model.c,
                    f.model.nu,
                    f.model.mu,
                    f.rms_db,
                    f.mean_db,
                    f.max_abs_db,
                    f.rms_rate_bps / 1e9,
                    f.mean_rate_bps / 1e9
                );
            }
        }
    }
}

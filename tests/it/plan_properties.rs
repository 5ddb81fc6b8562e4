//! What issue 3 §3 asks the planner to prove: Theorem 1 (non-increasing energy), feasibility
//! of every iterate, the closed-form straight line, the corrected stopping rule (DESIGN §3.6),
//! infeasibility as a result, and the corrected linearisations (DESIGN §3.1, §3.3, §3.4).
//! All use hand-built SNR models so they do not depend on the fit.
use crate::plan_common;

use irsbot::internals::geometry::{EllipticCylinder, Vec2};
use irsbot::internals::plan::sco::{link_distances, obstacle_half_plane};
use irsbot::internals::plan::Problem;
use irsbot::internals::plan::{
    plan, violations, ObstacleMode, PathAverage, Plan, PlanOptions, PlanStatus, Promise,
};
use irsbot::internals::world::World;
use plan_common::{edited, los_model, paper};

/// Relative slack for "non-increasing": the solver's own accuracy (~1e-8), not a fudge.
const ENERGY_SLACK: f64 = 1e-7;

fn check_all_iterates(w: &World, p: &Plan, mode: ObstacleMode) {
    let m = los_model(w);
    assert!(p.feasible(), "{}", p.message);
    for (j, it) in p.iterations.iter().enumerate() {
        let v = violations(&Problem::from_world(w), m, &it.waypoints, mode);
        assert!(v.is_empty(), "iterate {j}: {v:?}");
        assert_eq!(it.waypoints.len(), w.mission.timeslots + 1);
    }
    for pair in p.iterations.windows(2) {
        assert!(
            pair[1].energy_j <= pair[0].energy_j * (1.0 + ENERGY_SLACK),
            "energy rose: {} -> {}",
            pair[0].energy_j,
            pair[1].energy_j
        );
    }
    // The reported numbers are those of the final waypoints.
    let last = p.iterations.last().expect("iterates");
    assert_eq!(p.waypoints, last.waypoints);
    assert_eq!(p.energy_j, last.energy_j);
}

#[test]
fn iterates_are_feasible_and_energy_never_increases_on_the_paper_world() {
    let base = paper();
    for (rmin, mode) in [
        (1.5, ObstacleMode::Segments),
        (1.7, ObstacleMode::Segments),
        (1.5, ObstacleMode::Waypoints),
    ] {
        let w = edited(&base, |f| f.mission.rate_min_gbps = rmin);
        let p = plan(
            &Problem::from_world(&w),
            los_model(&w),
            &PlanOptions {
                obstacles: mode,
                ..PlanOptions::paper()
            },
        );
        assert!(
            matches!(p.status, PlanStatus::Converged | PlanStatus::MaxIterations),
            "{:?}: {}",
            p.status,
            p.message
        );
        assert!(p.iterations.len() >= 2, "Algorithm 1 ran no iteration");
        check_all_iterates(&w, &p, mode);
        // An independent check of the segments with the exact signed distance.
        if mode == ObstacleMode::Segments {
            let s = w.planner.safety.sqrt();
            for o in &w.obstacles {
                let inflated = o.scaled(s);
                for seg in p.waypoints.windows(2) {
                    let (_, d) = inflated.segment_signed_distance(seg[0], seg[1]);
                    assert!(d > -1e-6, "a segment enters an inflated ellipse by {d} m");
                }
            }
        }
    }
}

#[test]
fn stopping_rule_uses_the_absolute_relative_change() {
    // DESIGN §3.6: (E_j − E_{j−1})/E_{j−1} ≤ ε holds at once for a decreasing sequence, so
    // the paper's rule stops after one iteration. Here the MR start needs many iterations;
    // every iterate before the last must have changed the energy by more than ε.
    let w = edited(&paper(), |f| f.mission.rate_min_gbps = 1.5);
    let p = plan(
        &Problem::from_world(&w),
        los_model(&w),
        &PlanOptions::paper(),
    );
    let tol = w.planner.tolerance;
    let rel: Vec<f64> = p
        .iterations
        .windows(2)
        .map(|x| (x[1].energy_j - x[0].energy_j).abs() / x[0].energy_j)
        .collect();
    assert!(rel.len() >= 3, "expected several iterations, got {rel:?}");
    let (last, before) = rel.split_last().expect("non-empty");
    assert!(before.iter().all(|&r| r > tol), "{rel:?}");
    if p.status == PlanStatus::Converged {
        assert!(*last <= tol);
    }
}

#[test]
fn no_obstacles_and_no_rate_gives_the_constant_speed_straight_line() {
    let w = edited(&paper(), |f| {
        f.obstacles.clear();
        f.mission.rate_min_gbps = 0.0;
        f.planner.tolerance = 1e-12;
        f.planner.max_iterations = 200;
    });
    let p = plan(
        &Problem::from_world(&w),
        los_model(&w),
        &PlanOptions::paper(),
    );
    assert!(p.feasible(), "{}", p.message);
    let k = w.mission.timeslots as f64;
    let dt = w.mission.slot_s;
    let (qs, qd) = (w.robot.start_m, w.robot.goal_m);
    let l = (qd - qs).norm();
    let e = w.robot.energy;
    // K slots of length L/K: E = c1 L²/(KΔt) + c2 L + c3 KΔt.
    let closed = e.c1 * l * l / (k * dt) + e.c2 * l + e.c3 * k * dt;
    assert!(
        (p.energy_j - closed).abs() <= 1e-6 * closed,
        "E = {} vs closed form {closed}",
        p.energy_j
    );
    // Energy excess is quadratic in the deviation: δE ≈ (2c1/Δt)·Σ‖δ‖², so 1e-6·E bounds
    // each deviation by √(1e-6·E·Δt/(2c1)) ≈ 1.2 cm here; ask for 2 cm.
    let bound = (1e-6 * closed * dt / (2.0 * e.c1)).sqrt() * 1.7;
    for (i, q) in p.waypoints.iter().enumerate() {
        let want = qs + (qd - qs) * (i as f64 / k);
        assert!((q - want).norm() <= bound, "q_{i} = {q:?}, want {want:?}");
    }
}

#[test]
fn unreachable_rate_is_reported_infeasible_with_the_best_rate() {
    let w = edited(&paper(), |f| f.mission.rate_min_gbps = 50.0);
    let m = los_model(&w);
    let p = plan(&Problem::from_world(&w), m, &PlanOptions::paper());
    assert!(!p.feasible());
    assert_eq!(p.status, PlanStatus::Infeasible);
    assert!(p.initial.is_none());
    assert!(p.message.contains("infeasible"), "{}", p.message);
    assert_eq!(p.waypoints.len(), w.mission.timeslots + 1);
    let (problem, promise) = (Problem::from_world(&w), Promise::from(m));
    let me = PathAverage::promised(&problem, &promise).bps(p.me_path.as_ref().expect("ME path"));
    let mr = PathAverage::promised(&problem, &promise).bps(p.mr_path.as_ref().expect("MR path"));
    assert!(p.avg_rate_bps_model > 0.0);
    assert_eq!(p.avg_rate_bps_model, me.max(mr));
    // The best path is still collision-free; it only misses the rate.
    let v = violations(
        &Problem::from_world(&w),
        m,
        &p.waypoints,
        ObstacleMode::Segments,
    );
    assert_eq!(v.len(), 1, "{v:?}");
    assert!(v[0].contains("r_min"));
}

#[test]
fn obstacle_half_plane_has_the_factor_two() {
    // DESIGN §3.1 on O1 of the paper world: q0 = (25, 16.123) (f = 2.069), q one metre
    // closer. The paper's half-plane (gradient without the 2) admits q although f(q) < 1.
    let o = EllipticCylinder::new(Vec2::new(25.0, 19.0), [3.0, 2.0], 0.0, 2.0);
    let ds = 1.35;
    let q0 = Vec2::new(25.0, 16.123);
    let q = Vec2::new(25.0, 17.123);
    assert!(o.quad_form(q) < 1.0);
    let paper_lhs = o.quad_form(q0) + 0.5 * o.quad_form_gradient(q0).dot(&(q - q0));
    assert!(
        paper_lhs >= ds - 1e-3,
        "the paper's form admits q: {paper_lhs}"
    );
    let (g, h) = obstacle_half_plane(&o, q0, ds).expect("a direction");
    assert!(g.dot(&q) < h, "the corrected half-plane must exclude q");
    // And it is an inner approximation: points on its boundary line have f ≥ d_s.
    let tangent = Vec2::new(-g.y, g.x);
    let foot = g * h;
    for i in -50..=50 {
        let p = foot + tangent * (i as f64 * 0.2);
        assert!(o.quad_form(p) >= ds - 1e-9);
    }
}

/// Models with every term present and exponents away from the LOS values.
fn models() -> Vec<irsbot::internals::rate_model::SnrModel> {
    let w = paper();
    let base = los_model(&w);
    let mut out = vec![base];
    for (sa, sb, nu, mu) in [
        (1e5, 3e2, 2.6, 3.1),
        (1e3, 1e1, 1.2, 2.2),
        (1e6, 1e3, 4.0, 1.5),
    ] {
        out.push(irsbot::internals::rate_model::SnrModel {
            a: base.a * sa,
            b: base.b * sb,
            nu,
            mu,
            ..base
        });
    }
    out
}

#[test]
fn rate_gradient_matches_finite_differences_in_distance_and_position() {
    // eq. grad_rate with each partial paired with its own distance (DESIGN §3.3), and the
    // chain rule to q dividing the IRS term by d_i, not by the AP distance (DESIGN §3.4).
    let w = paper();
    for m in models() {
        for &(di, da) in &[(3.0, 5.0), (12.0, 20.0), (30.0, 8.0), (2.1, 40.0)] {
            let (gi, ga) = m.rate_gradient(di, da);
            let h = 1e-5;
            let fi = (m.rate_bps(di + h, da) - m.rate_bps(di - h, da)) / (2.0 * h);
            let fa = (m.rate_bps(di, da + h) - m.rate_bps(di, da - h)) / (2.0 * h);
            let scale = fi.abs().max(fa.abs()).max(1.0);
            assert!((gi - fi).abs() <= 1e-5 * scale, "∂/∂d_i {gi} vs {fi}");
            assert!((ga - fa).abs() <= 1e-5 * scale, "∂/∂d_a {ga} vs {fa}");
        }
        for q in [
            Vec2::new(12.0, 7.0),
            Vec2::new(30.0, 25.0),
            Vec2::new(24.0, 3.0),
        ] {
            let r = |q: Vec2| {
                let (di, da) = link_distances(&Problem::from_world(&w), q);
                m.rate_bps(di, da)
            };
            let (di, da) = link_distances(&Problem::from_world(&w), q);
            let (gi, ga) = m.rate_gradient(di, da);
            let grad = (q - w.irs.site.position_m) * (gi / di)
                + (q - w.access_point.site.position_m) * (ga / da);
            let h = 1e-4;
            let fx = (r(q + Vec2::new(h, 0.0)) - r(q - Vec2::new(h, 0.0))) / (2.0 * h);
            let fy = (r(q + Vec2::new(0.0, h)) - r(q - Vec2::new(0.0, h))) / (2.0 * h);
            let scale = grad.norm().max(1.0);
            assert!((grad.x - fx).abs() <= 1e-4 * scale && (grad.y - fy).abs() <= 1e-4 * scale);
        }
    }
}

#[test]
fn rate_tangent_with_correct_pairing_is_a_lower_bound_and_the_swapped_one_is_not() {
    // eq. avg_rate_appx: r(d) ≥ r(d⁰) + ∂r/∂d_i (d_i − d_i⁰) + ∂r/∂d_a (d_a − d_a⁰) (Lemma 2).
    // The paper's form multiplies [∂/∂d_i; ∂/∂d_a] by [d_a − d_a⁰; d_i − d_i⁰].
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut swapped_fails = 0;
    let n = 2000;
    let ms = models();
    for t in 0..n {
        let m = ms[t % ms.len()];
        let d0 = (rng.random_range(2.0..40.0), rng.random_range(2.0..40.0));
        let d = (rng.random_range(2.0..40.0), rng.random_range(2.0..40.0));
        let (gi, ga) = m.rate_gradient(d0.0, d0.1);
        let r0 = m.rate_bps(d0.0, d0.1);
        let r = m.rate_bps(d.0, d.1);
        let right = r0 + gi * (d.0 - d0.0) + ga * (d.1 - d0.1);
        assert!(
            r >= right - 1e-6 * r.abs(),
            "tangent above r at {d0:?} → {d:?}"
        );
        let wrong = r0 + gi * (d.1 - d0.1) + ga * (d.0 - d0.0);
        if r < wrong - 1e-6 * r.abs() {
            swapped_fails += 1;
        }
    }
    assert!(
        swapped_fails > n / 5,
        "the swapped pairing failed only {swapped_fails}/{n} times"
    );
}

#[test]
fn plans_are_bit_identical_across_runs_and_thread_counts() {
    let w = edited(&paper(), |f| f.mission.rate_min_gbps = 1.5);
    let m = los_model(&w);
    let bits = |p: &Plan| -> Vec<u64> {
        p.waypoints
            .iter()
            .flat_map(|q| [q.x.to_bits(), q.y.to_bits()])
            .chain(p.iterations.iter().map(|i| i.energy_j.to_bits()))
            .collect()
    };
    let a = plan(&Problem::from_world(&w), m, &PlanOptions::paper());
    let b = plan(&Problem::from_world(&w), m, &PlanOptions::paper());
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool")
        .install(|| plan(&Problem::from_world(&w), m, &PlanOptions::paper()));
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(bits(&a), bits(&one));
    assert_eq!(a.initial, one.initial);
}

#[test]
fn tiny_horizons_work() {
    // K = 1 (no free waypoint: P4 has no variables) and K = 2 (one).
    for k in [1i64, 2, 3] {
        let w = edited(&paper(), |f| {
            f.mission.timeslots = k;
            f.robot.start_m = [9.5, 15.5];
            f.robot.goal_m = [11.5, 15.0];
            f.mission.rate_min_gbps = 0.1;
        });
        let m = los_model(&w);
        let p = plan(&Problem::from_world(&w), m, &PlanOptions::paper());
        assert!(p.feasible(), "K = {k}: {}", p.message);
        assert_eq!(p.waypoints.len(), k as usize + 1);
        check_all_iterates(&w, &p, ObstacleMode::Segments);
    }
}

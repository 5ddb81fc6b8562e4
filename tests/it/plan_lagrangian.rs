//! The Lagrangian DP on the time-expanded graph (DESIGN §6, "Initial paths"): the walk
//! minimising Σ energy − λ·Σ rate. λ = 0 is ME; energy and rate grow with λ; every walk is
//! optimal for its own λ against every other walk found; the bisection on λ gives a feasible
//! walk no dearer than MR.
//!
//! Tolerances. The DP is exact in its own arithmetic, where edge lengths are stored as `f32`
//! (relative error ≤ 2⁻²⁴): the motion energy c1L²/(nΔt) + c2L of a walk it sees differs from
//! the `f64` energy of its waypoints by at most 2⁻²³ of it (L² doubles the relative error).
//! Comparing two walks in `f64` therefore allows 2⁻²³·(E_a + E_b) ≤ 2⁻²²·max(E_a, E_b). The
//! rate of a walk is Σ_k rate(q_k) over k = 1..K at the node rates themselves (m = 1 here:
//! every waypoint is a graph node), exact up to the summation's rounding (1e-12 relative).
use crate::plan_common;

use irsbot::internals::geometry::Vec2;
use irsbot::internals::plan::graph::TimeGraph;
use irsbot::internals::plan::{node_map_rates, PathAverage, PathRate, Problem, Sampling};
use irsbot::internals::world::World;
use plan_common::{edited, world};

/// 2⁻²²: the f32-length tolerance of an energy comparison (module docs).
const E_TOL: f64 = 1.0 / 4_194_304.0;

/// The calibrated paper world on a 1 m graph grid (1500 positions, m = 1).
fn small() -> World {
    edited(&world("worlds/paper-calibrated.toml"), |f| {
        f.planner.graph_resolution_m = 1.0
    })
}

struct Setup {
    w: World,
    problem: Problem,
    g: TimeGraph,
    rates: Vec<f64>,
}

fn setup() -> Setup {
    let w = small();
    let problem = Problem::from_world(&w);
    let g = TimeGraph::build(&problem).expect("graph");
    assert!(g.step_slots.iter().all(|&n| n == 1), "m = 1 expected");
    let rates = node_map_rates(&problem, &g.nodes);
    Setup {
        w,
        problem,
        g,
        rates,
    }
}

impl Setup {
    fn energy(&self, p: &[Vec2]) -> f64 {
        self.w.robot.energy.path_energy_j(p, self.w.mission.slot_s)
    }
    /// Σ_j n_j·rate(v_j) of a walk (the start's rate, common to all, excluded).
    fn rate(&self, p: &[Vec2]) -> f64 {
        node_map_rates(&self.problem, &p[1..]).iter().sum()
    }
    /// ME's energy over ME's Σ rate: the natural scale of λ (J per bit/s·slot).
    fn lambda0(&mut self) -> f64 {
        let me = self.g.min_energy(&self.problem).expect("ME");
        self.energy(&me) / self.rate(&me)
    }
}

#[test]
fn lambda_zero_is_me() {
    let mut s = setup();
    let me = s.g.min_energy(&s.problem).expect("ME");
    let l0 = s.g.lagrangian(&s.problem, &s.rates, 0.0).expect("walk");
    assert_eq!(l0.len(), s.w.mission.timeslots + 1);
    let (a, b) = (s.energy(&l0), s.energy(&me));
    assert!((a - b).abs() <= E_TOL * a.max(b), "{a} vs ME {b}");
}

/// λ·2^i for i = −8..=12 and λ = 0: the walks and their (energy, rate).
fn sweep(s: &mut Setup) -> Vec<(f64, Vec<Vec2>, f64, f64)> {
    let l0 = s.lambda0();
    let mut out = Vec::new();
    for lambda in std::iter::once(0.0).chain((-8..=12).map(|i| l0 * 2f64.powi(i))) {
        let p = s.g.lagrangian(&s.problem, &s.rates, lambda).expect("walk");
        let (e, r) = (s.energy(&p), s.rate(&p));
        out.push((lambda, p, e, r));
    }
    out
}

#[test]
fn energy_and_rate_grow_with_lambda_and_each_walk_is_optimal_for_its_lambda() {
    let mut s = setup();
    let walks = sweep(&mut s);
    // (b) For λ1 < λ2 with optima x1, x2: (λ2 − λ1)(R2 − R1) ≥ 0 and E2 − E1 ≥ λ1(R2 − R1).
    for w in walks.windows(2) {
        let ((l1, _, e1, r1), (l2, _, e2, r2)) = (&w[0], &w[1]);
        assert!(
            r2 >= &(r1 * (1.0 - 1e-12)),
            "λ {l1} → {l2}: rate {r1} → {r2}"
        );
        assert!(
            e2 >= &(e1 - E_TOL * e1.max(*e2)),
            "λ {l1} → {l2}: energy {e1} → {e2}"
        );
    }
    let (first, last) = (&walks[0], &walks[walks.len() - 1]);
    assert!(last.3 > first.3, "the sweep never left ME");
    // (d) No other walk found (ME, MR, the other λs) beats a λ-walk on E − λR.
    let me = s.g.min_energy(&s.problem).expect("ME");
    let mr = s.g.max_rate(&s.rates).expect("MR");
    let mut others: Vec<(f64, f64)> = walks.iter().map(|w| (w.2, w.3)).collect();
    others.push((s.energy(&me), s.rate(&me)));
    others.push((s.energy(&mr), s.rate(&mr)));
    for (lambda, _, e, r) in &walks {
        for &(eo, ro) in &others {
            let (mine, theirs) = (e - lambda * r, eo - lambda * ro);
            let tol = E_TOL * e.max(eo) + 1e-12 * (lambda * r.max(ro));
            assert!(
                mine <= theirs + tol,
                "λ = {lambda}: walk (E {e}, R {r}) has {mine}, another (E {eo}, R {ro}) {theirs}"
            );
        }
    }
}

#[test]
fn bisection_finds_a_feasible_walk_no_dearer_than_mr() {
    let mut s = setup();
    let me = s.g.min_energy(&s.problem).expect("ME");
    let mr = s.g.max_rate(&s.rates).expect("MR");
    let (r_me, r_mr) = (
        map_average_rate_bps(&s.problem, &me),
        map_average_rate_bps(&s.problem, &mr),
    );
    assert!(r_mr > r_me, "MR {r_mr} vs ME {r_me}");
    // (c) A target between ME and MR: ME misses it, MR meets it.
    let target = 0.5 * (r_me + r_mr);
    let problem = s.problem.clone();
    let feasible = |p: &[Vec2]| map_average_rate_bps(&problem, p) >= target;
    let (p, lambda) =
        s.g.lagrangian_start(&s.problem, &s.rates, feasible, 30)
            .expect("a feasible Lagrangian walk");
    assert_eq!(p.len(), s.w.mission.timeslots + 1);
    assert!(feasible(&p));
    assert!(lambda > 0.0);
    let (e, e_mr) = (s.energy(&p), s.energy(&mr));
    assert!(e <= e_mr * (1.0 + E_TOL), "Lagrangian {e} J vs MR {e_mr} J");
    // ME itself feasible: λ = 0 and ME's walk.
    let (p0, l0) =
        s.g.lagrangian_start(&s.problem, &s.rates, |_| true, 30)
            .expect("ME");
    assert_eq!(l0, 0.0);
    assert!((s.energy(&p0) - s.energy(&me)).abs() <= E_TOL * s.energy(&me));
    // Nothing feasible: None.
    assert!(s
        .g
        .lagrangian_start(&s.problem, &s.rates, |_| false, 30)
        .is_none());
}

/// The paper's average (eq. avg_rate) of the exact mean map at the waypoints (bit/s).
fn map_average_rate_bps(problem: &Problem, waypoints: &[Vec2]) -> f64 {
    PathAverage::new(PathRate::MeanMap(&problem.env), Sampling::Waypoints).bps(waypoints)
}

//! Problem P4 on clarabel: one convex step of Algorithm 1 around the previous iterate, built
//! by one row builder per constraint family ([`objective`], [`motion`], [`rate`], [`chance`],
//! [`obstacles`], [`shadows`]) on the shared layout of [`layout`].
//!
//! Variables x = [q_1..q_{K−1} (x, y interleaved), s_1..s_K, t_a,k, t_i,k], the ends
//! q_0 = q_s and q_K = q_d substituted as constants (with [`P4Distances::Majorised`], the
//! LOS-aware default, the distances have no t columns but one τ_b per block of the rows'
//! quadratics, [`majorise`]). clarabel minimises ½xᵀPx + cᵀx subject to
//! Ax + s = b, s in a product of cones, listed in row order:
//!
//! * objective (eq. en_mot, P4's objective): Σ_k c1‖Δq_k‖²/Δt in P (upper triangle only),
//!   c2·s_k linear, with the epigraphs s_k ≥ ‖Δq_k‖ (SOC, k = 1..K);
//! * Con_Dist4: s_k ≤ D_max (non-negative rows);
//! * con_Rate4 (eq. avg_rate_appx with each partial paired with its own distance, DESIGN §3.3):
//!   r̄*_app ≥ r_min ⇔ Σ_k (w_a,k t_a,k + w_i,k t_i,k) ≤ Σ_k (r_k⁰ + w_a,k d_a,k⁰ + w_i,k d_i,k⁰)
//!   − K·r_min, w = −∂r*/∂d ≥ 0, with t_a,k ≥ ‖(q_k − q_a, z_a − z_r)‖ and
//!   t_i,k ≥ ‖(q_k − q_i, z_i − z_r)‖ (SOC); the fixed ends contribute constants. Majorised:
//!   each t replaced by its quadratic upper bound, the row linear in q plus Σ_b τ_b, with
//!   the rotated cones τ_b ≥ ‖L_bᵀ(q − q⁰)‖² after the distance cones;
//! * Con_Trust: ‖q_k − q_{j−1,k}‖ ≤ T (SOC);
//! * Con_Ob4, linearised with the gradient 2P⁻¹(q − q_c) (DESIGN §3.1): in
//!   [`ObstacleMode::Segments`] at the point p* of each previous segment where f is smallest,
//!   imposed on both ends of the new segment (DESIGN §3.2); in [`ObstacleMode::Waypoints`] at
//!   each previous waypoint, on that waypoint (the paper's form). Only obstacles the segment
//!   (or waypoint) could reach within the trust region get a row;
//! * the room: T-near walls keep waypoints the robot radius inside (non-negative rows).
//!
//! Every constraint is satisfied by the previous iterate when it is feasible for P3 (the
//! tangent of a convex function is exact at its point; p* is a minimiser along the old
//! segment), so the previous iterate is feasible for P4 and the energy cannot increase
//! (Theorem 1).

#![allow(clippy::needless_range_loop)] // index maths over k mirrors the paper

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus};

use super::chance::{Chance, ChanceAt};
use super::{ObstacleMode, P4Distances, Problem, Promise};
use crate::cancel::CancelToken;
use crate::geometry::Vec2;

mod chance;
mod layout;
mod majorise;
mod motion;
mod objective;
mod obstacles;
mod rate;
mod shadows;

use layout::{Around, Columns, Rows};
pub use obstacles::{obstacle_half_plane, WALL_MARGIN_M};
pub use shadows::{SHADOW_MARGIN_CONE, SHADOW_MARGIN_M};

/// The result of one P4 solve.
#[derive(Debug, Clone)]
pub struct P4Solution {
    /// The clarabel status.
    pub status: SolverStatus,
    /// The new waypoints q_0..q_K (ends fixed), present when the solver returned a point.
    pub waypoints: Vec<Vec2>,
    /// Wall-clock time of setup + solve (ms).
    pub solve_ms: f64,
    /// Number of variables and constraint rows.
    pub size: (usize, usize),
}

/// Builds and solves P4 around `prev` (q_0..q_K, K ≥ 2) for `problem` and the rate promise
/// `promise`, with trust region `trust_m` (the distances majorised for a LOS-aware promise,
/// [`P4Distances::default`]; [`solve_p4_step`] chooses).
pub fn solve_p4(
    problem: &Problem,
    promise: impl Into<Promise>,
    prev: &[Vec2],
    mode: ObstacleMode,
    trust_m: f64,
) -> P4Solution {
    let step = Step {
        mode,
        trust_m,
        max_iter: None,
        chance: None,
        known: None,
        distances: P4Distances::default(),
    };
    solve_p4_step(problem, &promise.into(), prev, &step)
}

/// How one P4 step is set up beside the problem, promise and linearisation point: the
/// obstacle mode, trust region (m), clarabel's iteration limit (its default 200 when `None`),
/// the chance constraint, G with its gradient when already evaluated at the point (the SCO's
/// check of the previous step, `plan::sco::chance_at`), and the form of the link
/// distances.
pub struct Step<'a> {
    /// The obstacle linearisation.
    pub mode: ObstacleMode,
    /// The trust region T (m).
    pub trust_m: f64,
    /// clarabel's iteration limit (its default when `None`).
    pub max_iter: Option<u32>,
    /// The chance constraint, when imposed.
    pub chance: Option<&'a Chance>,
    /// G and its gradient at the linearisation point, when already evaluated there.
    pub known: Option<&'a ChanceAt>,
    /// How the rate and chance rows write the link distances.
    pub distances: P4Distances,
}

/// [`solve_p4`] for a [`Step`]: the chance row's evaluation reused from `step.known` when it
/// was taken at `prev`.
pub fn solve_p4_step(
    problem: &Problem,
    promise: &Promise,
    prev: &[Vec2],
    step: &Step,
) -> P4Solution {
    solve_p4_step_until(problem, promise, prev, step, None)
}

/// [`solve_p4_step`], ending (status `CallbackTerminated`, no retry) at clarabel's first
/// iteration after `stop` is raised: for a solve made ahead that turned out not to be needed.
pub fn solve_p4_step_until(
    problem: &Problem,
    promise: &Promise,
    prev: &[Vec2],
    step: &Step,
    stop: Option<&CancelToken>,
) -> P4Solution {
    let Step {
        mode,
        trust_m,
        max_iter,
        chance,
        known,
        ..
    } = *step;
    let t0 = std::time::Instant::now();
    let mut cols = Columns::new(prev.len() - 1);
    let at = Around::new(problem, promise, prev);
    let rate = rate::RateRow::linearise(&at, &cols);
    let chance_row = chance::ChanceRow::linearise(&at, &cols, chance, known);
    let reach = layout::trust_reach_m(trust_m);
    // The paper's fitted promise keeps the exact cones (its P4 as written).
    let form = if promise.is_los_aware() {
        step.distances
    } else {
        P4Distances::Cones
    };
    let epigraphs =
        rate::DistanceEpigraphs::allocate(&at, &rate, &chance_row, &mut cols, form, reach);
    let shadows = shadows::ShadowRows::collect(&at, &mut cols, trust_m);
    let mut rows = Rows::default();
    // ---- non-negative rows ----
    motion::append_distance_limits(&at, &cols, &mut rows);
    let quadratics = epigraphs.append_rows(&at, &cols, &rate, &chance_row, &mut rows);
    obstacles::append_obstacles(&at, &cols, mode, reach, &mut rows);
    obstacles::append_room(&at, &cols, reach, &mut rows);
    shadows.append_los_planes(&at, &cols, &mut rows);
    shadows.append_lambda_bounds(&at, &mut rows);
    rows.close_nonnegative();
    // ---- second-order cones ----
    motion::append_step_epigraphs(&at, &cols, &mut rows);
    motion::append_trust_region(&at, &cols, trust_m, &mut rows);
    epigraphs.append_cones(&at, &cols, &mut rows);
    rate::DistanceEpigraphs::append_majorised(&at, &cols, quadratics, &mut rows);
    shadows.append_cones(&at, &cols, &mut rows);
    rows.split_long_rows(&mut cols);
    let objective = objective::Objective::build(&at, &cols);
    let settings = Settings {
        max_iter,
        refine: !promise.is_los_aware(),
    };
    solve(prev, &cols, objective, rows, settings, stop, t0)
}

/// clarabel's settings beyond its defaults.
struct Settings {
    /// The iteration limit (clarabel's default 200 when `None`).
    max_iter: Option<u32>,
    /// Iterative refinement of the KKT solves. The LOS-aware P4 solves without it first: the
    /// interior point method only needs good-enough directions, and its stopping test uses
    /// the exact residuals, so the tolerances still hold (BENCHMARKS.md has the timings). A
    /// solve that ends in `InsufficientProgress` or `NumericalError` (without an injected
    /// iteration limit) is repeated with it: without it the
    /// Lagrangian run's first P4 on worlds/shadow.toml, with majorised distances, ends in
    /// `InsufficientProgress` at a gap of 6·10⁻¹¹, its primal residual growing from 10⁻¹⁰
    /// to 3·10⁻³, and is solved with it. The paper's fitted promise keeps clarabel's
    /// defaults.
    refine: bool,
}

/// Assembles A and calls clarabel on the built problem; the solution's waypoints are the
/// ends of `prev` with the interior read from x.
fn solve(
    prev: &[Vec2],
    cols: &Columns,
    objective: objective::Objective,
    rows: Rows,
    settings: Settings,
    stop: Option<&CancelToken>,
    t0: std::time::Instant,
) -> P4Solution {
    let (ncols, nrows) = (cols.n, rows.b.len());
    let a_mat = CscMatrix::new_from_triplets(nrows, ncols, rows.ri, rows.ci, rows.v);
    // One clarabel solve, with or without iterative refinement; `None` when clarabel refuses
    // the setup.
    let run = |refine: bool| {
        let mut builder = DefaultSettingsBuilder::default();
        builder.verbose(false).iterative_refinement_enable(refine);
        if let Some(n) = settings.max_iter {
            builder.max_iter(n);
        }
        let mut solver = DefaultSolver::new(
            &objective.p,
            &objective.c,
            &a_mat,
            &rows.b,
            &rows.cones,
            builder.build().ok()?,
        )
        .ok()?;
        if let Some(stop) = stop {
            let stop = stop.clone();
            solver.set_termination_callback(move |_| stop.is_cancelled());
        }
        solver.solve();
        Some((
            solver.solution.status,
            std::mem::take(&mut solver.solution.x),
        ))
    };
    // Only a numerical end is retried: an infeasibility certificate stands, and an injected
    // iteration limit must keep its effect.
    let numerical = |r: &Option<(SolverStatus, Vec<f64>)>| {
        matches!(
            r,
            Some((
                SolverStatus::InsufficientProgress | SolverStatus::NumericalError,
                _
            ))
        )
    };
    let mut result = run(settings.refine);
    if !settings.refine && settings.max_iter.is_none() && numerical(&result) {
        result = run(true);
    }
    // A setup clarabel refuses is reported like a numerical failure of the solve.
    let (status, x) = result.unwrap_or((SolverStatus::NumericalError, Vec::new()));
    let mut wp = Vec::new();
    if x.len() == ncols {
        wp = prev.to_vec();
        for k in 1..cols.k_slots {
            wp[k] = Vec2::new(x[cols.q(k)], x[cols.q(k) + 1]);
        }
        if !wp.iter().all(|p| p.x.is_finite() && p.y.is_finite()) {
            wp.clear();
        }
    }
    P4Solution {
        status,
        waypoints: wp,
        solve_ms: t0.elapsed().as_secs_f64() * 1e3,
        size: (ncols, nrows),
    }
}

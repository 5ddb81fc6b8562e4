//! The QoS-constrained trajectory planner (paper §III.B–IV): initial paths on a time-expanded
//! graph (ME, MR), then Algorithm 1 (SCO), each convex subproblem P4 solved by clarabel.

use serde::{Deserialize, Serialize};

use crate::fit::SnrModel;
use crate::geometry::{EllipticCylinder, Vec2};

pub mod graph;
pub mod problem;
pub mod sco;

pub use problem::Problem;

/// How the obstacle constraint Con_Ob is linearised in P4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleMode {
    /// Segment-safe half-planes (DESIGN §3.2): every straight segment stays outside.
    #[default]
    Segments,
    /// The paper's waypoint-only form (with the corrected gradient).
    Waypoints,
}

/// Planner options beyond the world file.
#[derive(Debug, Clone, Default)]
pub struct PlanOptions {
    /// Obstacle linearisation.
    pub obstacles: ObstacleMode,
    /// Solver limits and fault injection, for diagnostics and tests (defaults: none).
    pub solver: SolverOverrides,
}

/// Overrides of the P4 solve, to reproduce solver trouble on purpose: the planner must then
/// keep the last feasible iterate and say why (status [`PlanStatus::SolverFailed`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SolverOverrides {
    /// clarabel's iteration limit (its default is 200).
    pub max_iter: Option<u32>,
    /// Replaces the world's trust region T (m) in P4, bypassing its validation: a negative
    /// value makes every P4 primal infeasible.
    pub trust_region_m: Option<f64>,
}

/// Which initial path Algorithm 1 started from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Initial {
    /// Minimum energy.
    #[serde(rename = "ME")]
    Me,
    /// Maximum rate.
    #[serde(rename = "MR")]
    Mr,
}

/// How planning ended.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    /// The relative energy change fell to the tolerance.
    Converged,
    /// The iteration limit was reached.
    MaxIterations,
    /// No initial path meets r_min by the fitted model.
    Infeasible,
    /// A P4 solve did not succeed; the last feasible iterate is kept.
    SolverFailed,
}

/// One iterate of Algorithm 1 (iterate 0 is the initial path).
#[derive(Debug, Clone, Serialize)]
pub struct Iterate {
    /// Energy of the iterate, eq. en_mot (J).
    pub energy_j: f64,
    /// Average rate by the fitted model, eq. avg_rate2 (bit/s).
    pub avg_rate_bps: f64,
    /// Wall-clock time of the P4 solve (ms; 0 for the initial path).
    pub solve_ms: f64,
    /// Waypoints q_0..q_K.
    #[serde(skip)]
    pub waypoints: Vec<Vec2>,
}

/// The planner's result. Infeasibility and solver trouble are data here, not errors.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    /// True when a path meeting r_min by the model was found.
    pub feasible: bool,
    /// The initial path used.
    pub initial: Option<Initial>,
    /// How it ended.
    pub status: PlanStatus,
    /// Why it ended that way, for a person.
    pub message: String,
    /// The iterates, the initial path first.
    pub iterations: Vec<Iterate>,
    /// Final waypoints q_0..q_K (the last feasible iterate; the best initial path when
    /// infeasible).
    #[serde(skip)]
    pub waypoints: Vec<Vec2>,
    /// ME initial path, if one exists.
    #[serde(skip)]
    pub me_path: Option<Vec<Vec2>>,
    /// MR initial path, if one exists.
    #[serde(skip)]
    pub mr_path: Option<Vec<Vec2>>,
    /// Energy of the final waypoints (J).
    pub energy_j: f64,
    /// Average rate of the final waypoints by the fitted model (bit/s).
    pub avg_rate_bps_model: f64,
    /// Average rate of the final waypoints on the exact mean map (bit/s).
    pub avg_rate_bps_map: f64,
}

/// The obstacle the planner uses for `o`, for a robot of radius `r` and safety d_s.
///
/// The paper's constraint (q−q_c)ᵀP⁻¹(q−q_c) ≥ d_s keeps the robot's centre outside the
/// ellipse scaled by √d_s. For a disc robot that is enough only when the scaled ellipse contains
/// the obstacle grown by r (its Minkowski sum with the disc). A uniform scaling by s contains it
/// iff (s − 1)·h(u) ≥ r for every support value h(u) of the ellipse, whose least value is its
/// smaller semi-axis b; so s = 1 + r/b suffices. The planner therefore uses the factor
/// max(√d_s, 1 + r/b): this returns `o` scaled by max(1, (1 + r/b)/√d_s), so that the usual
/// constraint with d_s on it has the effective factor. Obstacles large enough for √d_s to win
/// (b ≥ r/(√d_s − 1)) are returned unchanged.
pub fn planning_obstacle(o: &EllipticCylinder, r: f64, safety: f64) -> EllipticCylinder {
    let b = o.semi_axes[0].min(o.semi_axes[1]);
    let need = 1.0 + r / b;
    let have = safety.sqrt();
    if need > have {
        o.scaled(need / have)
    } else {
        *o
    }
}

/// Relative tolerance of the post-solve checks (solver accuracy is ~1e-8).
pub const CHECK_REL_TOL: f64 = 1e-6;

/// Average rate of a path by the fitted model, eq. avg_rate2: (1/K)·Σ_{k=0..K} r*(d_i,k, d_a,k)
/// (bit/s).
pub fn model_average_rate_bps(problem: &Problem, model: &SnrModel, waypoints: &[Vec2]) -> f64 {
    let rates: Vec<f64> = waypoints
        .iter()
        .map(|&q| {
            let (di, da) = sco::link_distances(problem, q);
            model.rate_bps(di, da)
        })
        .collect();
    crate::radio::paper_average_rate_bps(&rates)
}

/// Average rate of a path on the exact mean radio map: the paper's average (eq. avg_rate)
/// of `RadioEnv::mean_map_rate_bps` at the waypoints (bit/s).
pub fn map_average_rate_bps(problem: &Problem, waypoints: &[Vec2]) -> f64 {
    let env = &problem.env;
    let rates: Vec<f64> = waypoints
        .iter()
        .map(|&q| env.mean_map_rate_bps(q))
        .collect();
    crate::radio::paper_average_rate_bps(&rates)
}

/// Every way `waypoints` violates P3's constraints (empty when feasible), with the relative
/// tolerance [`CHECK_REL_TOL`]: K+1 points, the fixed ends (Con_Traj), D_max (Con_Dist),
/// r̄* ≥ r_min by the fitted model (con_Rate3), the room, and Con_Ob at every waypoint (and, in
/// [`ObstacleMode::Segments`], along every segment, exactly).
pub fn violations(
    problem: &Problem,
    model: &SnrModel,
    waypoints: &[Vec2],
    mode: ObstacleMode,
) -> Vec<String> {
    let mut out = Vec::new();
    let k = problem.mission.timeslots;
    if waypoints.len() != k + 1 {
        out.push(format!(
            "{} waypoints, expected K+1 = {}",
            waypoints.len(),
            k + 1
        ));
        return out;
    }
    let tol_m = 1e-6;
    if (waypoints[0] - problem.robot.start_m).norm() > tol_m {
        out.push("q_0 is not the start".into());
    }
    if (waypoints[k] - problem.robot.goal_m).norm() > tol_m {
        out.push("q_K is not the goal".into());
    }
    let d_max = problem.d_max_m();
    for (j, w) in waypoints.windows(2).enumerate() {
        let l = (w[1] - w[0]).norm();
        if l > d_max * (1.0 + CHECK_REL_TOL) + 1e-9 {
            out.push(format!(
                "slot {}: moves {l:.6} m > D_max = {d_max:.6} m",
                j + 1
            ));
        }
    }
    let r = problem.robot.radius_m;
    for (j, q) in waypoints.iter().enumerate() {
        if q.x < r - tol_m
            || q.y < r - tol_m
            || q.x > problem.room_m[0] - r + tol_m
            || q.y > problem.room_m[1] - r + tol_m
        {
            out.push(format!(
                "q_{j} = ({:.3}, {:.3}) is not the robot radius inside the room",
                q.x, q.y
            ));
        }
    }
    let ds = problem.planner.safety;
    let f_tol = ds * (1.0 - CHECK_REL_TOL);
    for (oi, o) in problem.planning_obstacles.iter().enumerate() {
        for (j, &q) in waypoints.iter().enumerate() {
            let f = o.quad_form(q);
            if f < f_tol {
                out.push(format!(
                    "q_{j} is inside inflated obstacle {} (f = {f:.6} < d_s = {ds})",
                    oi + 1
                ));
            }
        }
        if mode == ObstacleMode::Segments {
            for (j, w) in waypoints.windows(2).enumerate() {
                let (_, f) = o.segment_min_quad_form(w[0], w[1]);
                if f < f_tol {
                    out.push(format!(
                        "segment {} cuts inflated obstacle {} (min f = {f:.6} < d_s = {ds})",
                        j + 1,
                        oi + 1
                    ));
                }
            }
        }
    }
    let rate = model_average_rate_bps(problem, model, waypoints);
    let r_min = problem.mission.rate_min_bps;
    if rate < r_min * (1.0 - CHECK_REL_TOL) {
        out.push(format!(
            "model average rate {:.6} Gbit/s < r_min = {:.6} Gbit/s",
            rate / 1e9,
            r_min / 1e9
        ));
    }
    out
}

/// The exact mean map rate B·log2(1 + E\[SNR*\]) at each of `nodes` ("the radio map" evaluated
/// at the graph nodes; the LOS test is exact, with the radio map's fast box prefilter).
pub fn node_map_rates(problem: &Problem, nodes: &[Vec2]) -> Vec<f64> {
    let env = &problem.env;
    let los = crate::radiomap::FastLos::new(&problem.obstacles);
    let z = problem.robot.antenna_height_m;
    nodes
        .iter()
        .map(|&q| {
            let r = crate::geometry::Vec3::new(q.x, q.y, z);
            let state = los.state(r, env.ap, env.irs);
            env.rate_bps(env.mean_snr(&env.link_with(q, state)))
        })
        .collect()
}

fn iterate(problem: &Problem, model: &SnrModel, waypoints: Vec<Vec2>, solve_ms: f64) -> Iterate {
    Iterate {
        energy_j: problem
            .robot
            .energy
            .path_energy_j(&waypoints, problem.mission.slot_s),
        avg_rate_bps: model_average_rate_bps(problem, model, &waypoints),
        solve_ms,
        waypoints,
    }
}

/// Plans a trajectory for `world` with the fitted model `model`: problem P3 by Algorithm 1.
///
/// 1. Initial solutions on the time-expanded graph ([`graph::TimeGraph`]): ME (least energy,
///    eq. en_mot) and, if ME misses r_min by the model, MR (largest summed exact mean map
///    rate, `RadioEnv::mean_map_rate_bps` at the graph nodes). Neither meeting r_min gives
///    [`PlanStatus::Infeasible`] with the best path and rate found.
/// 2. SCO: P4 ([`sco::solve_p4`]) around the previous iterate until
///    |E_j − E_{j−1}|/E_{j−1} ≤ ε (DESIGN §3.6) or N_it iterations. Every new iterate is
///    checked against P3's constraints ([`violations`]); a failed solve or a rejected iterate
///    ends the loop with [`PlanStatus::SolverFailed`], the last feasible iterate kept.
///
/// Infeasibility and solver trouble are data in the [`Plan`], never panics or errors.
/// `Plan.waypoints` has K+1 points (slot times k·Δt), except when no graph path exists at
/// all (start or goal blocked, goal out of reach), when it is empty.
pub fn plan(problem: &Problem, model: &SnrModel, opts: &PlanOptions) -> Plan {
    let r_min = problem.mission.rate_min_bps;
    let mut result = Plan {
        feasible: false,
        initial: None,
        status: PlanStatus::Infeasible,
        message: String::new(),
        iterations: Vec::new(),
        waypoints: Vec::new(),
        me_path: None,
        mr_path: None,
        energy_j: 0.0,
        avg_rate_bps_model: 0.0,
        avg_rate_bps_map: 0.0,
    };
    let mut g = match graph::TimeGraph::build(problem) {
        Ok(g) => g,
        Err(e) => {
            result.message = format!("no initial path: {e}");
            return result;
        }
    };
    let coarse_note = if g.resolution_m > problem.planner.graph_resolution_m * (1.0 + 1e-12) {
        format!(
            " (graph grid coarsened from {} m to {:.3} m to keep the neighbour lists under {:.0e} entries)",
            problem.planner.graph_resolution_m,
            g.resolution_m,
            graph::MAX_EDGE_ENTRIES
        )
    } else {
        String::new()
    };
    let me = g.min_energy(problem);
    if me.is_none() {
        result.message = "no initial path: the goal cannot be reached from the start within \
                          K slots on the time-expanded graph"
            .into();
        return result;
    }
    let me_rate = me
        .as_ref()
        .map(|p| model_average_rate_bps(problem, model, p));
    result.me_path = me.clone();
    let mut start: Option<(Initial, Vec<Vec2>)> = None;
    let mut best: Option<(f64, Vec<Vec2>)> = None;
    if let (Some(p), Some(r)) = (me, me_rate) {
        if r >= r_min {
            start = Some((Initial::Me, p));
        } else {
            best = Some((r, p));
        }
    }
    if start.is_none() {
        let node_rate = node_map_rates(problem, &g.nodes);
        let mr = g.max_rate(&node_rate);
        result.mr_path = mr.clone();
        if let Some(p) = mr {
            let r = model_average_rate_bps(problem, model, &p);
            if r >= r_min {
                start = Some((Initial::Mr, p));
            } else if best.as_ref().is_none_or(|(b, _)| r > *b) {
                best = Some((r, p));
            }
        }
    }
    let Some((initial, q0)) = start else {
        let (rate, path) = best.unwrap_or((0.0, Vec::new()));
        result.message = format!(
            "infeasible: no initial path meets r_min = {:.3} Gbit/s by the fitted model; \
             the best found averages {:.3} Gbit/s",
            r_min / 1e9,
            rate / 1e9
        ) + &coarse_note;
        if !path.is_empty() {
            let it = iterate(problem, model, path, 0.0);
            result.energy_j = it.energy_j;
            result.avg_rate_bps_model = it.avg_rate_bps;
            result.avg_rate_bps_map = map_average_rate_bps(problem, &it.waypoints);
            result.waypoints = it.waypoints.clone();
            result.iterations.push(it);
        }
        return result;
    };
    result.feasible = true;
    result.initial = Some(initial);
    result.iterations.push(iterate(problem, model, q0, 0.0));
    let (status, message) = sco_loop(problem, model, opts, &mut result.iterations);
    result.status = status;
    result.message = message + &coarse_note;
    let last = result
        .iterations
        .last()
        .expect("the initial iterate was pushed above");
    result.waypoints = last.waypoints.clone();
    result.energy_j = last.energy_j;
    result.avg_rate_bps_model = last.avg_rate_bps;
    result.avg_rate_bps_map = map_average_rate_bps(problem, &result.waypoints);
    result
}

/// Algorithm 1's SCO loop from `iters[0]`, appending accepted iterates.
fn sco_loop(
    problem: &Problem,
    model: &SnrModel,
    opts: &PlanOptions,
    iters: &mut Vec<Iterate>,
) -> (PlanStatus, String) {
    let k = problem.mission.timeslots;
    let max_it = problem.planner.max_iterations;
    let tol = problem.planner.tolerance;
    let trust = opts
        .solver
        .trust_region_m
        .unwrap_or(problem.planner.trust_region_m);
    if k < 2 {
        return (
            PlanStatus::Converged,
            "K = 1: the straight start-goal segment is the only path".into(),
        );
    }
    for j in 1..=max_it {
        let prev = &iters[iters.len() - 1];
        let sol = sco::solve_p4_with(
            problem,
            model,
            &prev.waypoints,
            opts.obstacles,
            trust,
            opts.solver.max_iter,
        );
        let accepted = matches!(sol.status, clarabel::solver::SolverStatus::Solved)
            || matches!(sol.status, clarabel::solver::SolverStatus::AlmostSolved);
        if !accepted || sol.waypoints.is_empty() {
            return (
                PlanStatus::SolverFailed,
                format!(
                    "P4 at iteration {j}: clarabel returned {:?}; kept iterate {}",
                    sol.status,
                    iters.len() - 1
                ),
            );
        }
        let v = violations(problem, model, &sol.waypoints, opts.obstacles);
        if !v.is_empty() {
            return (
                PlanStatus::SolverFailed,
                format!(
                    "P4 at iteration {j} ({:?}) gave an iterate that breaks P3 ({}); kept \
                     iterate {}",
                    sol.status,
                    v.join("; "),
                    iters.len() - 1
                ),
            );
        }
        let e_prev = prev.energy_j;
        let it = iterate(problem, model, sol.waypoints, sol.solve_ms);
        let e_new = it.energy_j;
        iters.push(it);
        let rel = (e_new - e_prev).abs() / e_prev.abs().max(f64::MIN_POSITIVE);
        if rel <= tol {
            return (
                PlanStatus::Converged,
                format!("converged after {j} iteration(s): |ΔE|/E = {rel:.2e} ≤ {tol}"),
            );
        }
    }
    (
        PlanStatus::MaxIterations,
        format!("stopped at N_it = {max_it} iterations without meeting the tolerance {tol}"),
    )
}

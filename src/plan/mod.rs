//! The QoS-constrained trajectory planner (paper §III.B–IV): initial paths on a time-expanded
//! graph (ME, MR), then Algorithm 1 (SCO), each convex subproblem P4 solved by clarabel.

use serde::{Deserialize, Serialize};

use crate::geometry::Vec2;
use crate::rate_model::RateModelKind;
use crate::rate_model::SnrModel;

pub mod accel;
pub mod average;
pub mod chance;
pub mod graph;
pub mod problem;
pub mod promise;
pub mod sco;

pub use average::{PathAverage, PathRate, Sampling};
pub use problem::Problem;
pub use promise::{Promise, RateModel};

impl From<&SnrModel> for Promise {
    fn from(m: &SnrModel) -> Promise {
        Promise::paper(*m)
    }
}

impl From<SnrModel> for Promise {
    fn from(m: SnrModel) -> Promise {
        Promise::paper(m)
    }
}

impl From<&Promise> for Promise {
    fn from(p: &Promise) -> Promise {
        *p
    }
}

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

/// The energy the planner minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EnergyModelKind {
    /// Eq. en_mot plus the copper loss of the reference's velocity changes ([`accel`]): what
    /// the simulated drive spends.
    #[default]
    Drive,
    /// Eq. en_mot alone, the paper's.
    Paper,
}

impl EnergyModelKind {
    /// `drive` or `paper`.
    pub fn name(self) -> &'static str {
        match self {
            EnergyModelKind::Drive => "drive",
            EnergyModelKind::Paper => "paper",
        }
    }
}

/// Which initial paths Algorithm 1 starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Starts {
    /// ME, the Lagrangian DP and MR on the node rates of the model in force; SCO from each
    /// feasible one, the cheapest result wins.
    #[default]
    Multi,
    /// The paper's rule: ME if it meets r_min by the model, else MR (on the exact map's node
    /// rates), else infeasible.
    Paper,
}

/// Planner options beyond the world file.
#[derive(Debug, Clone, Default)]
pub struct PlanOptions {
    /// Obstacle linearisation.
    pub obstacles: ObstacleMode,
    /// The rate model promised on (`--rate-model`).
    pub rate_model: RateModelKind,
    /// The initial paths (`--starts`).
    pub starts: Starts,
    /// The energy minimised (`--energy-model`).
    pub energy_model: EnergyModelKind,
    /// The chance constraint P(episode average ≥ r_min) ≥ P ([`chance`]), when set.
    pub chance_confidence: Option<crate::stats::Confidence>,
    /// Solver limits and fault injection, for diagnostics and tests (defaults: none).
    pub solver: SolverOverrides,
}

impl PlanOptions {
    /// The paper's planner: its fitted rate model, its ME-else-MR starts and eq. en_mot.
    pub fn paper() -> PlanOptions {
        PlanOptions {
            rate_model: RateModelKind::Paper,
            starts: Starts::Paper,
            energy_model: EnergyModelKind::Paper,
            ..PlanOptions::default()
        }
    }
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
    /// The Lagrangian DP: least Σ energy − λ·Σ rate, λ the smallest that meets r_min.
    #[serde(rename = "Lagrangian")]
    Lagrangian,
}

impl Initial {
    /// `ME`, `MR` or `Lagrangian`.
    pub fn name(self) -> &'static str {
        match self {
            Initial::Me => "ME",
            Initial::Mr => "MR",
            Initial::Lagrangian => "Lagrangian",
        }
    }
}

/// What became of one initial path.
#[derive(Debug, Clone, Serialize)]
pub struct StartReport {
    /// The initial path.
    pub initial: Initial,
    /// Energy of the initial path (J).
    pub initial_energy_j: f64,
    /// Its promised average rate (bit/s).
    pub initial_avg_rate_bps: f64,
    /// Whether it meets r_min by the promise (only feasible starts are optimised).
    pub feasible: bool,
    /// Energy after SCO (J; the initial energy when not optimised).
    pub energy_j: f64,
    /// SCO iterations run.
    pub iterations: usize,
    /// How SCO ended (`None` when not optimised).
    pub status: Option<PlanStatus>,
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
    /// Average rate of the iterate on the exact mean map, with the promise's samples and
    /// average (bit/s): equal to `avg_rate_bps` for the LOS-aware promise.
    pub avg_rate_bps_map: f64,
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
    /// Average rate of the final waypoints on the exact mean map, with the promise's samples
    /// and average (bit/s; for the paper's promise, eq. avg_rate at the waypoints).
    pub avg_rate_bps_map: f64,
    /// The trapezoid average of the exact-map rate at the waypoints (bit/s).
    pub avg_rate_bps_map_waypoints: f64,
    /// The time average of the exact-map rate along the straight segments, (1/(KΔt))·∫ r dt
    /// ([`promise::INTEGRAL_SUBSAMPLES`] sub-intervals per segment; bit/s).
    pub avg_rate_bps_map_integral: f64,
    /// The promise planned on ([`Promise::describe`]).
    pub promise: String,
    /// Every initial path tried, in the order ME, Lagrangian, MR.
    pub starts: Vec<StartReport>,
    /// When infeasible: the best promised average of any graph walk found (bit/s), below r_min.
    pub rate_bound_bps: Option<f64>,
    /// Time to build the graph and find the initial paths (ms).
    pub graph_ms: f64,
    /// Time of the SCO runs (ms, wall clock; parallel starts overlap).
    pub sco_ms: f64,
}

/// True when `waypoints` meet `problem`'s r_min by `promise` and, with the chance constraint,
/// by its chance value E A − z·σ_A ("meets r_min": the promise first, the dearer chance value
/// only if the promise holds). An r_min ≤ 0 is met by any path.
pub fn meets_rate_min(
    problem: &Problem,
    promise: &Promise,
    chance: Option<&chance::Chance>,
    waypoints: &[Vec2],
) -> bool {
    let r_min = problem.mission.rate_min_bps;
    r_min <= 0.0
        || PathAverage::promised(problem, promise).bps(waypoints) >= r_min
            && chance
                .is_none_or(|ch| sco::chance_rate_bps(problem, promise, ch, waypoints) >= r_min)
}

impl Plan {
    /// No plan yet: infeasible, no waypoints, no figures, on `promise`.
    fn nothing(promise: &Promise) -> Plan {
        Plan {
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
            avg_rate_bps_map_waypoints: 0.0,
            avg_rate_bps_map_integral: 0.0,
            promise: promise.describe(),
            starts: Vec::new(),
            rate_bound_bps: None,
            graph_ms: 0.0,
            sco_ms: 0.0,
        }
    }
}

/// Bisections of the Lagrangian multiplier λ after bracketing: the start only has to be
/// feasible and cheap, SCO refines it; each bisection is one DP over the graph (~10 ms).
pub const LAGRANGIAN_BISECTIONS: usize = 4;

/// Relative tolerance of the post-solve checks (solver accuracy is ~1e-8).
pub const CHECK_REL_TOL: f64 = 1e-6;

/// Every way `waypoints` violates P3's constraints (empty when feasible), with the relative
/// tolerance [`CHECK_REL_TOL`]: K+1 points, the fixed ends (Con_Traj), D_max (Con_Dist),
/// r̄* ≥ r_min by the fitted model (con_Rate3), the room, and Con_Ob at every waypoint (and, in
/// [`ObstacleMode::Segments`], along every segment, exactly).
pub fn violations(
    problem: &Problem,
    promise: impl Into<Promise>,
    waypoints: &[Vec2],
    mode: ObstacleMode,
) -> Vec<String> {
    let promise = promise.into();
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
    let rate = PathAverage::promised(problem, &promise).bps(waypoints);
    let r_min = problem.mission.rate_min_bps;
    if rate < r_min * (1.0 - CHECK_REL_TOL) {
        out.push(format!(
            "promised average rate {:.6} Gbit/s < r_min = {:.6} Gbit/s",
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

fn iterate(problem: &Problem, promise: &Promise, waypoints: Vec<Vec2>, solve_ms: f64) -> Iterate {
    Iterate {
        energy_j: problem.path_energy_j(&waypoints),
        avg_rate_bps: PathAverage::promised(problem, promise).bps(&waypoints),
        avg_rate_bps_map: PathAverage::new(
            PathRate::MeanMap(&problem.env),
            Sampling::LikePromise(promise),
        )
        .bps(&waypoints),
        solve_ms,
        waypoints,
    }
}

/// Milliseconds since `t`.
fn ms(t: std::time::Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Plans a trajectory for `problem` on the rate promise `promise` (a [`Promise`], or a fitted
/// [`SnrModel`] for the paper's): problem P3 by Algorithm 1.
///
/// 1. Initial solutions on the time-expanded graph ([`graph::TimeGraph`]).
///    - [`Starts::Paper`]: ME (least energy, eq. en_mot) and, if ME misses r_min by the
///      promise, MR (largest summed exact mean map rate at the graph nodes). Neither meeting
///      r_min gives [`PlanStatus::Infeasible`] with the best path and rate found.
///    - [`Starts::Multi`]: ME, the Lagrangian DP (least Σ energy − λ·Σ rate, λ the smallest
///      whose walk meets r_min) and MR, all on the node rates of the promise's own model.
///      SCO runs from every feasible one (in parallel) and the cheapest result is the plan.
///      When none is feasible, MR — the walk of largest summed node rate by that model, the
///      best any graph walk can promise at the waypoints — is below r_min: the plan is
///      [`PlanStatus::Infeasible`] with that bound ([`Plan::rate_bound_bps`]).
/// 2. SCO: P4 ([`sco::solve_p4`]) around the previous iterate until
///    |E_j − E_{j−1}|/E_{j−1} ≤ ε (DESIGN §3.6) or N_it iterations. Every new iterate is
///    checked against P3's constraints ([`violations`]); a failed solve or a rejected iterate
///    ends the loop with [`PlanStatus::SolverFailed`], the last feasible iterate kept.
///
/// Infeasibility and solver trouble are data in the [`Plan`], never panics or errors.
/// `Plan.waypoints` has K+1 points (slot times k·Δt), except when no graph path exists at
/// all (start or goal blocked, goal out of reach), when it is empty.
pub fn plan(problem: &Problem, promise: impl Into<Promise>, opts: &PlanOptions) -> Plan {
    let problem = &*problem.with_energy_model(opts.energy_model);
    let promise = promise.into();
    let t_graph = std::time::Instant::now();
    let r_min = problem.mission.rate_min_bps;
    let mut result = Plan::nothing(&promise);
    let mut g = match graph::TimeGraph::build(problem) {
        Ok(g) => g,
        Err(e) => {
            result.message = format!("no initial path: {e}");
            result.graph_ms = ms(t_graph);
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
    let Some(me) = g.min_energy(problem) else {
        result.message = "no initial path: the goal cannot be reached from the start within \
                          K slots on the time-expanded graph"
            .into();
        result.graph_ms = ms(t_graph);
        return result;
    };
    let chance = opts
        .chance_confidence
        .map(|pc| chance::Chance::for_problem(problem, pc.get()));
    // The promised rate of a path; with the chance constraint, the smaller of the promise
    // and the chance value (E A − z·σ_A), so that "≥ r_min" means both hold.
    let rate_of = |p: &[Vec2]| {
        let r = PathAverage::promised(problem, &promise).bps(p);
        match &chance {
            Some(ch) => r.min(sco::chance_rate_bps(problem, &promise, ch, p)),
            None => r,
        }
    };
    let energy_of = |p: &[Vec2]| problem.path_energy_j(p);
    // "Meets r_min": the promise first, the (dearer) chance value only if the promise holds.
    let meets = |p: &[Vec2]| meets_rate_min(problem, &promise, chance.as_ref(), p);
    result.me_path = Some(me.clone());
    // The candidate starts, in the order ME, Lagrangian, MR: (initial, path, promised rate).
    let mut candidates: Vec<(Initial, Vec<Vec2>, f64)> = Vec::new();
    // SCO runs already made while the initial paths were searched: (candidate, run).
    type Run = (Vec<Iterate>, PlanStatus, String);
    let mut early: Vec<(usize, Run)> = Vec::new();
    // A polish already made (of MR's run), with its candidate.
    let mut early_polish: Option<(usize, Polished)> = None;
    let (mut early_sco_ms, mut lagrangian_ms) = (0.0, 0.0);
    let me_rate = rate_of(&me);
    candidates.push((Initial::Me, me, me_rate));
    match opts.starts {
        Starts::Paper => {
            if me_rate < r_min {
                let node_rate = node_map_rates(problem, &g.nodes);
                if let Some(p) = g.max_rate(&node_rate) {
                    result.mr_path = Some(p.clone());
                    let r = rate_of(&p);
                    candidates.push((Initial::Mr, p, r));
                }
            }
        }
        Starts::Multi => {
            if me_rate < r_min {
                let node_rate = promise.node_rates(problem, &g.nodes);
                // MR first (one DP, cached for the Lagrangian search), then the Lagrangian
                // search and SCO from MR at once on two threads: the search's DPs are the
                // planner's longest serial stage. The same runs as one after the other.
                let mr = g.max_rate(&node_rate);
                let mr_rate = mr.as_ref().map(|p| rate_of(p));
                let sco_from = |p: &[Vec2]| {
                    let mut iters = vec![iterate(problem, &promise, p.to_vec(), 0.0)];
                    let (status, message) =
                        sco_loop(problem, &promise, opts, chance.as_ref(), None, &mut iters);
                    (iters, status, message)
                };
                let t_sco = std::time::Instant::now();
                // The search runs even when MR misses r_min: MR maximises the node rates, not
                // the promise along the path (sub-samples on the blended reference), so a
                // Lagrangian walk can meet r_min where MR does not (a replan's fallback does,
                // when the budget left is tight).
                let (lag, mr_run) = rayon::join(
                    || {
                        let t = std::time::Instant::now();
                        let found = g.lagrangian_start(
                            problem,
                            &node_rate,
                            |p| meets(p),
                            LAGRANGIAN_BISECTIONS,
                        );
                        let search_ms = ms(t);
                        let found = found.map(|(p, _lambda)| {
                            let r = rate_of(&p);
                            let run = (r >= r_min).then(|| sco_from(&p));
                            (p, r, run)
                        });
                        (found, search_ms)
                    },
                    // MR's run usually ends before the search's: its polish (below) is
                    // computed on this thread while the other still runs, and used if MR
                    // wins. The same computation as after the choice, so the plan is the same.
                    || match (&mr, mr_rate) {
                        (Some(p), Some(r)) if r >= r_min => {
                            let run = sco_from(p);
                            let polished = (run.1 == PlanStatus::Converged)
                                .then(|| polish(problem, &promise, opts, chance.as_ref(), &run.0));
                            Some((run, polished))
                        }
                        _ => None,
                    },
                );
                early_sco_ms = ms(t_sco);
                let (lag, search_ms) = lag;
                lagrangian_ms = search_ms;
                if let Some((p, r, run)) = lag {
                    candidates.push((Initial::Lagrangian, p, r));
                    if let Some(run) = run {
                        early.push((candidates.len() - 1, run));
                    }
                }
                if let (Some(p), Some(r)) = (mr, mr_rate) {
                    result.mr_path = Some(p.clone());
                    candidates.push((Initial::Mr, p, r));
                    if let Some((run, polished)) = mr_run {
                        early.push((candidates.len() - 1, run));
                        early_polish = polished.map(|x| (candidates.len() - 1, x));
                    }
                }
            }
        }
    }
    // With the overlapped stages, the graph's share is up to the Lagrangian search's end.
    result.graph_ms = ms(t_graph) - early_sco_ms + lagrangian_ms;
    for (initial, p, r) in &candidates {
        let e = energy_of(p);
        result.starts.push(StartReport {
            initial: *initial,
            initial_energy_j: e,
            initial_avg_rate_bps: *r,
            feasible: *r >= r_min,
            energy_j: e,
            iterations: 0,
            status: None,
        });
    }
    // The paper's rule optimises one start: ME if feasible, else MR. Multi optimises all the
    // feasible ones.
    let chosen: Vec<usize> = match opts.starts {
        Starts::Paper => candidates
            .iter()
            .position(|(_, _, r)| *r >= r_min)
            .into_iter()
            .collect(),
        Starts::Multi => (0..candidates.len())
            .filter(|&i| candidates[i].2 >= r_min)
            .collect(),
    };
    if chosen.is_empty() {
        // The best path found: the one of largest promised rate.
        let best = candidates
            .iter()
            .enumerate()
            .fold(None::<usize>, |b, (i, c)| match b {
                Some(j) if candidates[j].2 >= c.2 => Some(j),
                _ => Some(i),
            });
        let (rate, path) = best.map_or((0.0, Vec::new()), |i| {
            (candidates[i].2, candidates[i].1.clone())
        });
        let bound = match opts.starts {
            Starts::Multi => result
                .starts
                .iter()
                .find(|s| s.initial == Initial::Mr)
                .map(|s| s.initial_avg_rate_bps),
            Starts::Paper => None,
        };
        result.rate_bound_bps = bound;
        result.message = match bound {
            Some(b) => format!(
                "infeasible: r_min = {:.3} Gbit/s is above what any walk of the time-expanded \
                 graph promises ({}): the largest summed node rate (MR) averages {:.3} Gbit/s",
                r_min / 1e9,
                promise.describe(),
                b / 1e9
            ),
            None => format!(
                "infeasible: no initial path meets r_min = {:.3} Gbit/s by the {} promise; \
                 the best found averages {:.3} Gbit/s",
                r_min / 1e9,
                promise.kind().name(),
                rate / 1e9
            ),
        } + &coarse_note;
        if !path.is_empty() {
            let it = iterate(problem, &promise, path, 0.0);
            fill_final(&mut result, problem, &promise, &it);
            result.iterations.push(it);
        }
        return result;
    }
    let t_sco = std::time::Instant::now();
    let runs: Vec<(usize, Vec<Iterate>, PlanStatus, String)> = {
        use rayon::prelude::*;
        let mut early: Vec<Option<Run>> = {
            let mut v: Vec<Option<Run>> = vec![None; candidates.len()];
            for (i, run) in early {
                v[i] = Some(run);
            }
            v
        };
        let done: Vec<Option<Run>> = chosen.iter().map(|&i| early[i].take()).collect();
        chosen
            .par_iter()
            .zip(done)
            .map(|(&i, done)| {
                let (iters, status, message) = done.unwrap_or_else(|| {
                    let mut iters = vec![iterate(problem, &promise, candidates[i].1.clone(), 0.0)];
                    let (status, message) =
                        sco_loop(problem, &promise, opts, chance.as_ref(), None, &mut iters);
                    (iters, status, message)
                });
                (i, iters, status, message)
            })
            .collect()
    };
    result.sco_ms = ms(t_sco) + early_sco_ms - lagrangian_ms;
    // The cheapest final iterate wins; ties go to the earlier start (ME, Lagrangian, MR).
    let mut win = 0;
    for (j, (i, iters, status, _)) in runs.iter().enumerate() {
        let last = iters.last().expect("the initial iterate is there");
        let s = &mut result.starts[*i];
        s.energy_j = last.energy_j;
        s.iterations = iters.len() - 1;
        s.status = Some(status.clone());
        let best = runs[win].1.last().expect("the initial iterate is there");
        if last.energy_j < best.energy_j {
            win = j;
        }
    }
    let (i, mut iters, mut status, mut message) =
        runs.into_iter().nth(win).expect("one run at least");
    // Multi-start polishes the winner: SCO goes on from it until |ΔE|/E ≤ ε/10 (or N_it in
    // all), since several starts end within ε of each other and the stopping rule, not the
    // optimum, then decides which wins. The paper's rule (one start) stops at ε as written.
    if opts.starts == Starts::Multi && status == PlanStatus::Converged {
        let (polished, st, msg, polish_ms) = match early_polish.take() {
            Some((c, done)) if c == i => done,
            _ => polish(problem, &promise, opts, chance.as_ref(), &iters),
        };
        result.sco_ms += polish_ms;
        if polished.len() > iters.len() {
            status = st;
            message = format!("{message}; polished: {msg}");
        }
        iters = polished;
        let s = &mut result.starts[i];
        s.energy_j = iters.last().expect("kept").energy_j;
        s.iterations = iters.len() - 1;
    }
    result.feasible = true;
    result.initial = Some(candidates[i].0);
    result.iterations = iters;
    result.status = status;
    result.message = message + &coarse_note;
    let last = result
        .iterations
        .last()
        .expect("the initial iterate was pushed above")
        .clone();
    fill_final(&mut result, problem, &promise, &last);
    result
}

/// Re-solves `problem` (the remaining slots of an episode, [`Problem::remaining`]) warm-started
/// from `warm`, the plan in force from the robot's true position on (`warm[0]` is the start,
/// K' + 1 points): Algorithm 1's SCO from `warm` at tolerance ε, with the rate model, obstacle
/// mode and chance constraint of `opts`. P4 needs no feasible start: its tangent rows make
/// the first iterate meet r_min' whenever P4 is solvable within the trust region of `warm`.
/// When it is not (the budget left is out of reach of small moves, or `warm` has the wrong
/// length), the whole planner runs on `problem` ([`plan`]), whose result is then feasible or
/// the best path it found. `chance` is the constraint of `opts.chance_confidence`, built once
/// by the caller ([`chance::Chance::for_problem`]) since an episode replans many times.
pub fn replan(
    problem: &Problem,
    promise: impl Into<Promise>,
    opts: &PlanOptions,
    chance: Option<&chance::Chance>,
    warm: &[Vec2],
) -> Plan {
    let problem = &*problem.with_energy_model(opts.energy_model);
    let promise = promise.into();
    let k = problem.mission.timeslots;
    let warm_ok = warm.len() == k + 1
        && (warm[0] - problem.robot.start_m).norm() <= 1e-9
        && (warm[k] - problem.robot.goal_m).norm() <= 1e-9;
    let mut why = String::from("the warm start does not fit the problem");
    if warm_ok {
        let t_sco = std::time::Instant::now();
        let mut iters = vec![iterate(problem, &promise, warm.to_vec(), 0.0)];
        let (status, message) = sco_loop(problem, &promise, opts, chance, None, &mut iters);
        let last = iters.last().expect("the warm start is there").clone();
        let r_min = problem.mission.rate_min_bps;
        let meets = last.avg_rate_bps >= r_min * (1.0 - CHECK_REL_TOL)
            && chance.is_none_or(|ch| {
                sco::chance_rate_bps(problem, &promise, ch, &last.waypoints)
                    >= r_min * (1.0 - CHECK_REL_TOL)
            });
        // Every iterate after the first passed `violations` in `sco_loop`; the warm start
        // itself is checked here.
        if meets
            && (iters.len() > 1 || violations(problem, promise, warm, opts.obstacles).is_empty())
        {
            let mut result = Plan {
                feasible: true,
                status,
                message: format!("warm start: {message}"),
                sco_ms: ms(t_sco),
                ..Plan::nothing(&promise)
            };
            fill_final(&mut result, problem, &promise, &last);
            result.iterations = iters;
            return result;
        }
        why = format!(
            "{:?}: {message}; promised {:.4} Gbit/s for {:.4}",
            status,
            last.avg_rate_bps / 1e9,
            r_min / 1e9
        );
    }
    let mut p = plan(problem, promise, opts);
    p.message = format!("warm start failed ({why}), planned afresh: {}", p.message);
    p
}

/// Sets the plan's final waypoints and figures from iterate `it`.
fn fill_final(result: &mut Plan, problem: &Problem, promise: &Promise, it: &Iterate) {
    result.waypoints = it.waypoints.clone();
    result.energy_j = it.energy_j;
    result.avg_rate_bps_model = it.avg_rate_bps;
    let map = PathRate::MeanMap(&problem.env);
    result.avg_rate_bps_map = match promise.model {
        // The paper's figure, bit for bit: eq. avg_rate of the exact map at the waypoints.
        RateModel::Fitted(_) => PathAverage::new(map, Sampling::Waypoints).bps(&it.waypoints),
        RateModel::Classes(_) => it.avg_rate_bps_map,
    };
    let time_integral = |subsamples| {
        PathAverage::new(
            map,
            Sampling::TimeIntegral {
                along: promise,
                subsamples,
            },
        )
        .bps(&it.waypoints)
    };
    result.avg_rate_bps_map_waypoints = time_integral(1);
    result.avg_rate_bps_map_integral = time_integral(promise::INTEGRAL_SUBSAMPLES);
}

/// A polished run: its iterates, the polish's status and message, and its time (ms).
type Polished = (Vec<Iterate>, PlanStatus, String, f64);

/// Multi-start polishes the winner: SCO goes on from `iters` until |ΔE|/E ≤ ε/10 (or N_it in
/// all), since several starts end within ε of each other and the stopping rule, not the
/// optimum, then decides which wins. (The paper's rule, one start, stops at ε as written.)
/// At a converged point P4 may return the same path up to the solver's accuracy (~1e-8), a
/// hair dearer: the polish never keeps a dearer iterate, and returns `iters` unchanged then.
fn polish(
    problem: &Problem,
    promise: &Promise,
    opts: &PlanOptions,
    chance: Option<&chance::Chance>,
    iters: &[Iterate],
) -> Polished {
    let t = std::time::Instant::now();
    let mut out = iters.to_vec();
    let before = out.len();
    let (st, msg) = sco_loop(
        problem,
        promise,
        opts,
        chance,
        Some(problem.planner.tolerance / 10.0),
        &mut out,
    );
    if out.len() > before && out[out.len() - 1].energy_j > out[before - 1].energy_j {
        out.truncate(before);
    }
    (out, st, msg, ms(t))
}

/// Algorithm 1's SCO loop from `iters[0]`, appending accepted iterates.
fn sco_loop(
    problem: &Problem,
    promise: &Promise,
    opts: &PlanOptions,
    chance: Option<&chance::Chance>,
    tolerance: Option<f64>,
    iters: &mut Vec<Iterate>,
) -> (PlanStatus, String) {
    let k = problem.mission.timeslots;
    let max_it = problem.planner.max_iterations;
    let tol = tolerance.unwrap_or(problem.planner.tolerance);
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
    let r_min = problem.mission.rate_min_bps;
    for j in iters.len()..=max_it {
        let prev = &iters[iters.len() - 1];
        // With the chance constraint, whose σ term is linearised only to first order
        // (plan::chance), an iterate whose exact chance value slips below r_min is retried
        // with half the trust region (at most 4 times), then the last iterate is kept.
        let mut t_j = trust;
        let mut halvings = 0;
        let sol = loop {
            let sol = sco::solve_p4_with(
                problem,
                promise,
                &prev.waypoints,
                opts.obstacles,
                t_j,
                opts.solver.max_iter,
                chance,
            );
            let Some(ch) = chance else { break sol };
            if sol.waypoints.is_empty()
                || sco::chance_rate_bps(problem, promise, ch, &sol.waypoints)
                    >= r_min * (1.0 - CHECK_REL_TOL)
            {
                break sol;
            }
            if halvings == 4 {
                return (
                    PlanStatus::Converged,
                    format!(
                        "stopped at iteration {j}: the chance constraint's linearisation \
                         overshot at every trust region down to {t_j:.3} m; kept iterate {}",
                        iters.len() - 1
                    ),
                );
            }
            halvings += 1;
            t_j *= 0.5;
        };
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
        let v = violations(problem, promise, &sol.waypoints, opts.obstacles);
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
        let it = iterate(problem, promise, sol.waypoints, sol.solve_ms);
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

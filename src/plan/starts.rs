//! The initial paths of Algorithm 1 on the time-expanded graph: ME, then (when ME misses
//! r_min) MR for the paper's rule, or the Lagrangian DP and MR in parallel for
//! [`Starts::Multi`], with the SCO runs already made from them while the search ran.

use super::graph::{self, TimeGraph};
use super::planner::{Planner, Polished, Run};
use super::spare::SpareCall;
use super::{ms, Initial, Problem, Starts};
use crate::cancel::CancelToken;
use crate::geometry::Vec2;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;

/// Bisections of the Lagrangian multiplier λ after bracketing: the start only has to be
/// feasible and cheap, SCO refines it; each bisection is one DP over the graph.
pub const LAGRANGIAN_BISECTIONS: usize = 4;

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

/// The final path of a run and its polish (when made): the plan's path if the run wins.
fn final_path((run, polished): &(Run, Option<Polished>)) -> &[Vec2] {
    let iters = polished.as_ref().map_or(&run.0, |p| &p.0);
    &iters
        .last()
        .expect("a run keeps its initial iterate")
        .waypoints
}

/// Whether ME is likely to miss r_min, so that MR is worth finding beside it
/// ([`graph_start`]): the promise of the straight walk from the start to the goal in K equal
/// slots (obstacles ignored) is below r_min. ME follows that line where the obstacles allow,
/// so its promise is usually close (0.5445 against ME's 0.5514 Gbit/s on the paper world). A
/// guess that only decides what runs beside ME: a wrong one costs time, never a different
/// plan. It reads the promise only, not the chance value the planner also judges ME by: where
/// the promise holds and the chance value does not, MR runs after ME, as it did before.
fn me_likely_misses(problem: &Problem, promise: &super::Promise) -> bool {
    let k = problem.mission.timeslots;
    let (s, g) = (problem.robot.start_m, problem.robot.goal_m);
    let straight: Vec<Vec2> = (0..=k)
        .map(|i| s + (g - s) * (i as f64 / k.max(1) as f64))
        .collect();
    super::PathAverage::promised(problem, promise).bps(&straight) < problem.mission.rate_min_bps
}

/// The message of a plan cancelled before it had a path.
pub(super) const CANCELLED: &str = "cancelled while building the initial paths";

/// One initial path: which it is, its waypoints and its promised rate (bit/s; with the chance
/// constraint the smaller of the promise and the chance value).
pub(super) struct Candidate {
    pub initial: Initial,
    pub path: Vec<Vec2>,
    pub rate_bps: f64,
}

/// The graph, its grid note and ME, the first initial path: what every start search begins
/// with.
pub(super) struct GraphStart {
    pub graph: TimeGraph,
    /// Appended to the plan's message when the grid was coarsened (else empty).
    pub coarse_note: String,
    /// The ME path.
    pub me: Vec<Vec2>,
    /// ME's score, when judged beside MR's DP ([`graph_start`]).
    pub me_rate_bps: Option<f64>,
    /// The promise's node rates MR was found for beside ME, when ME missed r_min.
    pub node_rate: Option<Vec<f64>>,
}

/// Builds the time-expanded graph of `problem` and finds ME on it; `Err` says, for the plan's
/// message, why there is no initial path. With `multi` (the multi-start planner), MR on the
/// promise's node rates is found beside ME on the other core and given up once ME meets
/// r_min ([`TimeGraph::min_energy_beside_max_rate`]): the same walks as one after the other.
pub(super) fn graph_start(
    problem: &Problem,
    watch: &crate::cancel::Watch,
    multi: Option<&Planner<'_>>,
) -> Result<GraphStart, String> {
    watch.report(crate::cancel::Progress::stage("graph"));
    let mut g = TimeGraph::build(problem).map_err(|e| format!("no initial path: {e}"))?;
    g.set_cancel(watch.cancel.clone());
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
    let r_min = problem.mission.rate_min_bps;
    let multi = multi.filter(|pl| me_likely_misses(problem, pl.promise));
    let (me, me_rate_bps, node_rate) = match multi {
        Some(pl) => match g.min_energy_beside_max_rate(
            problem,
            |me| {
                let r = pl.rate_of(me);
                (r, r < r_min)
            },
            |nodes| pl.promise.node_rates(problem, nodes),
        ) {
            Some((me, r, rates)) => (Some(me), Some(r), rates),
            None => (None, None, None),
        },
        None => (g.min_energy(problem), None, None),
    };
    if watch.cancelled() {
        return Err(CANCELLED.into());
    }
    let Some(me) = me else {
        return Err(
            "no initial path: the goal cannot be reached from the start within \
                    K slots on the time-expanded graph"
                .into(),
        );
    };
    Ok(GraphStart {
        graph: g,
        coarse_note,
        me,
        me_rate_bps,
        node_rate,
    })
}

/// The initial paths found, in the order ME, Lagrangian, MR, and the SCO runs made while the
/// search ran (indices into `candidates`).
pub(super) struct InitialPaths {
    pub candidates: Vec<Candidate>,
    /// SCO runs already made: (candidate, run).
    pub early_runs: Vec<(usize, Run)>,
    /// Polishes already made (of the Lagrangian and MR runs, each while it could still win),
    /// with their candidates.
    pub early_polish: Vec<(usize, Polished)>,
    /// Wall-clock time of the SCO runs overlapped with the search (ms).
    pub early_sco_ms: f64,
    /// Wall-clock time of the Lagrangian search (ms).
    pub lagrangian_ms: f64,
}

impl InitialPaths {
    /// The path of the start `initial`, if found.
    pub fn path_of(&self, initial: Initial) -> Option<&Vec<Vec2>> {
        self.candidates
            .iter()
            .find(|c| c.initial == initial)
            .map(|c| &c.path)
    }
}

impl Planner<'_> {
    /// The initial paths from ME on `g` by the rule of `opts.starts`, with ME's score and the
    /// node rates MR was found for when [`graph_start`] made them.
    pub(super) fn initial_paths(
        &self,
        g: &mut TimeGraph,
        me: Vec<Vec2>,
        me_rate_bps: Option<f64>,
        node_rate: Option<Vec<f64>>,
    ) -> InitialPaths {
        self.opts
            .watch
            .report(crate::cancel::Progress::stage("initial paths"));
        let r_min = self.problem.mission.rate_min_bps;
        let me_rate = me_rate_bps.unwrap_or_else(|| self.rate_of(&me));
        let mut paths = InitialPaths {
            candidates: vec![Candidate {
                initial: Initial::Me,
                path: me,
                rate_bps: me_rate,
            }],
            early_runs: Vec::new(),
            early_polish: Vec::new(),
            early_sco_ms: 0.0,
            lagrangian_ms: 0.0,
        };
        if me_rate < r_min {
            match self.opts.starts {
                Starts::Paper => self.paper_mr(g, &mut paths),
                Starts::Multi => self.lagrangian_and_mr(g, &mut paths, node_rate),
            }
        }
        paths
    }

    /// The paper's second start: MR on the exact map's node rates.
    fn paper_mr(&self, g: &mut TimeGraph, paths: &mut InitialPaths) {
        let node_rate = node_map_rates(self.problem, &g.nodes);
        if let Some(p) = g.max_rate(&node_rate) {
            let r = self.rate_of(&p);
            paths.candidates.push(Candidate {
                initial: Initial::Mr,
                path: p,
                rate_bps: r,
            });
        }
    }

    /// SCO from `p`, its final energy published in `mine` where the run moved, and its polish
    /// computed ahead unless the other run has already ended so that this one cannot win
    /// (`beaten(mine, other)` on the two final energies): the same polish as after the
    /// choice, so the plan is the same whichever run ends first.
    fn sco_and_polish(
        &self,
        p: &[Vec2],
        mine: &OnceLock<f64>,
        beaten: impl Fn(f64, f64) -> bool,
        other: &OnceLock<f64>,
    ) -> (Run, Option<Polished>) {
        let run = self.sco_from(p);
        let last = run.0.last().map_or(f64::INFINITY, |it| it.energy_j);
        if run.0.len() > 1 {
            let _ = mine.set(last);
        }
        let lost = other.get().is_some_and(|&e| beaten(last, e));
        let polished = (run.1.polishable() && !lost).then(|| self.polish(&run.0));
        (run, polished)
    }

    /// This thread's part of [`Planner::lagrangian_and_mr`] has ended (`mine`), its run with
    /// the final path `path` (when it has a run). The first of the two to end runs the spare
    /// work on that path while the other still runs; the second, when its own result wins
    /// (`wins`, judged once the other's end is seen; a run that did not move publishes no final
    /// energy and is not judged to win, which costs only time) or the plan was cancelled,
    /// raises `futile`, and takes the pieces of the spare work the first has not begun
    /// (without a path).
    ///
    /// Only the Lagrangian run hands its path on. It is the likelier winner: its start is the
    /// least-λ hull walk that meets r_min, where MR buys its last bit/s at any price, and it
    /// won on every shipped world and claim row. Work on a path that loses is wasted and can
    /// outlast the other run (a P4 solve does not stop at `futile`), so where MR ends first
    /// (K = 30 on the paper world) its thread does only the spare work that needs no path.
    /// Which path is handed on changes only the timing, never the plan.
    fn ended(
        &self,
        mine: &AtomicBool,
        other: &AtomicBool,
        path: Option<&[Vec2]>,
        wins: impl Fn() -> bool,
        futile: &CancelToken,
    ) {
        mine.store(true, Ordering::SeqCst);
        let Some(spare) = self.spare else {
            return;
        };
        if !other.load(Ordering::SeqCst) {
            spare.run(SpareCall { path, futile });
        } else {
            // Judged now, after the other's end is seen: its final energy is set by then.
            if wins() || self.opts.watch.cancelled() {
                futile.cancel();
            }
            // The pieces the first has not begun, which need no path.
            spare.run(SpareCall { path: None, futile });
        }
    }

    /// The Lagrangian walk and MR on the node rates of the promise's model. MR first (one DP,
    /// cached for the Lagrangian search), then the Lagrangian search and SCO from MR at once
    /// on two threads: the search's DPs are the planner's longest serial stage. The same
    /// runs as one after the other. The thread whose work ends first runs the caller's spare
    /// work on its final path while the other's still runs ([`super::spare`]).
    fn lagrangian_and_mr(
        &self,
        g: &mut TimeGraph,
        paths: &mut InitialPaths,
        node_rate: Option<Vec<f64>>,
    ) {
        let r_min = self.problem.mission.rate_min_bps;
        let node_rate =
            node_rate.unwrap_or_else(|| self.promise.node_rates(self.problem, &g.nodes));
        let mr = g.max_rate(&node_rate);
        let mr_rate = mr.as_ref().map(|p| self.rate_of(p));
        let t_sco = std::time::Instant::now();
        // Each run's final energy once it is known, where the run moved (an iterate past the
        // start passed `violations`, so it is admissible): a polish computed ahead is only
        // worth it while its run can still win.
        let (lag_final, mr_final) = (OnceLock::<f64>::new(), OnceLock::<f64>::new());
        // Which of the two threads' work has ended: the first to end runs the spare work on
        // its path, which the second makes futile when its own run wins.
        let (lag_done, mr_done) = (AtomicBool::new(false), AtomicBool::new(false));
        let futile = CancelToken::new();
        // Whether a run's final energy, where both moved, wins: ties go to the Lagrangian.
        let lag_wins = || matches!((lag_final.get(), mr_final.get()), (Some(l), Some(m)) if l <= m);
        let mr_wins = || matches!((lag_final.get(), mr_final.get()), (Some(l), Some(m)) if m < l);
        // The search runs even when MR misses r_min: MR maximises the node rates, not the
        // promise along the path (sub-samples on the blended reference), so a Lagrangian walk
        // can meet r_min where MR does not (a replan's fallback does, when the budget left is
        // tight).
        let (lag, mr_run) = rayon::join(
            || {
                let t = std::time::Instant::now();
                let found = g.lagrangian_start(
                    self.problem,
                    &node_rate,
                    |p| self.meets(p),
                    LAGRANGIAN_BISECTIONS,
                );
                let search_ms = ms(t);
                let found = found.map(|(p, _lambda)| {
                    let r = self.rate_of(&p);
                    // MR wins only when strictly cheaper (ties go to the Lagrangian start).
                    let run = (r >= r_min)
                        .then(|| self.sco_and_polish(&p, &lag_final, |e, mr| mr < e, &mr_final));
                    (p, r, run)
                });
                let path = found
                    .as_ref()
                    .and_then(|(_, _, run)| run.as_ref().map(final_path));
                self.ended(&lag_done, &mr_done, path, lag_wins, &futile);
                (found, search_ms)
            },
            // MR's polish is computed on this thread while the other may still run, and used
            // if MR wins: the same computation as after the choice, so the plan is the same.
            // Where the Lagrangian run has already ended at most as dear (it wins ties), MR
            // cannot win and the polish is not computed.
            || {
                let run = match (&mr, mr_rate) {
                    (Some(p), Some(r)) if r >= r_min => {
                        Some(self.sco_and_polish(p, &mr_final, |e, lag| lag <= e, &lag_final))
                    }
                    _ => None,
                };
                // MR's path is not handed on: see `ended`.
                self.ended(&mr_done, &lag_done, None, mr_wins, &futile);
                run
            },
        );
        paths.early_sco_ms = ms(t_sco);
        let (lag, search_ms) = lag;
        paths.lagrangian_ms = search_ms;
        if let Some((p, r, run)) = lag {
            paths.candidates.push(Candidate {
                initial: Initial::Lagrangian,
                path: p,
                rate_bps: r,
            });
            if let Some((run, polished)) = run {
                let i = paths.candidates.len() - 1;
                paths.early_runs.push((i, run));
                paths.early_polish.extend(polished.map(|x| (i, x)));
            }
        }
        if let (Some(p), Some(r)) = (mr, mr_rate) {
            paths.candidates.push(Candidate {
                initial: Initial::Mr,
                path: p,
                rate_bps: r,
            });
            if let Some((run, polished)) = mr_run {
                let i = paths.candidates.len() - 1;
                paths.early_runs.push((i, run));
                paths.early_polish.extend(polished.map(|x| (i, x)));
            }
        }
    }
}

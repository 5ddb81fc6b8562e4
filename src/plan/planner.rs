//! The planner's entry points: [`plan`] (initial paths, Algorithm 1 from each chosen one, the
//! cheapest wins, polished) and [`replan`] (Algorithm 1 warm-started on the remaining slots).

use super::algorithm1::sco_loop;
use super::chance::Chance;
use super::spare::Spare;
use super::starts::{graph_start, Candidate, InitialPaths};
use super::{
    meets_rate_min, ms, sco, violations, Iterate, Plan, PlanOptions, PlanStatus, Problem, Promise,
    StartReport, Starts, CHECK_REL_TOL,
};
use crate::cancel::CancelToken;
use crate::geometry::Vec2;

/// One SCO run: its iterates (the start first), how it ended and why.
pub(super) type Run = (Vec<Iterate>, PlanStatus, String);

/// A polished run: its iterates, the polish's status and message, and its time (ms).
pub(super) type Polished = (Vec<Iterate>, PlanStatus, String, f64);

/// What every step of one planning run reads: the problem (with the energy model in force),
/// the promise, the options and the chance constraint of `opts.chance_confidence`.
#[derive(Clone, Copy)]
pub(super) struct Planner<'a> {
    pub problem: &'a Problem,
    pub promise: &'a Promise,
    pub opts: &'a PlanOptions,
    pub chance: Option<&'a Chance>,
    /// The caller's spare work, run by the multi-start's first run to end ([`Spare`]).
    pub spare: Option<&'a Spare<'a>>,
}

impl Planner<'_> {
    /// The promised rate of a path; with the chance constraint, the smaller of the promise
    /// and the chance value (E A − z·σ_A), so that "≥ r_min" means both hold.
    pub(super) fn rate_of(&self, p: &[Vec2]) -> f64 {
        let r = super::PathAverage::promised(self.problem, self.promise).bps(p);
        match self.chance {
            Some(ch) => r.min(sco::chance_rate_bps(self.problem, self.promise, ch, p)),
            None => r,
        }
    }

    /// "Meets r_min": the promise first, the (dearer) chance value only if the promise holds.
    pub(super) fn meets(&self, p: &[Vec2]) -> bool {
        meets_rate_min(self.problem, self.promise, self.chance, p)
    }

    /// Algorithm 1's SCO from `p` at the world's tolerance ε.
    pub(super) fn sco_from(&self, p: &[Vec2]) -> Run {
        let mut iters = vec![Iterate::new(self.problem, self.promise, p.to_vec(), 0.0)];
        let (status, message) = sco_loop(
            self.problem,
            self.promise,
            self.opts,
            self.chance,
            None,
            &mut iters,
        );
        (iters, status, message)
    }

    /// Multi-start polishes the winner: SCO goes on from `iters` until |ΔE|/E ≤ ε/10 (or N_it
    /// in all), since several starts end within ε of each other and the stopping rule, not
    /// the optimum, then decides which wins. (The paper's rule, one start, stops at ε as
    /// written.) At a converged point P4 may return the same path up to the solver's accuracy,
    /// a hair dearer: the polish never keeps a dearer iterate, and returns `iters` unchanged
    /// then.
    pub(super) fn polish(&self, iters: &[Iterate]) -> Polished {
        self.opts
            .watch
            .report(crate::cancel::Progress::stage("polish"));
        let t = std::time::Instant::now();
        let mut out = iters.to_vec();
        let before = out.len();
        let (st, msg) = sco_loop(
            self.problem,
            self.promise,
            self.opts,
            self.chance,
            Some(self.problem.planner.tolerance / 10.0),
            &mut out,
        );
        if out.len() > before && out[out.len() - 1].energy_j > out[before - 1].energy_j {
            out.truncate(before);
        }
        (out, st, msg, ms(t))
    }

    /// The starts SCO runs from: the paper's rule optimises one, ME if feasible, else MR;
    /// Multi optimises all the feasible ones (indices into `candidates`).
    fn chosen(&self, candidates: &[Candidate]) -> Vec<usize> {
        let r_min = self.problem.mission.rate_min_bps;
        match self.opts.starts {
            Starts::Paper => candidates
                .iter()
                .position(|c| c.rate_bps >= r_min)
                .into_iter()
                .collect(),
            Starts::Multi => (0..candidates.len())
                .filter(|&i| candidates[i].rate_bps >= r_min)
                .collect(),
        }
    }

    /// The plan when no start meets r_min. The rate certificate decides what is proven:
    /// below r_min the plan is [`PlanStatus::Infeasible`] with the best start; otherwise
    /// multi-start runs phase one from the best start ([`super::phase_one`]) and, when it
    /// reaches r_min, the energy SCO from there; else [`PlanStatus::NoFeasibleStart`] with the
    /// best path found. The paper's rule runs no phase one. Multi-start's phase one runs
    /// beside the certificate, and is stopped (its result dropped) once the certificate proves
    /// infeasibility.
    fn no_feasible_start(&self, mut result: Plan, paths: &InitialPaths, coarse_note: &str) -> Plan {
        let (problem, promise) = (self.problem, self.promise);
        let r_min = problem.mission.rate_min_bps;
        let candidates = &paths.candidates;
        let best = candidates
            .iter()
            .enumerate()
            .fold(None::<usize>, |b, (i, c)| match b {
                Some(j) if candidates[j].rate_bps >= c.rate_bps => Some(j),
                _ => Some(i),
            });
        let (rate, mut path) = best.map_or((0.0, Vec::new()), |i| {
            (candidates[i].rate_bps, candidates[i].path.clone())
        });
        // Phase one from the best start runs beside the certificate, and stops once the
        // certificate proves that no path meets r_min (its result is then not used).
        let halt = CancelToken::new();
        let run_phase_one = self.opts.starts == Starts::Multi && !path.is_empty();
        let (cert, one) = rayon::join(
            || {
                let cert = super::rate_certificate(problem, promise);
                if cert.proves_below(r_min) {
                    halt.cancel();
                }
                cert
            },
            || run_phase_one.then(|| self.phase_one(&path, &halt)),
        );
        result.graph_ms += cert.ms;
        result.rate_bound_bps = Some(cert.bound_bps);
        let gbps = |x: f64| x / 1e9;
        let best_name = best.map_or("none", |i| candidates[i].initial.name());
        if cert.proves_below(r_min) {
            result.status = PlanStatus::Infeasible;
            result.message = format!(
                "infeasible (certified): no path can meet r_min = {:.3} Gbit/s by the {} \
                 promise: the promised average of every path from the start to the goal in K \
                 slots at v_max inside the room is at most {:.4} Gbit/s (rate certificate); \
                 the best start ({best_name}) promises {:.4} Gbit/s",
                gbps(r_min),
                promise.kind().name(),
                gbps(cert.bound_bps),
                gbps(rate)
            ) + coarse_note;
        } else if !run_phase_one {
            result.status = PlanStatus::NoFeasibleStart;
            result.message = format!(
                "no feasible start: no initial path meets r_min = {:.3} Gbit/s by the {} \
                 promise (the best, {best_name}, promises {:.4} Gbit/s); not proven \
                 infeasible: the rate certificate allows up to {:.4} Gbit/s{}",
                gbps(r_min),
                promise.kind().name(),
                gbps(rate),
                gbps(cert.bound_bps),
                if path.is_empty() {
                    ""
                } else {
                    " (the paper's rule runs no phase one)"
                }
            ) + coarse_note;
        } else {
            let one = one.expect("phase one ran beside the certificate");
            result.sco_ms += one.ms;
            let what =
                format!(
                "phase one from {best_name} ({} P4 solve(s), {} accepted) raised the score from \
                 {:.4} to {:.4} Gbit/s{}",
                one.solves,
                one.accepted,
                gbps(rate),
                gbps(one.score_bps),
                one.stalled.as_ref().map(|s| format!(" ({s})")).unwrap_or_default()
            );
            if one.meets {
                let t_sco = std::time::Instant::now();
                let (iters, status, message) = self.sco_from(&one.path);
                result.sco_ms += ms(t_sco);
                result.initial = best.map(|i| candidates[i].initial);
                result.status = status;
                result.message = format!("{what} ≥ r_min; then: {message}") + coarse_note;
                let last = iters.last().expect("the start is there").clone();
                result.set_final(problem, promise, &last);
                result.iterations = iters;
                return result;
            }
            result.status = PlanStatus::NoFeasibleStart;
            result.message = format!(
                "no feasible start: no initial path meets r_min = {:.3} Gbit/s by the {} \
                 promise, and {what}; not proven infeasible: the rate certificate allows up \
                 to {:.4} Gbit/s",
                gbps(r_min),
                promise.kind().name(),
                gbps(cert.bound_bps)
            ) + coarse_note;
            path = one.path;
        }
        if !path.is_empty() {
            let it = Iterate::new(problem, promise, path, 0.0);
            result.set_final(problem, promise, &it);
            result.iterations.push(it);
        }
        result
    }

    /// SCO from every chosen start (in parallel), reusing the runs made during the search:
    /// (candidate, run) in the order of `chosen`.
    fn runs_from(&self, chosen: &[usize], paths: &mut InitialPaths) -> Vec<(usize, Run)> {
        use rayon::prelude::*;
        let mut early: Vec<Option<Run>> = vec![None; paths.candidates.len()];
        for (i, run) in paths.early_runs.drain(..) {
            early[i] = Some(run);
        }
        let done: Vec<Option<Run>> = chosen.iter().map(|&i| early[i].take()).collect();
        let candidates = &paths.candidates;
        chosen
            .par_iter()
            .zip(done)
            .map(|(&i, done)| {
                (
                    i,
                    done.unwrap_or_else(|| self.sco_from(&candidates[i].path)),
                )
            })
            .collect()
    }

    /// The cheapest final iterate of `runs` wins (ties go to the earlier start: ME,
    /// Lagrangian, MR); every run's figures go to its start report. Multi polishes a
    /// converged winner ([`Planner::polish`]). Returns the winner's candidate and run.
    fn winner(
        &self,
        result: &mut Plan,
        paths: &mut InitialPaths,
        runs: Vec<(usize, Run)>,
    ) -> (usize, Run) {
        // A run's last iterate passed `violations` in `sco_loop`, unless no iterate was
        // accepted: then it is the graph start, whose edges were checked as straight
        // segments only, so it is checked here (the blend corners of `--obstacles reference`).
        let broken: Vec<Vec<String>> = runs
            .iter()
            .map(|(_, (iters, _, _))| {
                if iters.len() > 1 {
                    Vec::new()
                } else {
                    violations(
                        self.problem,
                        *self.promise,
                        &iters[0].waypoints,
                        self.opts.obstacles,
                    )
                }
            })
            .collect();
        let admissible: Vec<bool> = broken.iter().map(Vec::is_empty).collect();
        let mut win = admissible.iter().position(|&a| a).unwrap_or(0);
        for (j, (i, (iters, status, _))) in runs.iter().enumerate() {
            let last = iters.last().expect("the initial iterate is there");
            let s = &mut result.starts[*i];
            s.energy_j = last.energy_j;
            s.iterations = iters.len() - 1;
            s.status = Some(status.clone());
            let best = runs[win].1 .0.last().expect("the initial iterate is there");
            if admissible[j] && last.energy_j < best.energy_j {
                win = j;
            }
        }
        let any_admissible = admissible[win];
        let (i, (mut iters, mut status, mut message)) =
            runs.into_iter().nth(win).expect("one run at least");
        if !any_admissible {
            status = PlanStatus::NoFeasibleStart;
            message = format!(
                "{message}; no start is admissible: each start meeting r_min breaks P3's \
                 constraints as driven and no iterate from it was accepted ({})",
                broken[win].join("; ")
            );
        }
        if self.opts.starts == Starts::Multi && status.polishable() {
            let early = paths.early_polish.iter().position(|(c, _)| *c == i);
            let (polished, st, msg, polish_ms) = match early {
                Some(j) => paths.early_polish.swap_remove(j).1,
                None => self.polish(&iters),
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
        (i, (iters, status, message))
    }
}

/// One report per start, in the order ME, Lagrangian, MR, before any SCO.
fn start_reports(problem: &Problem, candidates: &[Candidate]) -> Vec<StartReport> {
    let r_min = problem.mission.rate_min_bps;
    candidates
        .iter()
        .map(|c| {
            let e = problem.path_energy_j(&c.path);
            StartReport {
                initial: c.initial,
                initial_energy_j: e,
                initial_avg_rate_bps: c.rate_bps,
                feasible: c.rate_bps >= r_min,
                energy_j: e,
                iterations: 0,
                status: None,
            }
        })
        .collect()
}

/// Plans a trajectory for `problem` on the rate promise `promise` (a [`Promise`], or a fitted
/// [`crate::rate_model::SnrModel`] for the paper's): problem P3 by Algorithm 1.
///
/// 1. Initial solutions on the time-expanded graph ([`super::graph::TimeGraph`]).
///    - [`Starts::Paper`]: ME (least energy, eq. en_mot) and, if ME misses r_min by the
///      promise, MR (largest summed exact mean map rate at the graph nodes). Neither meeting
///      r_min gives [`PlanStatus::Infeasible`] when the rate certificate proves it
///      ([`super::certificate`]), else [`PlanStatus::NoFeasibleStart`], with the best path.
///    - [`Starts::Multi`]: ME, the Lagrangian DP (least Σ energy − λ·Σ rate, λ the smallest
///      whose walk meets r_min) and MR, all on the node rates of the promise's own model.
///      SCO runs from every feasible one (in parallel) and the cheapest result is the plan.
///      When none is feasible: [`PlanStatus::Infeasible`] if the rate certificate
///      ([`Plan::rate_bound_bps`]) is below r_min; else phase one from the best start
///      ([`super::phase_one`]), then SCO if it reaches r_min, or
///      [`PlanStatus::NoFeasibleStart`] with the best path found.
/// 2. SCO: P4 ([`sco::solve_p4`]) around the previous iterate until
///    |E_j − E_{j−1}|/E_{j−1} ≤ ε (DESIGN §3.6) or N_it iterations. Every new iterate is
///    checked against P3's constraints ([`violations`]); a failed solve or a rejected iterate
///    ends the loop with [`PlanStatus::SolverFailed`], the last feasible iterate kept.
///
/// Infeasibility and solver trouble are data in the [`Plan`], never panics or errors.
/// `Plan.waypoints` has K+1 points (slot times k·Δt), except when no graph path exists at
/// all (start or goal blocked, goal out of reach), when it is empty.
pub fn plan(problem: &Problem, promise: impl Into<Promise>, opts: &PlanOptions) -> Plan {
    plan_sparing(problem, promise.into(), opts, None)
}

/// [`plan`], running `spare` on a core the multi-start would leave idle: the same plan, bit
/// for bit ([`super::spare`]). The work runs where the multi-start's Lagrangian search and MR
/// run on two threads (ME misses r_min), whether or not either start meets r_min, and is
/// handed a path only when the Lagrangian run ends first with one. Elsewhere (the paper's
/// starts, an ME start, no path) it is not run, and the caller does it itself.
pub fn plan_with_spare(
    problem: &Problem,
    promise: impl Into<Promise>,
    opts: &PlanOptions,
    spare: &Spare<'_>,
) -> Plan {
    plan_sparing(problem, promise.into(), opts, Some(spare))
}

fn plan_sparing(
    problem: &Problem,
    promise: Promise,
    opts: &PlanOptions,
    spare: Option<&Spare<'_>>,
) -> Plan {
    let problem = &*problem.with_energy_model(opts.energy_model);
    let t_graph = std::time::Instant::now();
    let mut result = Plan::without_path(&promise);
    let chance = opts
        .chance_confidence
        .map(|pc| Chance::for_problem(problem, pc.get()));
    let planner = Planner {
        problem,
        promise: &promise,
        opts,
        chance: chance.as_ref(),
        spare,
    };
    let multi = (opts.starts == Starts::Multi).then_some(&planner);
    let mut start = match graph_start(problem, &opts.watch, multi) {
        Ok(start) => start,
        Err(message) if opts.watch.cancelled() => {
            result.status = PlanStatus::Cancelled;
            result.message = message;
            result.graph_ms = ms(t_graph);
            return result;
        }
        Err(message) => {
            let cert = super::rate_certificate(problem, &promise);
            let r_min = problem.mission.rate_min_bps;
            result.rate_bound_bps = Some(cert.bound_bps);
            result.status = if cert.proves_below(r_min) {
                PlanStatus::Infeasible
            } else {
                PlanStatus::NoFeasibleStart
            };
            result.message = format!(
                "{message} (rate certificate: at most {:.4} Gbit/s, {} r_min)",
                cert.bound_bps / 1e9,
                if cert.proves_below(r_min) {
                    "below"
                } else {
                    "not below"
                }
            );
            result.graph_ms = ms(t_graph);
            return result;
        }
    };
    let me = std::mem::take(&mut start.me);
    let node_rate = start.node_rate.take();
    let mut paths = planner.initial_paths(&mut start.graph, me, start.me_rate_bps, node_rate);
    result.me_path = paths.path_of(super::Initial::Me).cloned();
    result.mr_path = paths.path_of(super::Initial::Mr).cloned();
    // With the overlapped stages, the graph's share is up to the Lagrangian search's end.
    result.graph_ms = ms(t_graph) - paths.early_sco_ms + paths.lagrangian_ms;
    result.starts = start_reports(problem, &paths.candidates);
    if opts.watch.cancelled() {
        result.status = PlanStatus::Cancelled;
        result.message = super::starts::CANCELLED.into();
        return result;
    }
    let chosen = planner.chosen(&paths.candidates);
    if chosen.is_empty() {
        return planner.no_feasible_start(result, &paths, &start.coarse_note);
    }
    let t_sco = std::time::Instant::now();
    let runs = planner.runs_from(&chosen, &mut paths);
    result.sco_ms = ms(t_sco) + paths.early_sco_ms - paths.lagrangian_ms;
    let (i, (iters, status, message)) = planner.winner(&mut result, &mut paths, runs);
    result.initial = Some(paths.candidates[i].initial);
    result.iterations = iters;
    result.status = status;
    result.message = message + &start.coarse_note;
    let last = result
        .iterations
        .last()
        .expect("the initial iterate was pushed above")
        .clone();
    result.set_final(problem, &promise, &last);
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
/// by the caller ([`Chance::for_problem`]) since an episode replans many times.
pub fn replan(
    problem: &Problem,
    promise: impl Into<Promise>,
    opts: &PlanOptions,
    chance: Option<&Chance>,
    warm: &[Vec2],
) -> Plan {
    replan_to(problem, promise, opts, chance, warm, None)
}

/// [`replan`] with the SCO's tolerance ε replaced by `tolerance` (when `Some`).
pub fn replan_to(
    problem: &Problem,
    promise: impl Into<Promise>,
    opts: &PlanOptions,
    chance: Option<&Chance>,
    warm: &[Vec2],
    tolerance: Option<f64>,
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
        let mut iters = vec![Iterate::new(problem, &promise, warm.to_vec(), 0.0)];
        let (status, message) = sco_loop(problem, &promise, opts, chance, tolerance, &mut iters);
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
                status,
                message: format!("warm start: {message}"),
                sco_ms: ms(t_sco),
                ..Plan::without_path(&promise)
            };
            result.set_final(problem, &promise, &last);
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

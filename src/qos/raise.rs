//! The time-integral raise of the chance loop: a chance-constrained plan re-solved warm at a
//! raised P′ while its time integral falls short ([`raise_for_time_integral`]), as rounds that
//! depend on the first plan's path alone, so the planner's spare work can make them ahead
//! ([`raise_ahead_for`]).

use super::verify::verify_subsamples;
use crate::cancel::Watch;
use crate::geometry::Vec2;
use crate::plan::chance::{Chance, ChanceTail, EMPIRICAL_EPISODES, EMPIRICAL_SEED};
use crate::plan::{Plan, PlanOptions, Problem, Promise, SpareCall};
use crate::stats::{normal_cdf, normal_quantile, Confidence};

/// A plan re-solved warm from `first` (its last iterate the re-solve's start) reported as one:
/// the re-solve's path, status and figures, the first plan's initial paths and starts, and
/// the iterates of both (the re-solve's warm start, the same path as the first's last
/// iterate, once); graph and SCO times added. A re-solve that fell back to the whole planner
/// ran its own graph and starts, and is kept as it is.
pub(super) fn continued(first: Plan, next: Plan) -> Plan {
    if next.initial.is_some() || !next.starts.is_empty() {
        return next;
    }
    let mut iterations = first.iterations;
    iterations.extend(next.iterations.into_iter().skip(1));
    Plan {
        initial: first.initial,
        iterations,
        me_path: first.me_path,
        mr_path: first.mr_path,
        starts: first.starts,
        rate_bound_bps: next.rate_bound_bps.or(first.rate_bound_bps),
        graph_ms: first.graph_ms + next.graph_ms,
        sco_ms: first.sco_ms + next.sco_ms,
        ..next
    }
}

/// `opts` with the chance constraint at `pc`.
pub(super) fn with_confidence(opts: &PlanOptions, pc: Confidence) -> PlanOptions {
    PlanOptions {
        chance_confidence: Some(pc),
        ..opts.clone()
    }
}

/// What [`raise_for_time_integral`] made of a plan.
#[derive(Debug, Clone)]
pub struct Raised {
    /// The plan: the first one, or the last re-solve at a raised P′.
    pub plan: Plan,
    /// The P′ it was last planned for.
    pub planned_for: Confidence,
    /// Re-solves made at a raised P′.
    pub rounds: usize,
    /// Why the raising stopped, for a person.
    pub stop: String,
    /// The time integral's z-score of the first plan (none where it was not evaluated: no
    /// feasible plan): its surplus over z′ tells a replanner how much of a carried raise the
    /// next re-solve does not need.
    pub first_z: Option<f64>,
}

/// How [`raise_for_time_integral`] starts and ends: the P′ its first plan was made at, the
/// most re-solves it may make, and whether the plan of the last allowed re-solve is judged.
#[derive(Debug, Clone, Copy)]
pub struct RaiseRounds {
    /// The P′ the first plan was made at: the target for the initial plan, the P′ the plan in
    /// force was last planned for in a re-solve (`pipeline::replan`).
    pub first_at: Confidence,
    /// Most re-solves at a raised P′.
    pub max_rounds: usize,
    /// Whether the plan of the last allowed re-solve has its time integral evaluated (for the
    /// stop message only: no round follows it, so the plan and its P′ are the same either way).
    pub judge_last: bool,
}

impl RaiseRounds {
    /// The initial plan's rounds: the first plan made at `target`, at most `max_rounds`
    /// re-solves, the last one judged.
    pub fn from_target(target: Confidence, max_rounds: usize) -> RaiseRounds {
        RaiseRounds {
            first_at: target,
            max_rounds,
            judge_last: true,
        }
    }
}

/// The chance-constrained plan `first`, made at `limits.first_at`, re-solved warm at a raised
/// P′ while its time integral falls short of `target` = P′ by the test of `opts.chance_tail`
/// (`integral_z_score`: its z-score short of Φ⁻¹(P′) by more than the tail's resolution), at
/// most `limits.max_rounds` times. Returns the plan, the P′ it was last planned for, the
/// re-solves made, why they stopped (every way out names itself: no round ends at a clamp) and
/// the first plan's z-score. The initial plan of `--qos-confidence`
/// ([`INTEGRAL_ROUNDS`](super::INTEGRAL_ROUNDS)) and the replanner's re-solves
/// (`pipeline::replan`) both pass through it.
pub fn raise_for_time_integral(
    problem: &Problem,
    promise: &Promise,
    opts: &PlanOptions,
    target: Confidence,
    first: Plan,
    limits: RaiseRounds,
) -> Raised {
    raise_from(problem, promise, opts, target, first, limits, None)
}

/// The planner's spare work's raise: [`raise_trace`] for the path `call` hands on, with the
/// raise's own options but a watch that also stops at `call.futile` (a futile raise stops at
/// its next check). None where there is no path or the work became futile (or the plan was
/// cancelled) before it ended: a trace made then may end at a cancelled re-solve.
pub(super) fn raise_ahead_for(
    problem: &Problem,
    promise: &Promise,
    opts: &PlanOptions,
    target: Confidence,
    limits: RaiseRounds,
    call: SpareCall<'_>,
) -> Option<(Vec<Vec2>, RaiseTrace)> {
    let futile = || call.futile.is_cancelled() || opts.watch.cancelled();
    let path = call.path.filter(|_| !futile())?;
    // The caller's cancellation (Ctrl-C, or a deadline its sink keeps) stops the work too,
    // at the raise's next check, and the caller's sink sees its reports as it sees the two
    // runs' (they may be of a path that loses).
    let ahead = PlanOptions {
        watch: Watch {
            cancel: call.futile.also_on(&opts.watch.cancel),
            sink: opts.watch.sink.clone(),
        },
        ..opts.clone()
    };
    let trace = raise_trace(problem, promise, &ahead, target, path, limits);
    (!futile()).then(|| (path.to_vec(), trace))
}

/// What [`raise_for_time_integral`]'s rounds make of a feasible first path: the re-solves'
/// plans in order, and the rest of [`Raised`]. A function of the path alone (and the problem,
/// promise, options, target and limits), so it can be made before the plan is known to have
/// that path.
pub(super) struct RaiseTrace {
    /// The feasible re-solves, in order; each starts from the last one's path.
    nexts: Vec<Plan>,
    planned_for: Confidence,
    rounds: usize,
    stop: String,
    first_z: Option<f64>,
}

/// [`raise_for_time_integral`], its rounds taken from `trace` where one was made ahead for
/// `first`'s path (the same bits: the caller checks).
pub(super) fn raise_from(
    problem: &Problem,
    promise: &Promise,
    opts: &PlanOptions,
    target: Confidence,
    first: Plan,
    limits: RaiseRounds,
    trace: Option<RaiseTrace>,
) -> Raised {
    if !first.feasible() {
        return Raised {
            plan: first,
            planned_for: limits.first_at,
            rounds: 0,
            stop: "no feasible plan to raise".to_string(),
            first_z: None,
        };
    }
    let trace = trace
        .unwrap_or_else(|| raise_trace(problem, promise, opts, target, &first.waypoints, limits));
    let plan = trace.nexts.into_iter().fold(first, continued);
    Raised {
        plan,
        planned_for: trace.planned_for,
        rounds: trace.rounds,
        stop: trace.stop,
        first_z: trace.first_z,
    }
}

/// The rounds of [`raise_for_time_integral`] from the feasible path `first_path`.
fn raise_trace(
    problem: &Problem,
    promise: &Promise,
    opts: &PlanOptions,
    target: Confidence,
    first_path: &[Vec2],
    limits: RaiseRounds,
) -> RaiseTrace {
    let z_target = normal_quantile(target.get());
    let resolution = tail_resolution_z(opts.chance_tail, target.get());
    let max_rounds = limits.max_rounds;
    let mut planned_for = limits.first_at;
    let mut nexts: Vec<Plan> = Vec::new();
    let pool = Chance::for_problem(problem, target.get());
    let mut rounds = 0;
    let mut first_z = None;
    let stop = loop {
        let path = nexts.last().map_or(first_path, |p| &p.waypoints[..]);
        if rounds == max_rounds && rounds > 0 && !limits.judge_last {
            break format!("{max_rounds} re-solve(s) made, the last not judged");
        }
        let z_fine = integral_z_score(problem, promise, &pool, path, opts.chance_tail);
        first_z = first_z.or(Some(z_fine));
        if let Some(stop) = raise_stop(z_fine, z_target, resolution, rounds, max_rounds) {
            break stop;
        }
        let raised = normal_cdf(normal_quantile(planned_for.get()) + (z_target - z_fine));
        let Some(raised) = Confidence::new(raised)
            .ok()
            .filter(|r| r.get() > planned_for.get())
        else {
            break format!(
                "the raised P' Φ(z + {:.3}) = {raised} is no probability above P' = {planned_for} \
                 in f64",
                z_target - z_fine
            );
        };
        // The same pool at the raised z.
        let chance = pool.at_confidence(raised.get());
        // To the polish's tolerance ε/10: P4's first step from the converged plan to the
        // tighter constraint pays the slack of its majorised distances (upper bounds over the
        // trust region), which the next step takes back (BENCHMARKS.md, session 10).
        let next = crate::plan::replan_to(
            problem,
            *promise,
            &with_confidence(opts, raised),
            Some(&chance),
            path,
            Some(problem.planner.tolerance / 10.0),
        );
        rounds += 1;
        if !next.feasible() {
            // No plan at the raised P′: the last plan stands, and the verification says
            // whether it holds.
            break format!(
                "raising P' to {raised:.4} found no plan: {}; the last plan stands",
                next.message
            );
        }
        planned_for = raised;
        nexts.push(next);
    };
    RaiseTrace {
        nexts,
        planned_for,
        rounds,
        stop,
        first_z,
    }
}

/// Why the raise stops at the time-integral z-score `z_fine` after `rounds` of at most
/// `max_rounds` re-solves, if it does: z′ met, within the tail's resolution of it, not
/// raisable (σ_A = 0 below r_min), or no round left.
fn raise_stop(
    z_fine: f64,
    z_target: f64,
    resolution: f64,
    rounds: usize,
    max_rounds: usize,
) -> Option<String> {
    if z_fine >= z_target || z_fine == f64::INFINITY {
        return Some(format!("time-integral z {z_fine:.3} ≥ z' {z_target:.3}"));
    }
    if z_fine >= z_target - resolution {
        return Some(format!(
            "time-integral z {z_fine:.3} within the tail's standard error {resolution:.4} of \
             z' {z_target:.3}"
        ));
    }
    if !z_fine.is_finite() {
        return Some(format!(
            "time-integral z {z_fine} (σ_A = 0 below r_min): not raisable"
        ));
    }
    (rounds == max_rounds).then(|| {
        format!(
            "{max_rounds} re-solve(s) made, time-integral z {z_fine:.3} still below z' \
             {z_target:.3}"
        )
    })
}

/// The trace of a raise made ahead, when it was made for `first`'s path (the same bits).
pub(super) fn trace_for(first: &Plan, made: Option<(Vec<Vec2>, RaiseTrace)>) -> Option<RaiseTrace> {
    made.filter(|(path, _)| same_bits(path, &first.waypoints))
        .map(|(_, trace)| {
            #[cfg(test)]
            tests::TRACES_USED.with(|c| c.set(c.get() + 1));
            trace
        })
}

/// True when `a` and `b` are the same points, bit for bit.
fn same_bits(a: &[Vec2], b: &[Vec2]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(p, q)| p.x.to_bits() == q.x.to_bits() && p.y.to_bits() == q.y.to_bits())
}

/// The resolution of `tail`'s z-score at probability `p`, in z: the standard error of the
/// empirical tail's fraction over [`EMPIRICAL_EPISODES`] episodes, √(p(1 − p)/n), carried to
/// z by the normal density at Φ⁻¹(p) (0.0175 at p = 0.969); 0 for the normal approximation,
/// whose z is a deterministic function of the pool's moments. A shortfall smaller than this is
/// within the estimate's own noise: re-solving for it moved z by 0.007 and then 0.0007 on the
/// paper world (K = 30 and K = 100 alike) at 22–45 ms a round, and raised the energy.
pub fn tail_resolution_z(tail: ChanceTail, p: f64) -> f64 {
    match tail {
        ChanceTail::Normal => 0.0,
        ChanceTail::Empirical => {
            let z = normal_quantile(p);
            let density = (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
            (p * (1.0 - p) / EMPIRICAL_EPISODES as f64).sqrt() / density
        }
    }
}

/// The z-score of the time average A of the rate along `waypoints` (the nodes of
/// [`crate::plan::promise::integration_nodes`], [`verify_subsamples`] per slot, in the
/// simulation's fading blocks) over the planner's pool, by `tail`:
/// [`ChanceTail::Normal`] (E A − r_min)/σ_A, ±∞ where σ_A = 0; [`ChanceTail::Empirical`]
/// Φ⁻¹ of the fraction of [`EMPIRICAL_EPISODES`] pool episodes meeting r_min (+∞ when all
/// do, at least Φ⁻¹(½/episodes) when none does).
fn integral_z_score(
    problem: &Problem,
    promise: &Promise,
    pool: &Chance,
    waypoints: &[Vec2],
    tail: ChanceTail,
) -> f64 {
    let r_min = problem.mission.rate_min_bps;
    let nodes = crate::plan::promise::integration_nodes(
        &problem.env,
        waypoints,
        verify_subsamples(problem.mission.slot_s),
        promise.blend.as_ref(),
        problem.fading_blocks(),
    );
    if tail == ChanceTail::Empirical {
        let met = crate::plan::sco::chance_empirical_successes_nodes(
            problem,
            promise,
            pool,
            &nodes,
            EMPIRICAL_EPISODES,
            EMPIRICAL_SEED,
        );
        let e = EMPIRICAL_EPISODES as f64;
        return if met >= EMPIRICAL_EPISODES {
            f64::INFINITY
        } else {
            normal_quantile((met as f64 / e).max(0.5 / e))
        };
    }
    let (mean, sigma) = crate::plan::sco::chance_moments_nodes_bps(problem, promise, pool, &nodes);
    if sigma > 0.0 {
        (mean - r_min) / sigma
    } else if mean >= r_min {
        f64::INFINITY
    } else {
        f64::NEG_INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cancel::CancelToken;
    use crate::qos::INTEGRAL_ROUNDS;
    use std::cell::Cell;

    thread_local! {
        /// Raises made ahead that a plan used, on this thread (`trace_for`).
        pub(super) static TRACES_USED: Cell<usize> = const { Cell::new(0) };
    }

    /// The paper world's chance-constrained first plan at the verified target for 1 000
    /// trials, as `plan_chance_constrained` makes it, with its problem, promise and limits.
    fn first_plan() -> (Problem, Promise, Confidence, RaiseRounds, Plan) {
        let w = crate::world::World::from_file("worlds/paper.toml").expect("paper world");
        let problem = Problem::from_world(&w);
        let promise = Promise::los_aware_for(&problem);
        let target = Confidence::new(0.95)
            .expect("a probability")
            .verified(1000)
            .expect("0.95 is verifiable with 1000 trials");
        let first = crate::plan::plan(
            &problem,
            promise,
            &with_confidence(&PlanOptions::default(), target),
        );
        let limits = RaiseRounds::from_target(target, INTEGRAL_ROUNDS);
        (problem, promise, target, limits, first)
    }

    /// A raise made ahead from the first plan's path, as the planner's spare work makes it,
    /// gives the raise made after the plan, bit for bit: the same path, P′, rounds, stop,
    /// z-score, message and iterates. The paper world's default plan is re-solved once, so the
    /// trace holds a re-solve.
    #[test]
    fn a_raise_made_ahead_is_the_raise() {
        let (problem, promise, target, limits, first) = first_plan();
        let opts = PlanOptions::default();
        let after =
            raise_for_time_integral(&problem, &promise, &opts, target, first.clone(), limits);
        assert!(after.rounds >= 1, "nothing re-solved: {}", after.stop);
        let token = CancelToken::new();
        let call = SpareCall {
            path: Some(&first.waypoints),
            futile: &token,
        };
        let (path, trace) = raise_ahead_for(&problem, &promise, &opts, target, limits, call)
            .expect("a path and work not futile");
        assert!(same_bits(&path, &first.waypoints));
        let ahead = raise_from(
            &problem,
            &promise,
            &opts,
            target,
            first,
            limits,
            Some(trace),
        );
        assert!(same_bits(&ahead.plan.waypoints, &after.plan.waypoints));
        assert_eq!(
            ahead.planned_for.get().to_bits(),
            after.planned_for.get().to_bits()
        );
        assert_eq!((ahead.rounds, &ahead.stop), (after.rounds, &after.stop));
        assert_eq!(
            ahead.first_z.map(f64::to_bits),
            after.first_z.map(f64::to_bits)
        );
        assert_eq!(ahead.plan.message, after.plan.message);
        let energies =
            |p: &Plan| -> Vec<u64> { p.iterations.iter().map(|i| i.energy_j.to_bits()).collect() };
        assert_eq!(energies(&ahead.plan), energies(&after.plan));
    }

    /// Work made futile, or of a cancelled plan, gives no trace. That is needed: a
    /// raise whose re-solve was cancelled ends differently ("found no plan"), and would
    /// otherwise stand in for the real one.
    #[test]
    fn futile_raise_work_gives_no_trace() {
        let (problem, promise, target, limits, first) = first_plan();
        let opts = PlanOptions::default();
        let token = CancelToken::new();
        token.cancel();
        let call = SpareCall {
            path: Some(&first.waypoints),
            futile: &token,
        };
        assert!(raise_ahead_for(&problem, &promise, &opts, target, limits, call).is_none());
        let no_path = SpareCall {
            path: None,
            futile: &CancelToken::new(),
        };
        assert!(raise_ahead_for(&problem, &promise, &opts, target, limits, no_path).is_none());
        let user_cancelled = PlanOptions {
            watch: Watch {
                cancel: token.clone(),
                sink: None,
            },
            ..opts.clone()
        };
        let fresh = CancelToken::new();
        let call = SpareCall {
            path: Some(&first.waypoints),
            futile: &fresh,
        };
        assert!(
            raise_ahead_for(&problem, &promise, &user_cancelled, target, limits, call).is_none(),
            "a cancelled plan's raise made ahead"
        );
        let cancelled = PlanOptions {
            watch: Watch {
                cancel: token.clone(),
                sink: None,
            },
            ..opts.clone()
        };
        let trace = raise_trace(
            &problem,
            &promise,
            &cancelled,
            target,
            &first.waypoints,
            limits,
        );
        assert!(
            trace.stop.contains("found no plan") && trace.nexts.is_empty(),
            "{}",
            trace.stop
        );
    }

    /// Work that becomes futile while it runs gives no trace either: a caller whose sink
    /// cancels the plan at the raise's first report (its re-solve's first iterate).
    #[test]
    fn raise_work_cancelled_while_it_runs_gives_no_trace() {
        let (problem, promise, target, limits, first) = first_plan();
        let user = CancelToken::new();
        let reports = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let (u, r) = (user.clone(), reports.clone());
        let opts = PlanOptions {
            watch: Watch {
                cancel: user.clone(),
                sink: Some(std::sync::Arc::new(move |_: &crate::cancel::Progress| {
                    r.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    u.cancel();
                })),
            },
            ..PlanOptions::default()
        };
        let fresh = CancelToken::new();
        let call = SpareCall {
            path: Some(&first.waypoints),
            futile: &fresh,
        };
        assert!(raise_ahead_for(&problem, &promise, &opts, target, limits, call).is_none());
        assert!(
            reports.load(std::sync::atomic::Ordering::SeqCst) >= 1,
            "the raise reported nothing: it was not cancelled while running"
        );
        assert!(
            !fresh.is_cancelled(),
            "the caller's cancel raised the planner's token"
        );
    }

    /// A raise made ahead serves only the path it was made for: one coordinate one ulp away
    /// and it is not used.
    #[test]
    fn a_trace_serves_only_its_own_path() {
        let (problem, promise, target, limits, first) = first_plan();
        let opts = PlanOptions::default();
        let made = || {
            let token = CancelToken::new();
            let call = SpareCall {
                path: Some(&first.waypoints),
                futile: &token,
            };
            raise_ahead_for(&problem, &promise, &opts, target, limits, call)
        };
        assert!(trace_for(&first, made()).is_some());
        let mut other = first.clone();
        other.waypoints[5].x = other.waypoints[5].x.next_up();
        assert!(trace_for(&other, made()).is_none());
        assert!(trace_for(&first, None).is_none());
    }

    /// On one rayon thread the Lagrangian run always ends first (`rayon::join` runs its first
    /// closure, the Lagrangian's, before the second), so its path is handed on and the raise
    /// made ahead is used; on the machine's threads (at K = 30 MR usually ends first) it
    /// mostly is not. The `--qos-confidence` plan is the same either way, bit for bit: path,
    /// energies, messages, P′ and verdict.
    #[test]
    fn the_raise_made_ahead_is_used_and_changes_no_plan() {
        for world in ["worlds/paper.toml", "benches/worlds/paper-k100.toml"] {
            let w = crate::world::World::from_file(world).expect("shipped world");
            let problem = Problem::from_world(&w);
            let promise = Promise::los_aware_for(&problem);
            let q = super::super::QosOptions {
                confidence: Some(Confidence::new(0.95).expect("a probability")),
                ..super::super::QosOptions::default()
            };
            let opts = PlanOptions::default();
            let run = || super::super::plan_with_qos(&problem, promise, &opts, &q);
            let one = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .expect("a pool");
            let (single, used) = one.install(|| {
                let before = TRACES_USED.with(Cell::get);
                let qp = run();
                (qp, TRACES_USED.with(Cell::get) - before)
            });
            assert_eq!(used, 1, "{world}: the raise made ahead was not used");
            let many = run();
            let bits = |p: &[Vec2]| -> Vec<(u64, u64)> {
                p.iter().map(|v| (v.x.to_bits(), v.y.to_bits())).collect()
            };
            assert_eq!(
                bits(&single.plan.waypoints),
                bits(&many.plan.waypoints),
                "{world}"
            );
            assert_eq!(single.plan.message, many.plan.message, "{world}");
            let e = |p: &Plan| -> Vec<u64> {
                p.iterations.iter().map(|i| i.energy_j.to_bits()).collect()
            };
            assert_eq!(e(&single.plan), e(&many.plan), "{world}");
            assert_eq!(single.verification, many.verification, "{world}");
            assert_eq!(single.plans_computed, many.plans_computed, "{world}");
        }
    }
}

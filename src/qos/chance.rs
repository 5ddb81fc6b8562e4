//! The chance loop: `--qos-confidence P` with the LOS-aware promise, a plan with the chance
//! constraint in P4, re-solved while its time integral falls short, then verified.

use super::ahead::DrawsAhead;
use super::estimate::mean_rate_like_promise_bps;
use super::verify::{verify_chance_ahead, verify_subsamples, VERIFY_SEED};
use super::{QosOptions, QosPlan};
use crate::geometry::Vec2;
use crate::plan::chance::{Chance, ChanceTail, EMPIRICAL_EPISODES, EMPIRICAL_SEED};
use crate::plan::{plan, Plan, PlanOptions, Problem, Promise};
use crate::stats::{normal_cdf, normal_quantile, Confidence};

/// A plan re-solved warm from `first` (its last iterate the re-solve's start) reported as one:
/// the re-solve's path, status and figures, the first plan's initial paths and starts, and
/// the iterates of both (the re-solve's warm start, the same path as the first's last
/// iterate, once); graph and SCO times added. A re-solve that fell back to the whole planner
/// ran its own graph and starts, and is kept as it is.
fn continued(first: Plan, next: Plan) -> Plan {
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

/// Most re-solves of a `--qos-confidence` plan at a raised P′ (`plan_with_qos`, the time
/// integral).
pub const INTEGRAL_ROUNDS: usize = 3;

/// `--qos-confidence P` with the LOS-aware promise: a plan with the chance constraint
/// P(A ≥ r_min) ≥ P′ ([`crate::plan::chance`], P′ = [`Confidence::verified`]\(P\)) in P4, no
/// margin search, then [`verify_chance`] on independent draws.
///
/// **The time integral.** P4 sees the rate at the promise's samples; a plan can dip into a
/// shadow between two of them, and the episode's time average then falls below what the
/// samples promise. So the plan's chance model is also evaluated on the time integral (the
/// nodes of [`crate::plan::promise::integration_nodes`], the planner's own pool, the
/// simulation's fading blocks): while its z-score (by `--chance-tail`: Φ⁻¹ of the fraction of
/// pool episodes meeting r_min, or (E A − r_min)/σ_A) falls short of z′ = Φ⁻¹(P′) by Δz, the
/// plan is re-solved (warm
/// SCO, [`crate::plan::replan`]) with the sampled constraint at Φ(z + Δz), at most
/// [`INTEGRAL_ROUNDS`] times. The verification's draws take no part in this.
///
/// The QoS holds when the plan is feasible and the verification's Clopper–Pearson lower
/// bound is ≥ P. A P that `q.trials` cannot certify ([`QosOptions::check`], which the CLI
/// refuses) is planned at P itself and reported unverifiable: its bound stays below P.
pub(super) fn plan_chance_constrained(
    problem: &Problem,
    promise: &Promise,
    opts: &PlanOptions,
    q: &QosOptions,
    p: Confidence,
) -> QosPlan {
    let (target, refused) = match p.verified(q.trials) {
        Ok(t) => (t, String::new()),
        Err(e) => (p, format!("; {e}")),
    };
    let first = plan(problem, promise, &with_confidence(opts, target));
    // The verification's draws do not depend on the plan: made while its time integral is
    // judged and re-solved, whose P4 solves leave a core idle (beside the whole plan they
    // would take a core from one of the two starts its stages run at once).
    let (raised, ahead) = rayon::join(
        || {
            raise_for_time_integral(
                problem,
                promise,
                opts,
                target,
                first,
                RaiseRounds::from_target(target, INTEGRAL_ROUNDS),
            )
        },
        || DrawsAhead::draw(problem, q.trials, VERIFY_SEED),
    );
    let Raised {
        plan: mut plan_out,
        planned_for,
        rounds,
        stop,
        ..
    } = raised;
    let v = (!plan_out.waypoints.is_empty()).then(|| {
        verify_chance_ahead(
            problem,
            promise,
            &plan_out.waypoints,
            q.trials,
            VERIFY_SEED,
            planned_for.get(),
            Some(ahead),
        )
    });
    if let Some(v) = &v {
        plan_out.message = format!(
            "{} (QoS {}: chance constraint at P' = {planned_for:.4} after {rounds} re-solve(s) \
             for the time integral ({stop}), {} tail; {} of {} independent episodes at the \
             planned path, {} points per slot, met r_min, 95% \
             Clopper-Pearson lower bound {:.4}{refused})",
            plan_out.message,
            q.name(),
            opts.chance_tail.name(),
            v.successes,
            v.trials,
            verify_subsamples(problem.mission.slot_s),
            v.lower_bound
        );
    }
    let mean = mean_rate_like_promise_bps(&problem.env, promise, &plan_out.waypoints);
    QosPlan {
        qos: q.name(),
        margin_bps: 0.0,
        target_bps: problem.mission.rate_min_bps,
        mean_rate_bps: mean,
        success_estimate: v.map(|v| v.success),
        verification: v,
        plans_computed: 1 + rounds,
        confidence: Some(p),
        plan: plan_out,
    }
}

/// `opts` with the chance constraint at `pc`.
fn with_confidence(opts: &PlanOptions, pc: Confidence) -> PlanOptions {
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
/// the first plan's z-score. The initial plan of
/// `--qos-confidence` ([`INTEGRAL_ROUNDS`]) and the replanner's re-solves (`pipeline::replan`)
/// both pass through it.
pub fn raise_for_time_integral(
    problem: &Problem,
    promise: &Promise,
    opts: &PlanOptions,
    target: Confidence,
    first: Plan,
    limits: RaiseRounds,
) -> Raised {
    let z_target = normal_quantile(target.get());
    let resolution = tail_resolution_z(opts.chance_tail, target.get());
    let max_rounds = limits.max_rounds;
    let mut planned_for = limits.first_at;
    let mut plan_out = first;
    let pool = Chance::for_problem(problem, target.get());
    let mut rounds = 0;
    let mut first_z = None;
    let stop = loop {
        if !plan_out.feasible() {
            break "no feasible plan to raise".to_string();
        }
        if rounds == max_rounds && rounds > 0 && !limits.judge_last {
            break format!("{max_rounds} re-solve(s) made, the last not judged");
        }
        let z_fine = integral_z_score(
            problem,
            promise,
            &pool,
            &plan_out.waypoints,
            opts.chance_tail,
        );
        first_z = first_z.or(Some(z_fine));
        if z_fine >= z_target || z_fine == f64::INFINITY {
            break format!("time-integral z {z_fine:.3} ≥ z' {z_target:.3}");
        }
        if z_fine >= z_target - resolution {
            break format!(
                "time-integral z {z_fine:.3} within the tail's standard error {resolution:.4} of \
                 z' {z_target:.3}"
            );
        }
        if !z_fine.is_finite() {
            break format!("time-integral z {z_fine} (σ_A = 0 below r_min): not raisable");
        }
        if rounds == max_rounds {
            break format!(
                "{max_rounds} re-solve(s) made, time-integral z {z_fine:.3} still below z' \
                 {z_target:.3}"
            );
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
        let next = crate::plan::replan(
            problem,
            *promise,
            &with_confidence(opts, raised),
            Some(&chance),
            &plan_out.waypoints,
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
        plan_out = continued(plan_out, next);
    };
    Raised {
        plan: plan_out,
        planned_for,
        rounds,
        stop,
        first_z,
    }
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

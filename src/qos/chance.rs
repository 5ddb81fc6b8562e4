//! The chance loop: `--qos-confidence P` with the LOS-aware promise, a plan with the chance
//! constraint in P4, re-solved while its time integral falls short, then verified.

use super::ahead::DrawsAhead;
use super::estimate::mean_rate_like_promise_bps;
use super::raise::{raise_ahead_for, raise_from, trace_for, with_confidence, RaiseRounds, Raised};
use super::verify::{verify_chance_ahead, verify_subsamples, VERIFY_SEED};
use super::{QosOptions, QosPlan};
use crate::plan::{plan_with_spare, PlanOptions, Problem, Promise, Spare, SpareCall, SpareItem};
use crate::stats::Confidence;
use std::sync::OnceLock;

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
    let limits = RaiseRounds::from_target(target, INTEGRAL_ROUNDS);
    // The raise depends on the plan's path alone, and the verification's draws not on the
    // plan at all: both are the planner's spare work, on the core its first start to end
    // leaves idle while the other runs ([`crate::plan::Spare`]), the raise for that start's
    // path (beside the whole plan they would take a core from one of the two starts its
    // stages run at once). What the spare work did not make is made here after the plan, the
    // draws while the time integral is judged and re-solved, whose P4 solves leave a core idle.
    let draws = OnceLock::new();
    let draw = || DrawsAhead::draw(problem, q.trials, VERIFY_SEED);
    let raised_ahead = OnceLock::new();
    let raise_ahead = |call: SpareCall<'_>| {
        if let Some(made) = raise_ahead_for(problem, promise, opts, target, limits, call) {
            let _ = raised_ahead.set(made);
        }
    };
    let draw_ahead = |_: SpareCall<'_>| {
        draws.get_or_init(draw);
    };
    let work: [SpareItem<'_>; 2] = [&raise_ahead, &draw_ahead];
    let first = plan_with_spare(
        problem,
        promise,
        &with_confidence(opts, target),
        &Spare::new(&work),
    );
    // Without a path there is nothing to verify, and no draws are made for it.
    let has_path = !first.waypoints.is_empty();
    let (raised, ahead) = rayon::join(
        || {
            let trace = trace_for(&first, raised_ahead.into_inner());
            raise_from(problem, promise, opts, target, first, limits, trace)
        },
        || {
            if has_path {
                draws.get_or_init(draw);
                // The pool of the plan's mean-rate figure, drawn while the raise runs.
                super::estimate::default_pool(problem.env.m, problem.env.n);
            }
            draws.into_inner()
        },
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
            ahead,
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
        mean_rate_like_promise_bps: Some(mean),
        success_estimate: v.map(|v| v.success),
        verification: v,
        plans_computed: 1 + rounds,
        confidence: Some(p),
        plan: plan_out,
    }
}

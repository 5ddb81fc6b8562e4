//! [`plan_with_qos`]: the margin δ of the planner's internal target r_min + δ, found by
//! bisection, for `--qos map` and for a confidence with the paper's promise.
//!
//! A confidence P with the paper's promise is judged like the LOS-aware plan: the bisection
//! tunes the margin until the estimate over its own pool reaches P′ = [`verified_confidence`]
//! of P (the probability at which the verification's trials certify P with power 0.9), and
//! the plan it returns is then verified on independent draws
//! ([`verify_chance`], [`VERIFY_SEED`]) along the path the robot drives (the blended
//! reference of the problem), the QoS holding only when the Clopper–Pearson bound reaches P.

use super::chance::plan_chance_constrained;
use super::estimate::{mean_rate_integral_with_pool, success_fraction};
use super::verify::{verified_confidence, verify_chance, verify_subsamples, VERIFY_SEED};
use super::{QosMode, QosOptions, QosPlan};
use crate::plan::{plan, Plan, PlanOptions, PlanStatus, Problem, Promise};
use crate::radio::{fading_pool, FadingStats};

/// Plans `problem` (its `mission.rate_min_bps` is r_min) with the QoS options `q`.
///
/// [`QosMode::Model`] without confidence is exactly [`crate::plan::plan`]. A confidence with
/// the LOS-aware promise is a chance-constrained plan, verified on independent draws (no
/// margin search; `chance`). Otherwise the plan at target r_min (δ = 0) is checked; if it
/// fails, δ is doubled from 5 Mbit/s until a plan passes, then bisected down to
/// `q.tolerance_bps`, and the plan of the smallest passing δ is returned. If the planner
/// reports infeasible first, the bracket between the last feasible margin and the first
/// infeasible one is bisected for a passing plan; if none passes, the QoS is unattainable and
/// the closest feasible plan is returned marked infeasible. With a confidence the returned
/// plan is then verified (module docs). Deterministic.
pub fn plan_with_qos(
    problem: &Problem,
    promise: impl Into<Promise>,
    opts: &PlanOptions,
    q: &QosOptions,
) -> QosPlan {
    let promise: Promise = promise.into();
    if let (Some(pc), true) = (q.confidence, promise.is_los_aware()) {
        return plan_chance_constrained(problem, &promise, opts, q, pc);
    }
    let mut qp = search_margin(problem, promise, opts, q);
    if let Some(pc) = q.confidence {
        verify_margin_plan(problem, promise, q, pc.get(), &mut qp);
    }
    qp
}

/// The target the margin search tunes a confidence P to: P′ = [`verified_confidence`] of P
/// for `q.trials` trials, or P itself where they cannot certify P (the verification then
/// says so).
fn tuned_for(q: &QosOptions, p: f64) -> (f64, Option<super::Uncertifiable>) {
    match verified_confidence(p, q.trials) {
        Ok(x) => (x, None),
        Err(e) => (p, Some(e)),
    }
}

/// Verifies the margin search's plan `qp` for confidence `p` on `q.trials` fading draws
/// independent of the search's pool, along the problem's driven reference (the blended one
/// unless `sim.blend_s` is 0), and states the verdict in its message.
fn verify_margin_plan(
    problem: &Problem,
    promise: Promise,
    q: &QosOptions,
    p: f64,
    qp: &mut QosPlan,
) {
    if qp.plan.waypoints.is_empty() {
        return;
    }
    let (planned_for, refused) = tuned_for(q, p);
    let driven = promise.on_reference(problem.reference_blend);
    let v = verify_chance(
        problem,
        &driven,
        &qp.plan.waypoints,
        q.trials,
        VERIFY_SEED,
        planned_for,
    );
    qp.plan.message = format!(
        "{} (verified: {} of {} independent episodes along the driven path, \
         {} points per slot, met r_min, 95% Clopper-Pearson lower bound {:.4} \
         {} P = {p}; margin tuned to a pool estimate ≥ {planned_for:.4}{})",
        qp.plan.message,
        v.successes,
        v.trials,
        verify_subsamples(problem.mission.slot_s),
        v.lower_bound,
        if v.lower_bound >= p { "≥" } else { "<" },
        refused.map(|e| format!("; {e}")).unwrap_or_default()
    );
    qp.verification = Some(v);
}

/// The margin search of [`plan_with_qos`] (everything but the chance-constrained plan and the
/// verification).
fn search_margin(
    problem: &Problem,
    promise: Promise,
    opts: &PlanOptions,
    q: &QosOptions,
) -> QosPlan {
    let mut search = MarginSearch::new(problem, promise, opts, q);
    let first = search.attempt(0.0);
    if first.held || !first.plan.feasible() || q.is_model() {
        return search.report(first);
    }
    let mut bracket = search.bracket(first);
    // The planner gave up before the QoS held: search the bracket between the last feasible
    // margin and the first infeasible one (the best plans sit at the feasibility edge).
    if let (None, Some(up)) = (&bracket.passing, bracket.infeasible_at) {
        search.search_feasibility_edge(&mut bracket, up);
    }
    match bracket.passing.take() {
        Some(passing) => search.bisect(bracket.lo, passing),
        None => search.no_margin(bracket.closest),
    }
}

/// The plan at one margin δ and how it fared.
struct Attempt {
    /// δ (bit/s).
    delta: f64,
    /// The plan with target r_min + δ.
    plan: Plan,
    /// Whether the QoS holds for it.
    held: bool,
    /// Its time-averaged mean rate over the pool (bit/s; 0 for the paper's behaviour).
    mean_rate_bps: f64,
    /// Its estimated success fraction (when a confidence is asked).
    success_estimate: Option<f64>,
}

/// Where the doubling of δ stopped: `lo` fails, `passing` (if any) holds.
struct Bracket {
    /// The largest margin known to fail with a feasible plan (0 at first).
    lo: f64,
    /// The first margin whose plan holds.
    passing: Option<Attempt>,
    /// The failing feasible plan of the largest margin tried, `lo`'s.
    closest: Attempt,
    /// The first margin at which the planner reported infeasible.
    infeasible_at: Option<f64>,
}

/// The state of the margin search: the problem, the pool and the plans computed so far.
struct MarginSearch<'a> {
    problem: &'a Problem,
    promise: Promise,
    opts: &'a PlanOptions,
    q: &'a QosOptions,
    pool: Vec<FadingStats>,
    computed: usize,
}

impl<'a> MarginSearch<'a> {
    fn new(
        problem: &'a Problem,
        promise: Promise,
        opts: &'a PlanOptions,
        q: &'a QosOptions,
    ) -> MarginSearch<'a> {
        let env = &problem.env;
        let pool = if q.is_model() {
            Vec::new()
        } else {
            fading_pool(env.m, env.n, q.draws.max(1), q.seed)
        };
        MarginSearch {
            problem,
            promise,
            opts,
            q,
            pool,
            computed: 0,
        }
    }

    /// Plans with target r_min + δ and checks the QoS.
    fn attempt(&mut self, delta: f64) -> Attempt {
        self.computed += 1;
        let (problem, promise, opts, q) = (self.problem, self.promise, self.opts, self.q);
        let r_min = problem.mission.rate_min_bps;
        let env = &problem.env;
        let p = if delta == 0.0 {
            plan(problem, promise, opts)
        } else {
            // The target is taken through Gbit/s, ((r_min + δ)/1e9)·1e9, rounding included:
            // the margins searched depend on it bit for bit.
            plan(
                &problem.with_rate_min_bps(((r_min + delta) / 1e9) * 1e9),
                promise,
                opts,
            )
        };
        if q.is_model() {
            return Attempt {
                delta,
                held: p.feasible(),
                plan: p,
                mean_rate_bps: 0.0,
                success_estimate: None,
            };
        }
        let mean = mean_rate_integral_with_pool(env, &p.waypoints, &self.pool);
        let mut ok = p.feasible();
        if q.mode == QosMode::Map {
            ok &= mean >= r_min;
        }
        let mut frac = None;
        if let Some(pc) = q.confidence {
            let f = success_fraction(env, &p.waypoints, r_min, &self.pool, q.episodes, q.seed);
            frac = Some(f);
            ok &= f >= tuned_for(q, pc.get()).0;
        }
        Attempt {
            delta,
            plan: p,
            held: ok,
            mean_rate_bps: mean,
            success_estimate: frac,
        }
    }

    /// Doubles δ from 5 Mbit/s (up to 2·max(r_min, 1 Gbit/s)) until a plan holds or the
    /// planner reports infeasible; `first` is the failing feasible plan at δ = 0.
    fn bracket(&mut self, first: Attempt) -> Bracket {
        let r_min = self.problem.mission.rate_min_bps;
        let mut bracket = Bracket {
            lo: 0.0,
            passing: None,
            closest: first,
            infeasible_at: None,
        };
        let mut delta = 5e6;
        while delta <= 2.0 * r_min.max(1e9) {
            let a = self.attempt(delta);
            if a.held {
                bracket.passing = Some(a);
                break;
            }
            if !a.plan.feasible() {
                bracket.infeasible_at = Some(delta);
                break;
            }
            bracket.lo = delta;
            bracket.closest = a;
            delta *= 2.0;
        }
        bracket
    }

    /// Bisects between `bracket.lo` (feasible, failing) and `up` (infeasible) until a plan
    /// holds or the bracket is narrower than the tolerance.
    fn search_feasibility_edge(&mut self, bracket: &mut Bracket, mut up: f64) {
        while up - bracket.lo > self.q.tolerance_bps {
            let mid = 0.5 * (bracket.lo + up);
            let a = self.attempt(mid);
            if a.held {
                bracket.passing = Some(a);
                break;
            }
            if a.plan.feasible() {
                bracket.lo = mid;
                bracket.closest = a;
            } else {
                up = mid;
            }
        }
    }

    /// Bisects between `lo` (failing) and `passing` down to the tolerance; the plan of the
    /// smallest passing δ.
    fn bisect(mut self, mut lo: f64, mut passing: Attempt) -> QosPlan {
        while passing.delta - lo > self.q.tolerance_bps {
            let mid = 0.5 * (lo + passing.delta);
            let a = self.attempt(mid);
            if a.held {
                passing = a;
            } else {
                lo = mid;
            }
        }
        passing.plan.message = format!(
            "{} (QoS {}: margin {:.3} Gbit/s)",
            passing.plan.message,
            self.q.name(),
            passing.delta / 1e9
        );
        self.report(passing)
    }

    /// No margin meets the QoS: the closest plan, marked [`PlanStatus::NoFeasibleStart`] (not
    /// proven infeasible).
    fn no_margin(self, mut closest: Attempt) -> QosPlan {
        let r_min = self.problem.mission.rate_min_bps;
        let p = &mut closest.plan;
        p.status = PlanStatus::NoFeasibleStart;
        p.message = format!(
            "QoS {}: no margin meets it (largest feasible margin tried {:.3} Gbit/s: mean rate \
             {:.3} Gbit/s{}, r_min {:.3} Gbit/s); last plan: {}",
            self.q.name(),
            closest.delta / 1e9,
            closest.mean_rate_bps / 1e9,
            closest
                .success_estimate
                .map(|f| format!(", success estimate {f:.3}"))
                .unwrap_or_default(),
            r_min / 1e9,
            p.message
        );
        self.report(closest)
    }

    /// The result of the search, returning `a`.
    fn report(&self, a: Attempt) -> QosPlan {
        QosPlan {
            plan: a.plan,
            qos: self.q.name(),
            margin_bps: a.delta,
            target_bps: self.problem.mission.rate_min_bps + a.delta,
            mean_rate_bps: a.mean_rate_bps,
            mean_rate_like_promise_bps: None,
            success_estimate: a.success_estimate,
            verification: None,
            plans_computed: self.computed,
            confidence: self.q.confidence,
        }
    }
}

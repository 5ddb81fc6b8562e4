//! QoS that holds in realised episodes (issue 5 §3).
//!
//! The planner promises r̄* ≥ r_min by the fitted model (eq. snr_max_est), which is blind to
//! LOS/NLOS (DESIGN §3.8), and the model's rate is a rate of the *mean* SNR,
//! B·log2(1 + E\[SNR*\]), while a realised episode averages B·log2(1 + SNR*) over fresh fading
//! each slot, whose mean is smaller (Jensen). Two options beside the paper's behaviour
//! ([`QosMode::Model`], the default) wrap [`crate::plan::plan`] without changing it: the
//! planner's internal target is raised to r_min + δ, and the margin δ is found by bisection.
//!
//! - [`QosMode::Map`]: the smallest δ whose plan meets r_min on the exact map of the mean
//!   *rate*, (1/K)·Σ_k E[B·log2(1 + SNR*(q_k))] (the paper's average, eq. avg_rate, of the
//!   per-waypoint mean rate; exact LOS per waypoint).
//! - [`QosOptions::confidence`] = P: the smallest δ whose plan meets r_min in at least a
//!   fraction P of simulated episodes: the realised throughput, the time average of the rate
//!   along the planned segments, is drawn by Monte Carlo over fresh per-slot fading (no
//!   physics; the tracking error is ignored).
//!
//! The expectation over fading uses a fixed, seeded pool of [`FadingStats`] draws (common random
//! numbers: the estimate is a deterministic, smooth function of the path). SNR* depends on the
//! fading only through ‖h̃_r‖₁, |b̃ᵀh̃_d| and ‖h̃_d‖², so one pool serves every waypoint. With
//! `draws` = 4096 the standard error of the mean rate at one waypoint is
//! σ_r/√4096 ≈ σ_r/64; σ_r is at most a few hundred Mbit/s here, so a few Mbit/s
//! ([`mean_rate_with_error_bps`] reports it).
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::geometry::Vec2;
use crate::plan::{
    plan, PathAverage, PathRate, Plan, PlanOptions, PlanStatus, Problem, Promise, Sampling,
};
use crate::radio::{fading_pool, FadingStats, RadioEnv};

/// Which promise the final plan must keep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QosMode {
    /// The paper's: r_min by the fitted model.
    #[default]
    Model,
    /// r_min on the exact map of the mean rate E[B·log2(1 + SNR*)].
    Map,
}

/// QoS options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QosOptions {
    /// The promise of the final plan.
    pub mode: QosMode,
    /// If set (0 < P < 1): also require that a fraction ≥ P of Monte Carlo episodes meets r_min.
    pub confidence: Option<f64>,
    /// Size of the fading pool (default 4096).
    pub draws: usize,
    /// Monte Carlo episodes for the confidence estimate (default 4000).
    pub episodes: usize,
    /// Seed of the pool and of the Monte Carlo episodes (independent of the episode seeds).
    pub seed: u64,
    /// Bisection stops when the bracket on δ is narrower than this (bit/s; default 5 Mbit/s).
    pub tolerance_bps: f64,
}

impl Default for QosOptions {
    fn default() -> Self {
        QosOptions {
            mode: QosMode::Model,
            confidence: None,
            draws: 4096,
            episodes: 4000,
            seed: 0x9e37_79b9,
            tolerance_bps: 5e6,
        }
    }
}

impl QosOptions {
    /// True for the paper's behaviour (no margin search).
    pub fn is_model(&self) -> bool {
        self.mode == QosMode::Model && self.confidence.is_none()
    }

    /// A short name (`model`, `map`, `model+p0.9`, `map+p0.95`).
    pub fn name(&self) -> String {
        let m = match self.mode {
            QosMode::Model => "model",
            QosMode::Map => "map",
        };
        match self.confidence {
            Some(p) => format!("{m}+p{p}"),
            None => m.to_string(),
        }
    }
}

/// A plan with its QoS margin.
#[derive(Debug, Clone, Serialize)]
pub struct QosPlan {
    /// The plan (planned with target r_min + margin). When no margin meets the QoS it is
    /// marked infeasible (status `infeasible`), with the closest plan's waypoints kept.
    pub plan: Plan,
    /// The QoS options' name.
    pub qos: String,
    /// δ (bit/s).
    pub margin_bps: f64,
    /// The planner's internal target r_min + δ (bit/s).
    pub target_bps: f64,
    /// (1/K)·Σ E[B·log2(1 + SNR*)] at the final waypoints (bit/s).
    pub mean_rate_bps: f64,
    /// Estimated fraction of episodes meeting r_min (Monte Carlo, when computed).
    pub success_estimate: Option<f64>,
    /// The verification of a chance-constrained plan on fading draws independent of the
    /// planner's pool (LOS-aware `--qos-confidence`; [`verify_chance`]).
    pub verification: Option<ChanceVerification>,
    /// Plans computed.
    pub plans_computed: usize,
    /// Whether the QoS requirement holds for the returned plan.
    pub qos_held: bool,
}

/// E[B·log2(1 + SNR*(q))] over `pool` (bit/s) and its standard error, at `q` with exact LOS.
pub fn mean_rate_with_error_bps(env: &RadioEnv, q: Vec2, pool: &[FadingStats]) -> (f64, f64) {
    let link = env.link(q);
    let n = pool.len().max(1) as f64;
    let (mut s, mut s2) = (0.0, 0.0);
    for f in pool {
        let r = env.rate_bps(env.snr(&link, f));
        s += r;
        s2 += r * r;
    }
    let mean = s / n;
    let var = (s2 / n - mean * mean).max(0.0);
    (mean, (var / n).sqrt())
}

/// The per-waypoint rates for every pool draw: `rates[k][d]` (bit/s).
fn rate_table(env: &RadioEnv, waypoints: &[Vec2], pool: &[FadingStats]) -> Vec<Vec<f64>> {
    waypoints
        .iter()
        .map(|&q| {
            let link = env.link(q);
            pool.iter()
                .map(|f| env.rate_bps(env.snr(&link, f)))
                .collect()
        })
        .collect()
}

/// Sub-intervals per segment of the margin search's estimates: the episode's verdict is the
/// time integral of the rate along the path (DESIGN §7), which these samples track.
pub const ESTIMATE_SUBSAMPLES: usize = 8;

/// Estimated fraction of episodes whose realised throughput — the time average of the rate
/// along the planned segments ([`ESTIMATE_SUBSAMPLES`] per segment, trapezoid), each slot's
/// samples sharing one fading draw — is ≥ `r_min_bps`: `episodes` Monte Carlo episodes, each
/// slot's draw taken uniformly from `pool` by a generator seeded with `seed` (no physics).
pub fn success_fraction(
    env: &RadioEnv,
    waypoints: &[Vec2],
    r_min_bps: f64,
    pool: &[FadingStats],
    episodes: usize,
    seed: u64,
) -> f64 {
    use rand::RngExt;
    if waypoints.is_empty() || pool.is_empty() || episodes == 0 {
        return 0.0;
    }
    let samples = crate::plan::promise::samples_of(waypoints, ESTIMATE_SUBSAMPLES);
    let pts: Vec<Vec2> = samples.iter().map(|s| s.p).collect();
    let table = rate_table(env, &pts, pool);
    let blocks: Vec<usize> = samples.iter().map(crate::plan::sco::sample_block).collect();
    let n_blocks = blocks.last().map_or(0, |b| b + 1);
    let n = samples.len();
    let avg = crate::rate_model::Averaging::Trapezoid;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_c0de);
    let mut met = 0usize;
    let mut pick = vec![0usize; n_blocks];
    for _ in 0..episodes {
        for p in pick.iter_mut() {
            *p = rng.random_range(0..pool.len());
        }
        let mut s = 0.0;
        for (i, row) in table.iter().enumerate() {
            s += avg.raw_weight(i, n) * row[pick[blocks[i]]];
        }
        if s / (n.max(2) - 1) as f64 >= r_min_bps {
            met += 1;
        }
    }
    met as f64 / episodes as f64
}

/// The time average along the planned segments of the mean rate over `pool` (bit/s): what
/// `--qos map` holds to r_min.
fn mean_rate_integral_with_pool(env: &RadioEnv, waypoints: &[Vec2], pool: &[FadingStats]) -> f64 {
    let r: Vec<f64> = crate::plan::promise::samples_of(waypoints, ESTIMATE_SUBSAMPLES)
        .iter()
        .map(|s| mean_rate_with_error_bps(env, s.p, pool).0)
        .collect();
    crate::rate_model::Averaging::Trapezoid.average(&r)
}

/// Plans `problem` (its `mission.rate_min_bps` is r_min) with the QoS options `q`.
///
/// [`QosMode::Model`] without confidence is exactly [`crate::plan::plan`]. Otherwise the plan
/// at target r_min (δ = 0) is checked; if it fails, δ is doubled from 5 Mbit/s until a plan
/// passes (or the planner reports infeasible: the QoS is then unattainable and the result is
/// marked infeasible), then bisected down to `q.tolerance_bps`. The plan of the smallest
/// passing δ is returned. Deterministic.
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
    let r_min = problem.mission.rate_min_bps;
    let env = &problem.env;
    let pool = if q.is_model() {
        Vec::new()
    } else {
        fading_pool(env.m, env.n, q.draws.max(1), q.seed)
    };
    let mut computed = 0usize;
    // Plans with target r_min + δ; returns the plan and whether the QoS holds.
    let mut attempt = |delta: f64| -> (Plan, bool, f64, Option<f64>) {
        computed += 1;
        let p = if delta == 0.0 {
            plan(problem, promise, opts)
        } else {
            // The target goes through Gbit/s as a world override once did, so the margins
            // searched (and every documented QoS number) stay bit for bit what they were.
            plan(
                &problem.with_rate_min_bps(((r_min + delta) / 1e9) * 1e9),
                promise,
                opts,
            )
        };
        if q.is_model() {
            return (p.clone(), p.feasible(), 0.0, None);
        }
        let mean = mean_rate_integral_with_pool(env, &p.waypoints, &pool);
        let mut ok = p.feasible();
        if q.mode == QosMode::Map {
            ok &= mean >= r_min;
        }
        let mut frac = None;
        if let Some(pc) = q.confidence {
            let f = success_fraction(env, &p.waypoints, r_min, &pool, q.episodes, q.seed);
            frac = Some(f);
            ok &= f >= pc;
        }
        (p, ok, mean, frac)
    };
    let pack = |p: Plan, delta: f64, ok: bool, mean: f64, frac: Option<f64>, n: usize| QosPlan {
        plan: p,
        qos: q.name(),
        margin_bps: delta,
        target_bps: r_min + delta,
        mean_rate_bps: mean,
        success_estimate: frac,
        verification: None,
        plans_computed: n,
        qos_held: ok,
    };
    let (p0, ok0, mean0, frac0) = attempt(0.0);
    if ok0 || !p0.feasible() || q.is_model() {
        return pack(p0, 0.0, ok0, mean0, frac0, computed);
    }
    // Bracket: lo fails, hi passes.
    let mut lo = 0.0;
    let mut delta = 5e6;
    let mut best: Option<(f64, Plan, f64, Option<f64>)> = None;
    let mut closest = (0.0, p0, mean0, frac0);
    let mut infeasible_at: Option<f64> = None;
    while delta <= 2.0 * r_min.max(1e9) {
        let (p, ok, mean, frac) = attempt(delta);
        if ok {
            best = Some((delta, p, mean, frac));
            break;
        }
        if !p.feasible() {
            infeasible_at = Some(delta);
            break;
        }
        lo = delta;
        closest = (delta, p, mean, frac);
        delta *= 2.0;
    }
    // The planner gave up before the QoS held: search the bracket between the last feasible
    // margin and the first infeasible one (the best plans sit at the feasibility edge).
    if let (None, Some(mut up)) = (&best, infeasible_at) {
        while up - lo > q.tolerance_bps {
            let mid = 0.5 * (lo + up);
            let (p, ok, mean, frac) = attempt(mid);
            if ok {
                best = Some((mid, p, mean, frac));
                break;
            }
            if p.feasible() {
                lo = mid;
                closest = (mid, p, mean, frac);
            } else {
                up = mid;
            }
        }
    }
    let Some((mut hi, mut hp, mut hmean, mut hfrac)) = best else {
        let (d, mut p, mean, frac) = closest;
        p.status = PlanStatus::Infeasible;
        p.message = format!(
            "QoS {}: no margin meets it (largest feasible margin tried {:.3} Gbit/s: mean rate \
             {:.3} Gbit/s{}, r_min {:.3} Gbit/s); last plan: {}",
            q.name(),
            d / 1e9,
            mean / 1e9,
            frac.map(|f| format!(", success estimate {f:.3}"))
                .unwrap_or_default(),
            r_min / 1e9,
            p.message
        );
        let n = computed;
        return pack(p, d, false, mean, frac, n);
    };
    while hi - lo > q.tolerance_bps {
        let mid = 0.5 * (lo + hi);
        let (p, ok, mean, frac) = attempt(mid);
        if ok {
            (hi, hp, hmean, hfrac) = (mid, p, mean, frac);
        } else {
            lo = mid;
        }
    }
    hp.message = format!(
        "{} (QoS {}: margin {:.3} Gbit/s)",
        hp.message,
        q.name(),
        hi / 1e9
    );
    let n = computed;
    pack(hp, hi, true, hmean, hfrac, n)
}

/// Verification trials of a chance-constrained plan (episodes evaluated at the planned path).
pub const VERIFY_TRIALS: usize = 1000;

/// Seed of the verification draws (independent of the planner's pool,
/// [`crate::plan::chance::CHANCE_POOL_SEED`], and of the episode seeds).
pub const VERIFY_SEED: u64 = 0x7e51_f1ed;

/// How a chance-constrained plan fared on independent fading draws.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ChanceVerification {
    /// Episodes evaluated.
    pub trials: usize,
    /// Episodes whose time-averaged rate met r_min.
    pub successes: usize,
    /// successes / trials.
    pub success: f64,
    /// The one-sided 95% Wilson lower bound of the success probability.
    pub lower_bound: f64,
    /// The probability the planner's constraint was set to (above P: [`verified_confidence`],
    /// raised where the time integral fell short, see `plan_chance_constrained`).
    pub planned_for: f64,
}

/// The probability to plan for so that a plan meeting it exactly would show, over
/// [`VERIFY_TRIALS`] independent trials, a 95% Wilson lower bound ≥ `p`: the smallest p′ on
/// a 0.0005 grid with wilson(⌊p′·n⌋, n) ≥ p, at most 0.9995. (A plan at exactly P would
/// verify at P with its bound below P half of the time; DESIGN §8.)
pub fn planning_confidence(p: f64) -> f64 {
    let n = VERIFY_TRIALS;
    let start = (p * 2000.0).ceil() as u32;
    for i in start..1999 {
        let x = f64::from(i) / 2000.0;
        let k = (x * n as f64).floor() as usize;
        if crate::stats::wilson_lower_bound(k, n, 0.95) >= p {
            return x;
        }
    }
    0.9995
}

/// The power asked of the verification: the probability that [`VERIFY_TRIALS`] trials of a
/// plan whose success probability is exactly its P′ show a Wilson bound ≥ P.
pub const VERIFY_POWER: f64 = 0.9;

/// The probability a `--qos-confidence p` plan is made for: the smallest p′ on a 0.0005 grid
/// (at most 0.9995) at which [`VERIFY_TRIALS`] trials meet, with probability
/// [`VERIFY_POWER`] (exact binomial tail), the fewest successes k* whose Wilson bound is ≥ p.
/// [`planning_confidence`] asks only that k* be the expected count, so a plan exactly at it
/// verified half of the time: 0.9625 for p = 0.95, where this gives about 0.97.
pub fn verified_confidence(p: f64) -> f64 {
    use crate::stats::{binomial_tail, wilson_lower_bound};
    let n = VERIFY_TRIALS;
    let Some(k_star) = (0..=n).find(|&k| wilson_lower_bound(k, n, 0.95) >= p) else {
        return 0.9995;
    };
    let start = (p * 2000.0).ceil() as u32;
    for i in start..1999 {
        let x = f64::from(i) / 2000.0;
        if binomial_tail(n, k_star, x) >= VERIFY_POWER {
            return x;
        }
    }
    0.9995
}

/// Sub-intervals per slot at which [`verify_chance`] integrates the rate along the planned
/// path (the promise's reference), every LOS class change located
/// ([`crate::plan::promise::integration_nodes`]): the time average the simulation measures
/// (DESIGN §7), not the promise's own samples, between which a plan can dip into a shadow
/// unseen.
pub const VERIFY_SUBSAMPLES: usize = 16;

/// `trials` episodes at the planned path, each slot's fading a fresh draw (seeded with
/// `seed`, independent of the planner's pool): the time average of the rate along the path
/// the promise samples (its reference), on the nodes of
/// [`crate::plan::promise::integration_nodes`] with [`VERIFY_SUBSAMPLES`] sub-intervals per
/// slot, all points of a slot sharing its draw, against r_min. The draws are made in trial order from
/// one generator; the trials are then evaluated in parallel (deterministic).
pub fn verify_chance(
    problem: &Problem,
    promise: &Promise,
    waypoints: &[Vec2],
    trials: usize,
    seed: u64,
    planned_for: f64,
) -> ChanceVerification {
    use rayon::prelude::*;
    let env = &problem.env;
    let nodes = crate::plan::promise::integration_nodes(
        env,
        waypoints,
        VERIFY_SUBSAMPLES,
        promise.blend.as_ref(),
    );
    let terms: Vec<(f64, f64, f64)> = nodes
        .iter()
        .map(|n| env.terms(&env.link_with(n.p, n.los)))
        .collect();
    let blocks: Vec<usize> = nodes.iter().map(|n| n.block).collect();
    let weights: Vec<f64> = nodes.iter().map(|n| n.weight).collect();
    let total: f64 = weights.iter().sum();
    let n_blocks = blocks.iter().max().map_or(0, |b| b + 1);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let r_min = problem.mission.rate_min_bps;
    // The draws in trial order from the one generator, a chunk of trials at a time (the
    // memory stays that of the chunk for any K); each chunk's trials in parallel.
    const CHUNK: usize = 64;
    let mut successes = 0usize;
    let mut done = 0usize;
    while done < trials {
        let m = CHUNK.min(trials - done);
        let draws: Vec<Vec<FadingStats>> = (0..m)
            .map(|_| {
                (0..n_blocks)
                    .map(|_| FadingStats::draw(&mut rng, env.m, env.n))
                    .collect()
            })
            .collect();
        successes += draws
            .par_iter()
            .map(|d| {
                let sum: f64 = terms
                    .iter()
                    .zip(&blocks)
                    .zip(&weights)
                    .map(|((&t, &b), &w)| w * env.rate_bps(env.snr_of_terms(t, &d[b])))
                    .sum();
                usize::from(sum / total >= r_min)
            })
            .sum::<usize>();
        done += m;
    }
    let success = successes as f64 / trials.max(1) as f64;
    ChanceVerification {
        trials,
        successes,
        success,
        lower_bound: crate::stats::wilson_lower_bound(successes, trials, 0.95),
        planned_for,
    }
}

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
/// P(A ≥ r_min) ≥ P′ ([`crate::plan::chance`], P′ = [`verified_confidence`]\(P\)) in P4, no
/// margin search, then [`verify_chance`] on independent draws.
///
/// **The time integral.** P4 sees the rate at the promise's samples, 8 per slot; a plan can
/// dip into a shadow between two of them, and the episode's time average then falls below
/// what the samples promise (on the paper worlds by 0.3–0.5σ of A, so a plan at P′ = 0.9625
/// met r_min in 93% of simulated episodes). So the plan's chance model is also evaluated on
/// the time integral (the nodes of [`crate::plan::promise::integration_nodes`], the
/// planner's own pool): while
/// its z-score (E A − r_min)/σ_A falls short of z′ = Φ⁻¹(P′) by Δz, the plan is re-solved
/// (warm SCO, [`crate::plan::replan`]) with the sampled constraint at Φ(z + Δz), at most
/// [`INTEGRAL_ROUNDS`] times. The verification's draws take no part in this.
fn plan_chance_constrained(
    problem: &Problem,
    promise: &Promise,
    opts: &PlanOptions,
    q: &QosOptions,
    p: f64,
) -> QosPlan {
    use crate::plan::chance::Chance;
    use crate::stats::{normal_cdf, normal_quantile};
    let target = verified_confidence(p);
    let z_target = normal_quantile(target);
    let with = |pc: f64| PlanOptions {
        chance_confidence: Some(pc),
        ..opts.clone()
    };
    let mut planned_for = target;
    let mut plan_out = plan(problem, promise, &with(planned_for));
    let pool = Chance::for_problem(problem, target);
    let r_min = problem.mission.rate_min_bps;
    let mut rounds = 0;
    while plan_out.feasible() && rounds < INTEGRAL_ROUNDS {
        let nodes = crate::plan::promise::integration_nodes(
            &problem.env,
            &plan_out.waypoints,
            VERIFY_SUBSAMPLES,
            promise.blend.as_ref(),
        );
        let (mean, sigma) =
            crate::plan::sco::chance_moments_nodes_bps(problem, promise, &pool, &nodes);
        let z_fine = if sigma > 0.0 {
            (mean - r_min) / sigma
        } else if mean >= r_min {
            f64::INFINITY
        } else {
            f64::NEG_INFINITY
        };
        if z_fine >= z_target || !z_fine.is_finite() {
            break;
        }
        let raised = normal_cdf(normal_quantile(planned_for) + (z_target - z_fine)).min(0.9995);
        if raised <= planned_for {
            break;
        }
        // The same pool at the raised z.
        let chance = Chance {
            confidence: raised,
            z: normal_quantile(raised),
            factors: pool.factors.clone(),
        };
        let next = crate::plan::replan(
            problem,
            *promise,
            &with(raised),
            Some(&chance),
            &plan_out.waypoints,
        );
        rounds += 1;
        if !next.feasible() {
            // No plan at the raised P′: the last plan stands, and the verification says
            // whether it holds.
            plan_out.message = format!(
                "{} (raising P′ to {raised:.4} for the time integral found no plan: {})",
                plan_out.message, next.message
            );
            break;
        }
        planned_for = raised;
        plan_out = continued(plan_out, next);
    }
    let v = (!plan_out.waypoints.is_empty()).then(|| {
        verify_chance(
            problem,
            promise,
            &plan_out.waypoints,
            VERIFY_TRIALS,
            VERIFY_SEED,
            planned_for,
        )
    });
    let held = plan_out.feasible() && v.is_some_and(|v| v.lower_bound >= p);
    if let Some(v) = &v {
        plan_out.message = format!(
            "{} (QoS {}: chance constraint at P' = {planned_for:.4} after {rounds} re-solve(s) \
             for the time integral; {} of {} independent episodes at the planned path, \
             {VERIFY_SUBSAMPLES} points per slot, met r_min, 95% lower bound {:.4})",
            plan_out.message,
            q.name(),
            v.successes,
            v.trials,
            v.lower_bound
        );
    }
    let o = QosOptions::default();
    let pool = fading_pool(problem.env.m, problem.env.n, o.draws, o.seed);
    let mean = PathAverage::new(
        PathRate::MeanOverPool {
            env: &problem.env,
            pool: &pool,
        },
        Sampling::LikePromise(promise),
    )
    .bps(&plan_out.waypoints);
    QosPlan {
        qos: q.name(),
        margin_bps: 0.0,
        target_bps: problem.mission.rate_min_bps,
        mean_rate_bps: mean,
        success_estimate: v.map(|v| v.success),
        verification: v,
        plans_computed: 1 + rounds,
        qos_held: held,
        plan: plan_out,
    }
}

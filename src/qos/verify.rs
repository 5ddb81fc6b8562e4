//! The calibration and verification of a chance-constrained plan: the probability it is made
//! for ([`verified_confidence`], [`planning_confidence`]) and its check on fading draws
//! independent of the planner's pool ([`verify_chance`]).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::geometry::Vec2;
use crate::plan::{Problem, Promise};
use crate::radio::FadingStats;

use super::ahead::{draw_trials, DrawKey, DrawsAhead};
use crate::stats::{
    binomial_tail, clopper_pearson_lower_bound, clopper_pearson_trials_needed, wilson_lower_bound,
    Confidence,
};

/// Verification trials of a chance-constrained plan (episodes evaluated at the planned path)
/// unless `--qos-trials` sets them ([`QosOptions::trials`](super::QosOptions::trials)).
pub const VERIFY_TRIALS: usize = 1000;

/// Seed of the verification draws (independent of the planner's pool,
/// [`crate::plan::chance::CHANCE_POOL_SEED`], and of the episode seeds).
pub const VERIFY_SEED: u64 = 0x7e51_f1ed;

/// The level of every bound a verification states: one-sided 95%.
pub const BOUND_LEVEL: f64 = 0.95;

/// How a chance-constrained plan fared on independent fading draws.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ChanceVerification {
    /// Episodes evaluated.
    pub trials: usize,
    /// Episodes whose time-averaged rate met r_min.
    pub successes: usize,
    /// successes / trials.
    pub success: f64,
    /// The one-sided 95% Clopper–Pearson (exact) lower bound of the success probability: the
    /// QoS holds when it is ≥ P.
    pub lower_bound: f64,
    /// The one-sided 95% Wilson lower bound of the same count, shown beside it (approximate:
    /// above the exact bound, and not what the verdict rests on).
    pub lower_bound_wilson: f64,
    /// The probability the planner's constraint was set to (above P: [`verified_confidence`],
    /// raised where the time integral fell short).
    pub planned_for: f64,
}

/// A confidence P that `trials` verification trials cannot certify: even all of them
/// successes give a one-sided 95% Clopper–Pearson bound 0.05^(1/trials) below P.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "P = {p} cannot be certified by {trials} verification trials: even {trials} of {trials} \
     successes give a one-sided 95% Clopper–Pearson lower bound of {best:.6}; it needs at least \
     {needed} trials (--qos-trials {needed})"
)]
pub struct Uncertifiable {
    /// The confidence asked.
    pub p: f64,
    /// The trials available.
    pub trials: usize,
    /// The best bound they can give, 0.05^(1/trials).
    pub best: f64,
    /// The fewest trials that can certify P ([`clopper_pearson_trials_needed`]).
    pub needed: u64,
}

/// Ok when `trials` verification trials can certify `p` (some count of successes has a
/// one-sided 95% Clopper–Pearson bound ≥ p), else why not and how many trials it needs.
pub fn check_certifiable(p: f64, trials: usize) -> Result<(), Uncertifiable> {
    fewest_certifying_successes(p, trials).map(|_| ())
}

/// k*: the fewest successes of `trials` whose one-sided 95% Clopper–Pearson bound is ≥ `p`
/// (the bound increases with the count: binary search), or why there is none.
fn fewest_certifying_successes(p: f64, trials: usize) -> Result<usize, Uncertifiable> {
    let cp = |k: usize| clopper_pearson_lower_bound(k, trials, BOUND_LEVEL);
    if trials == 0 || cp(trials) < p {
        return Err(Uncertifiable {
            p,
            trials,
            best: if trials == 0 { 0.0 } else { cp(trials) },
            needed: clopper_pearson_trials_needed(p, BOUND_LEVEL),
        });
    }
    let (mut lo, mut hi) = (0usize, trials); // cp(lo) < p ≤ cp(hi) (cp(0) = 0 < p)
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if cp(mid) >= p {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(hi)
}

/// The smallest x ≥ `p` on a 0.0005 grid below 1 with `holds(x)`, or, where no grid point
/// below 1 holds, the smallest x in (0.9995, 1) with it, found by bisection to the last bit
/// (`holds` is monotone in x and true at 1). None only when no number below 1 holds.
fn smallest_holding(p: f64, holds: impl Fn(f64) -> bool) -> Option<f64> {
    let start = (p * 2000.0).ceil() as u32;
    if let Some(x) = (start..2000)
        .map(|i| f64::from(i) / 2000.0)
        .find(|&x| x >= p && holds(x))
    {
        return Some(x);
    }
    let (mut lo, mut hi) = (p.max(0.9995), 1.0f64);
    loop {
        let mid = 0.5 * (lo + hi);
        if !(mid > lo && mid < hi) {
            return (hi < 1.0).then_some(hi);
        }
        if holds(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
}

/// The probability to plan for so that a plan meeting it exactly would show, over `trials`
/// independent trials, a one-sided 95% Clopper–Pearson bound ≥ `p` in about half of the
/// verifications: the smallest x ≥ p (a 0.0005 grid, then exact above 0.9995) whose expected count
/// ⌊x·trials⌋ reaches k* (the fewest successes certifying p), or, where that needs x = 1
/// (k* = trials), the x at which k* successes have probability ½. An error when `trials`
/// cannot certify `p` at all. (DESIGN §8: a plan at exactly P would verify at P with its
/// bound below P half of the time.)
pub fn planning_confidence(p: f64, trials: usize) -> Result<f64, Uncertifiable> {
    let k_star = fewest_certifying_successes(p, trials)?;
    let n = trials as f64;
    let on_grid = (p * 2000.0).ceil() as u32..2000;
    if let Some(x) = on_grid
        .map(|i| f64::from(i) / 2000.0)
        .find(|&x| x >= p && (x * n).floor() as usize >= k_star)
    {
        return Ok(x);
    }
    smallest_holding(p, |x| binomial_tail(trials, k_star, x) >= 0.5)
        .ok_or_else(|| no_plan_probability(p, trials))
}

/// The power asked of the verification: the probability that the trials of a plan whose
/// success probability is exactly its P′ show a Clopper–Pearson bound ≥ P.
pub const VERIFY_POWER: f64 = 0.9;

/// The probability a `--qos-confidence p` plan verified on `trials` trials is made for: the
/// smallest x ≥ p (a 0.0005 grid, then exact above 0.9995) at which the
/// trials meet, with probability [`VERIFY_POWER`] (exact binomial tail), k*, the fewest
/// successes whose Clopper–Pearson bound is ≥ p. An error when `trials` cannot certify `p`
/// (no k* exists), with the trials it would need.
pub fn verified_confidence(p: f64, trials: usize) -> Result<f64, Uncertifiable> {
    let k_star = fewest_certifying_successes(p, trials)?;
    smallest_holding(p, |x| binomial_tail(trials, k_star, x) >= VERIFY_POWER)
        .ok_or_else(|| no_plan_probability(p, trials))
}

/// The error where k* exists but no probability below 1 in f64 gives the asked chance of
/// reaching it (only for trials far beyond any verification run).
fn no_plan_probability(p: f64, trials: usize) -> Uncertifiable {
    Uncertifiable {
        p,
        trials,
        best: clopper_pearson_lower_bound(trials, trials.max(1), BOUND_LEVEL),
        needed: clopper_pearson_trials_needed(p, BOUND_LEVEL),
    }
}

impl Confidence {
    /// The P′ a plan verified by [`verify_chance`] on `trials` trials is made for:
    /// [`verified_confidence`] of P (at least P, below 1), or why `trials` cannot certify P.
    pub fn verified(self, trials: usize) -> Result<Confidence, Uncertifiable> {
        let x = verified_confidence(self.get(), trials)?;
        Confidence::new(x).map_err(|_| no_plan_probability(self.get(), trials))
    }

    /// The P′ of the re-solves of an episode, whose verification (300 trials,
    /// `pipeline::RESOLVE_VERIFY_TRIALS`) is reported, not enforced: [`planning_confidence`]
    /// of P for a verification of [`VERIFY_TRIALS`] trials, or of the fewest trials that can
    /// certify P where that is more.
    pub fn for_resolves(self) -> Confidence {
        let p = self.get();
        let needed = clopper_pearson_trials_needed(p, BOUND_LEVEL);
        let trials = usize::try_from(needed).map_or(usize::MAX, |n| n.max(VERIFY_TRIALS));
        planning_confidence(p, trials)
            .ok()
            .and_then(|x| Confidence::new(x).ok())
            .unwrap_or(self)
    }
}

/// Sub-intervals per *second* of slot at which [`verify_chance`] integrates the rate along
/// the planned path (the promise's reference), every LOS class change located
/// ([`crate::plan::promise::integration_nodes`]): the time average the simulation measures
/// (DESIGN §7), not the promise's own samples, between which a plan can dip into a shadow
/// unseen. Per slot it is [`verify_subsamples`]: 16 for the shipped worlds' 1 s slots.
pub const VERIFY_SUBSAMPLES: usize = 16;

/// Sub-intervals per slot of [`verify_chance`] and of the time-integral check for slots of
/// `slot_s` seconds: [`VERIFY_SUBSAMPLES`] per second of slot, rounded up, between 1 and
/// [`VERIFY_SUBSAMPLES`] (16 at 1 s and longer, 5 at 0.3 s, 2 at 0.1 s, 1 at 0.01 s). The
/// nodes keep at least the spacing in time (so along the path) of the 1 s slots, as the
/// promise's own sub-samples do ([`crate::plan::promise::los_aware_subsamples`]); 16 per
/// slot whatever its length put 160 nodes in each second of a K = 300 plan, 8 in every
/// 3 cm of a K = 3 000 one.
pub fn verify_subsamples(slot_s: f64) -> usize {
    let per_second = VERIFY_SUBSAMPLES as f64;
    ((per_second * slot_s).ceil() as usize).clamp(1, VERIFY_SUBSAMPLES)
}

/// `trials` episodes at the planned path, each fading block's fading a fresh draw (seeded
/// with `seed`, independent of the planner's pool; the blocks of `radio.coherence_s` the
/// simulation draws, [`Problem::fading_blocks`]): the time average of the rate along the path
/// the promise samples (its reference), on the nodes of
/// [`crate::plan::promise::integration_nodes`] with [`verify_subsamples`] sub-intervals per
/// slot, all points of a block sharing its draw, against r_min. The draws are made in trial order from
/// one generator; the trials are then evaluated in parallel (deterministic).
pub fn verify_chance(
    problem: &Problem,
    promise: &Promise,
    waypoints: &[Vec2],
    trials: usize,
    seed: u64,
    planned_for: f64,
) -> ChanceVerification {
    verify_chance_ahead(problem, promise, waypoints, trials, seed, planned_for, None)
}

/// [`verify_chance`] with its first trials' draws made ahead ([`DrawsAhead::draw`] with the
/// same problem, trials and seed, while the plan was solved): the same verdict, bit for bit.
/// Draws made for another seed, M, N or block count are not used.
pub fn verify_chance_ahead(
    problem: &Problem,
    promise: &Promise,
    waypoints: &[Vec2],
    trials: usize,
    seed: u64,
    planned_for: f64,
    ahead: Option<DrawsAhead>,
) -> ChanceVerification {
    let env = &problem.env;
    let nodes = crate::plan::promise::integration_nodes(
        env,
        waypoints,
        verify_subsamples(problem.mission.slot_s),
        promise.blend.as_ref(),
        problem.fading_blocks(),
    );
    let terms: Vec<(f64, f64, f64)> = nodes
        .iter()
        .map(|n| env.terms(&env.link_with(n.p, n.los)))
        .collect();
    // The simulation's fading blocks (`radio.coherence_s`), numbered from the first one the
    // path meets (a re-solve's problem starts later in the episode).
    let b0 = nodes.iter().map(|n| n.block).min().unwrap_or(0);
    let blocks: Vec<usize> = nodes.iter().map(|n| n.block - b0).collect();
    let weights: Vec<f64> = nodes.iter().map(|n| n.weight).collect();
    let total: f64 = weights.iter().sum();
    let key = DrawKey {
        seed,
        m: env.m,
        n: env.n,
        n_blocks: blocks.iter().max().map_or(0, |b| b + 1),
    };
    let r_min = problem.mission.rate_min_bps;
    let met = |draws: &[Vec<FadingStats>]| -> usize {
        draws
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
            .sum::<usize>()
    };
    // The draws in trial order from the one generator: those made ahead, then a chunk of
    // trials at a time (the memory stays that of the chunk for any K); each chunk's trials in
    // parallel.
    let (mut rng, mut successes, mut done) = match ahead.filter(|a| a.key == key) {
        Some(a) => {
            let n = a.trials.len().min(trials);
            (a.rng, met(&a.trials[..n]), n)
        }
        None => (ChaCha8Rng::seed_from_u64(seed), 0, 0),
    };
    const CHUNK: usize = 64;
    while done < trials {
        let m = CHUNK.min(trials - done);
        successes += met(&draw_trials(&mut rng, m, key));
        done += m;
    }
    let success = successes as f64 / trials.max(1) as f64;
    ChanceVerification {
        trials,
        successes,
        success,
        lower_bound: clopper_pearson_lower_bound(successes, trials, BOUND_LEVEL),
        lower_bound_wilson: wilson_lower_bound(successes, trials, BOUND_LEVEL),
        planned_for,
    }
}

#[cfg(test)]
mod tests {
    use super::verify_subsamples;

    #[test]
    fn verification_nodes_are_sixteen_per_second_of_slot_rounded_up_between_one_and_sixteen() {
        for (slot_s, s) in [
            (1.0, 16),
            (2.0, 16),
            (0.5, 8),
            (0.3, 5),
            (0.1, 2),
            (0.01, 1),
        ] {
            assert_eq!(verify_subsamples(slot_s), s, "slot {slot_s} s");
        }
    }
}

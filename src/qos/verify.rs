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
use crate::stats::{binomial_tail, wilson_lower_bound, Confidence};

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
    /// raised where the time integral fell short)).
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
        if wilson_lower_bound(k, n, 0.95) >= p {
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

impl Confidence {
    /// The P′ a plan verified by [`verify_chance`] is made for: [`verified_confidence`] of P
    /// (at least P, at most 0.9995).
    pub fn verified(self) -> Confidence {
        Confidence::new(verified_confidence(self.get())).expect("P′ lies in [P, 0.9995]")
    }

    /// The P′ of the re-solves of an episode, whose verification (300 trials,
    /// `pipeline::RESOLVE_VERIFY_TRIALS`) is reported, not enforced: [`planning_confidence`]
    /// of P (at least P, at most 0.9995).
    pub fn for_resolves(self) -> Confidence {
        Confidence::new(planning_confidence(self.get())).expect("P′ lies in [P, 0.9995]")
    }
}

/// Sub-intervals per slot at which [`verify_chance`] integrates the rate along the planned
/// path (the promise's reference), every LOS class change located
/// ([`crate::plan::promise::integration_nodes`]): the time average the simulation measures
/// (DESIGN §7), not the promise's own samples, between which a plan can dip into a shadow
/// unseen.
pub const VERIFY_SUBSAMPLES: usize = 16;

/// `trials` episodes at the planned path, each fading block's fading a fresh draw (seeded
/// with `seed`, independent of the planner's pool; the blocks of `radio.coherence_s` the
/// simulation draws, [`Problem::fading_blocks`]): the time average of the rate along the path
/// the promise samples (its reference), on the nodes of
/// [`crate::plan::promise::integration_nodes`] with [`VERIFY_SUBSAMPLES`] sub-intervals per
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
    let env = &problem.env;
    let nodes = crate::plan::promise::integration_nodes(
        env,
        waypoints,
        VERIFY_SUBSAMPLES,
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
        lower_bound: wilson_lower_bound(successes, trials, 0.95),
        planned_for,
    }
}

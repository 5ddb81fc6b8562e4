//! The average rate of a path q_0..q_K, one number in bit/s: *what* is averaged (a
//! [`PathRate`]: the promise's model, the exact mean map, or the mean rate over a fading pool)
//! and *how* (a [`Sampling`]: the paper's (1/K)·Σ_{k=0..K} at the waypoints, the promise's own
//! samples and average, or the trapezoid estimate of the time integral).
//!
//! ```text
//! r̄ = average over the points p of the path of  rate(p)
//! ```
//!
//! [`PathAverage::promised`] is con_Rate's r̄*, the number the planner compares with r_min.

use super::promise::sample_path;
use super::{Problem, Promise};
use crate::geometry::Vec2;
use crate::radio::{paper_average_rate_bps, FadingStats, RadioEnv};
use crate::rate_model::Averaging;

/// What is averaged: a rate at a point of the path (bit/s).
#[derive(Debug, Clone, Copy)]
pub enum PathRate<'a> {
    /// The promise's model r*(d_i, d_a) at the point: the fitted model, or the exact model of
    /// the point's LOS class ([`Promise::rate_bps`]).
    Promised {
        /// The problem (sites, antenna height, LOS test).
        problem: &'a Problem,
        /// The promise whose model is evaluated.
        promise: &'a Promise,
    },
    /// The exact mean radio map B·log2(1 + E\[SNR*\]) ([`RadioEnv::mean_map_rate_bps`]).
    MeanMap(&'a RadioEnv),
    /// The mean rate over a fading pool, E\[B·log2(1 + SNR*)\] over the draws of `pool`, with
    /// exact LOS ([`RadioEnv::pool_mean_rate_bps`]).
    MeanOverPool {
        /// The radio environment.
        env: &'a RadioEnv,
        /// The fading draws ([`crate::radio::fading_pool`]).
        pool: &'a [FadingStats],
    },
}

impl PathRate<'_> {
    /// The rate at `q` (bit/s).
    pub fn at(&self, q: Vec2) -> f64 {
        match *self {
            PathRate::Promised { problem, promise } => promise.rate_bps(problem, q),
            PathRate::MeanMap(env) => env.mean_map_rate_bps(q),
            PathRate::MeanOverPool { env, pool } => env.pool_mean_rate_bps(q, pool).0,
        }
    }
}

/// How the path is sampled and the samples averaged.
#[derive(Debug, Clone, Copy)]
pub enum Sampling<'a> {
    /// At the waypoints q_0..q_K, the paper's (1/K)·Σ_{k=0..K} r_k (eq. avg_rate as written).
    Waypoints,
    /// At the promise's samples ([`Promise::samples`]: its sub-intervals, on its reference),
    /// averaged as the promise averages ([`Promise::average`]).
    LikePromise(&'a Promise),
    /// The time integral (1/(KΔt))·∫ r dt along the path the promise samples (its blended
    /// reference, or the straight segments), by the trapezoid rule on `subsamples`
    /// sub-intervals per slot.
    TimeIntegral {
        /// The promise whose path is followed (its sub-intervals are not used).
        along: &'a Promise,
        /// Sub-intervals per slot (≥ 1; [`super::promise::INTEGRAL_SUBSAMPLES`] for reports).
        subsamples: usize,
    },
}

/// An average rate of a path: [`PathRate`] averaged by [`Sampling`] (module docs).
#[derive(Debug, Clone, Copy)]
pub struct PathAverage<'a> {
    /// What is averaged.
    pub rate: PathRate<'a>,
    /// How.
    pub sampling: Sampling<'a>,
}

impl<'a> PathAverage<'a> {
    /// `rate` averaged by `sampling`.
    pub fn new(rate: PathRate<'a>, sampling: Sampling<'a>) -> PathAverage<'a> {
        PathAverage { rate, sampling }
    }

    /// The promised average r̄* of con_Rate: the promise's model at its samples, averaged as
    /// it averages (for the paper's promise eq. avg_rate2 of the fitted model).
    pub fn promised(problem: &'a Problem, promise: &'a Promise) -> PathAverage<'a> {
        PathAverage::new(
            PathRate::Promised { problem, promise },
            Sampling::LikePromise(promise),
        )
    }

    /// The average rate of `waypoints` (bit/s).
    pub fn bps(&self, waypoints: &[Vec2]) -> f64 {
        let rate = |q: Vec2| self.rate.at(q);
        match self.sampling {
            Sampling::Waypoints => {
                let r: Vec<f64> = waypoints.iter().map(|&q| rate(q)).collect();
                paper_average_rate_bps(&r)
            }
            Sampling::LikePromise(promise) => {
                let samples = promise.samples(waypoints);
                let r: Vec<f64> = if let PathRate::MeanOverPool { .. } = self.rate {
                    // A mean over the pool per sample is dear (one SNR and one log per
                    // draw): the samples run in parallel, collected in order, so the
                    // average is the same bit for bit.
                    use rayon::prelude::*;
                    samples.par_iter().map(|s| rate(s.p)).collect()
                } else {
                    samples.iter().map(|s| rate(s.p)).collect()
                };
                promise.average.average(&r)
            }
            Sampling::TimeIntegral { along, subsamples } => {
                let r: Vec<f64> = sample_path(waypoints, subsamples, along.blend.as_ref())
                    .iter()
                    .map(|s| rate(s.p))
                    .collect();
                Averaging::Trapezoid.average(&r)
            }
        }
    }
}

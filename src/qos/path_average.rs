//! The mean-rate averages of a path over the default QoS pool.

use super::estimate::mean_rate_with_error_bps;
use super::QosOptions;
use crate::geometry::Vec2;
use crate::plan::Promise;
use crate::radio::{fading_pool, paper_average_rate_bps, FadingStats, RadioEnv};

/// The exact mean-rate average of a path with the default pool: eq. avg_rate of
/// E[B·log2(1 + SNR*(q_k))] (bit/s).
pub fn mean_rate_average_bps(env: &RadioEnv, waypoints: &[Vec2]) -> f64 {
    let o = QosOptions::default();
    let pool = fading_pool(env.m, env.n, o.draws, o.seed);
    mean_rate_average_with_pool(env, waypoints, &pool)
}

/// The mean-rate average of a path with a promise's samples and average: E[B·log2(1 +
/// SNR*)] at each sample (default pool), averaged as the promise averages (bit/s). For the
/// paper's promise this is [`mean_rate_average_bps`].
pub fn mean_rate_average_like_bps(env: &RadioEnv, promise: &Promise, waypoints: &[Vec2]) -> f64 {
    let o = QosOptions::default();
    let pool = fading_pool(env.m, env.n, o.draws, o.seed);
    let r: Vec<f64> = promise
        .samples(waypoints)
        .iter()
        .map(|s| mean_rate_with_error_bps(env, s.p, &pool).0)
        .collect();
    promise.average.average(&r)
}

fn mean_rate_average_with_pool(env: &RadioEnv, waypoints: &[Vec2], pool: &[FadingStats]) -> f64 {
    let r: Vec<f64> = waypoints
        .iter()
        .map(|&q| mean_rate_with_error_bps(env, q, pool).0)
        .collect();
    paper_average_rate_bps(&r)
}

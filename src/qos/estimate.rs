//! The estimators over a fading pool: the mean rate at a point, the fraction of Monte Carlo
//! episodes meeting r_min, and the time average of the mean rate along a path.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::QosOptions;
use crate::geometry::Vec2;
use crate::plan::{PathAverage, PathRate, Promise, Sampling};
use crate::radio::{fading_pool, FadingStats, RadioEnv};
use crate::rate_model::Averaging;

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
    if waypoints.is_empty() || pool.is_empty() || episodes == 0 {
        return 0.0;
    }
    let samples = crate::plan::promise::samples_of(waypoints, ESTIMATE_SUBSAMPLES);
    let pts: Vec<Vec2> = samples.iter().map(|s| s.p).collect();
    let table = rate_table(env, &pts, pool);
    let blocks: Vec<usize> = samples.iter().map(crate::plan::sco::sample_block).collect();
    let n_blocks = blocks.last().map_or(0, |b| b + 1);
    let n = samples.len();
    let avg = Averaging::Trapezoid;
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
pub(super) fn mean_rate_integral_with_pool(
    env: &RadioEnv,
    waypoints: &[Vec2],
    pool: &[FadingStats],
) -> f64 {
    let r: Vec<f64> = crate::plan::promise::samples_of(waypoints, ESTIMATE_SUBSAMPLES)
        .iter()
        .map(|s| env.pool_mean_rate_bps(s.p, pool).0)
        .collect();
    Averaging::Trapezoid.average(&r)
}

/// The default QoS fading pool ([`QosOptions::default`]'s draws and seed) for M and N: drawn
/// once a process for each (M, N) and kept (the last [`DEFAULT_POOLS_KEPT`]), since every plan
/// reports its mean rate on it and 4 096 draws take milliseconds: the same draws as
/// `fading_pool` gives.
pub(super) fn default_pool(m: usize, n: usize) -> std::sync::Arc<Vec<FadingStats>> {
    type Kept = Vec<((usize, usize), std::sync::Arc<Vec<FadingStats>>)>;
    static POOLS: std::sync::Mutex<Kept> = std::sync::Mutex::new(Vec::new());
    crate::radio::kept(&POOLS, (m, n), DEFAULT_POOLS_KEPT, || {
        let o = QosOptions::default();
        std::sync::Arc::new(fading_pool(m, n, o.draws, o.seed))
    })
}

/// The default pools [`default_pool`] keeps (98 KB each at 4 096 draws).
const DEFAULT_POOLS_KEPT: usize = 4;

/// E\[B·log2(1 + SNR*)\] of `waypoints` over the default QoS fading pool
/// ([`QosOptions::default`]'s draws and seed), at `promise`'s samples and averaged as it
/// averages (bit/s): the mean-rate figure every plan reports beside its promise.
pub fn mean_rate_like_promise_bps(env: &RadioEnv, promise: &Promise, waypoints: &[Vec2]) -> f64 {
    let pool = default_pool(env.m, env.n);
    PathAverage::new(
        PathRate::MeanOverPool { env, pool: &pool },
        Sampling::LikePromise(promise),
    )
    .bps(waypoints)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The kept default pool is the pool `fading_pool` draws, bit for bit, for each (M, N),
    /// also once another (M, N) was asked for in between, and a second request is served.
    #[test]
    fn the_kept_default_pool_is_the_pool_drawn_anew() {
        let o = QosOptions::default();
        let bits = |p: &[FadingStats]| -> Vec<u64> {
            p.iter()
                .flat_map(|f| [f.hr_l1, f.proj_abs, f.hd_norm2].map(f64::to_bits))
                .collect()
        };
        for (m, n) in [(16, 4), (64, 16), (16, 4)] {
            let kept = default_pool(m, n);
            assert_eq!(
                bits(&kept),
                bits(&fading_pool(m, n, o.draws, o.seed)),
                "M = {m}, N = {n}"
            );
            assert!(
                std::sync::Arc::ptr_eq(&kept, &default_pool(m, n)),
                "served from the pool kept"
            );
        }
    }
}

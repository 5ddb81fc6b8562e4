//! The chance constraint of `--qos-confidence P`: P(episode average ≥ r_min) ≥ P.
//!
//! **Model.** Fading block b's fading is one draw f_b of the statistics (‖h̃_r‖₁, |b̃ᵀh̃_d|,
//! ‖h̃_d‖²), independent across blocks: the blocks of `radio.coherence_s` the simulation draws
//! ([`crate::plan::promise::FadingBlocks`]; one per slot by default). A sample i of the promise at
//! distances (d_i, d_a) in block b has the rate R_i(f_b) = B·log2(1 + SNR_i(f_b)), where SNR_i
//! is the promise's model with each of its three terms scaled by the draw's statistic over its
//! mean (X²/E X², XY/E XY, Z/E Z): for the exact class models this *is* eq. snr_max for that
//! draw. The episode average is A = (1/D)·Σ_b S_b with S_b = Σ_{i∈b} ω_i R_i(f_b), so
//! E A = (1/D)·Σ_b E S_b and Var A = (1/D²)·Σ_b Var S_b (blocks independent). By the central
//! limit theorem over the blocks, P(A ≥ r_min) ≈ Φ((E A − r_min)/σ_A), so
//!
//!   G = Σ_b E S_b − z_P·√(Σ_b Var S_b) ≥ D·r_min,    z_P = Φ⁻¹(P),
//!
//! is the constraint. Means and variances over fading are taken on a fixed, seeded pool of
//! draws (common random numbers: G is a deterministic, smooth function of the distances).
//!
//! **Linearisation.** P4 bounds the first-order expansion of G in the sample distances, as
//! con_Rate4 does: E S_b is convex in the distances (each draw's rate is, by Lemma 2), so its
//! tangent under-estimates it; the σ term's tangent is only a first-order approximation. So
//! the planner checks the exact G of every new iterate and halves the trust region when the
//! approximation let it slip below D·r_min (see `plan::sco_loop`).

use crate::radio::FadingStats;
use crate::rate_model::SnrModel;

mod memo;
use memo::{memo_key, Memo, Moments};

/// The pools of [`Chance::for_problem`] a process keeps, one per (M, N), the oldest dropped:
/// with their memos at most 4 × 16 MiB.
pub const POOLS_KEPT: usize = 4;

/// Fading draws of the planner's pool for the chance constraint.
pub const CHANCE_POOL_DRAWS: usize = 1024;

/// Seed of that pool (independent of the verification draws and of the episode seeds).
pub const CHANCE_POOL_SEED: u64 = 0xc4a9_ce00;

/// The chance constraint's data: z_P and the draws as per-term factors.
#[derive(Debug, Clone)]
pub struct Chance {
    /// The probability P.
    pub confidence: f64,
    /// z_P = Φ⁻¹(P).
    pub z: f64,
    /// Per draw, the factors (X²/E X², XY/E XY, Z/E Z) of the IRS, cross and direct terms:
    /// private and never changed after [`Chance::new`], so the memo that clones share is
    /// the memo of these factors ([`Chance::factors`] reads them).
    factors: Vec<[f64; 3]>,
    /// The last evaluations' moments, shared by the clones at other confidences (the same
    /// pool): see [`Memo`].
    memo: std::sync::Arc<Memo>,
}

use crate::stats::normal_quantile;

/// How the chance-constrained plan's tail P(A < r_min) is judged on the time integral before
/// it is verified (`--chance-tail`): the planner's constraint in P4 is E A − z·σ_A either way;
/// this decides whether the plan is re-solved at a raised z.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ChanceTail {
    /// The normal approximation: the z-score (E A − r_min)/σ_A over the pool against
    /// Φ⁻¹(P′). Weak where A is a sum of few left-skewed block terms (long coherence, the
    /// last slots of an episode).
    Normal,
    /// The empirical quantile, distribution-free: the fraction of [`EMPIRICAL_EPISODES`]
    /// episodes, each block's draw taken uniformly from the pool, whose time average meets
    /// r_min, against P′ (as a z-score, Φ⁻¹ of the fraction).
    #[default]
    Empirical,
}

impl ChanceTail {
    /// `normal` or `empirical`.
    pub fn name(self) -> &'static str {
        match self {
            ChanceTail::Normal => "normal",
            ChanceTail::Empirical => "empirical",
        }
    }
}

/// Episodes of the empirical tail check ([`ChanceTail::Empirical`]): the fraction's standard
/// error at P′ = 0.97 is 0.0012.
pub const EMPIRICAL_EPISODES: usize = 20_000;

/// Seed of the empirical check's block picks (independent of the verification draws).
pub const EMPIRICAL_SEED: u64 = 0xe3b1_7a11;

impl Chance {
    /// The constraint for probability `confidence` with `m` IRS elements and `n` antennas, on
    /// a pool of `draws` seeded with `seed`.
    pub fn new(confidence: f64, m: usize, n: usize, draws: usize, seed: u64) -> Chance {
        let (mf, nf) = (m as f64, n as f64);
        let pi4 = std::f64::consts::FRAC_PI_4;
        let e_x2 = mf + mf * (mf - 1.0) * pi4;
        let e_xy = mf * pi4;
        let ratio = |x: f64, e: f64| if e > 0.0 { x / e } else { 0.0 };
        let factors = crate::radio::fading_pool(m, n, draws.max(2), seed)
            .iter()
            .map(|f: &FadingStats| {
                [
                    ratio(f.hr_l1 * f.hr_l1, e_x2),
                    ratio(f.hr_l1 * f.proj_abs, e_xy),
                    ratio(f.hd_norm2, nf),
                ]
            })
            .collect();
        Chance {
            confidence,
            z: normal_quantile(confidence),
            factors,
            memo: std::sync::Arc::default(),
        }
    }

    /// The planner's constraint for probability `confidence` on `problem`'s M and N, on the
    /// pool of [`CHANCE_POOL_DRAWS`] draws seeded with [`CHANCE_POOL_SEED`]. The pool of each
    /// (M, N) is drawn once in a process and kept, with its memo, for every later plan, raise
    /// and re-solve on it (the last [`POOLS_KEPT`]): the same draws as a new pool, so the
    /// same plans.
    pub fn for_problem(problem: &crate::plan::Problem, confidence: f64) -> Chance {
        static POOLS: std::sync::Mutex<Vec<((usize, usize), Chance)>> =
            std::sync::Mutex::new(Vec::new());
        let (m, n) = (problem.env.m, problem.env.n);
        crate::radio::kept(&POOLS, (m, n), POOLS_KEPT, || {
            Chance::new(confidence, m, n, CHANCE_POOL_DRAWS, CHANCE_POOL_SEED)
        })
        .at_confidence(confidence)
    }

    /// Per draw of the pool, the factors (X²/E X², XY/E XY, Z/E Z) of the IRS, cross and direct
    /// terms.
    pub fn factors(&self) -> &[[f64; 3]] {
        &self.factors
    }

    /// The same pool at probability `confidence` (z = Φ⁻¹ of it).
    pub fn at_confidence(&self, confidence: f64) -> Chance {
        Chance {
            confidence,
            z: normal_quantile(confidence),
            factors: self.factors.clone(),
            memo: self.memo.clone(),
        }
    }

    /// The three terms of `model`'s SNR at distances (d_i, d_a) before the fading factors:
    /// (a·d_i^−ν, b·√(d_i^−ν·d_a^−μ), c·d_a^−μ).
    fn terms(model: &SnrModel, d_i: f64, d_a: f64) -> (f64, f64, f64) {
        let gi = d_i.powf(-model.nu);
        let ga = d_a.powf(-model.mu);
        let cross = (gi * ga).sqrt();
        (model.a * gi, model.b * cross, model.c * ga)
    }

    /// Per draw d of the pool, in order, `f(d, R_d)` with R_d the rate of `model` at distances
    /// (d_i, d_a) under draw d: B/ln 2 · ln(1 + s·(f₀·t_a + f₁·t_b + f₂·t_c)), the logarithms
    /// taken a chunk of draws at a time by the vectorised [`crate::ln1p::ln_1p_into`].
    fn for_each_rate(&self, model: &SnrModel, d_i: f64, d_a: f64, mut f: impl FnMut(usize, f64)) {
        const CHUNK: usize = 256;
        let (ta, tb, tc) = Self::terms(model, d_i, d_a);
        let k = model.bandwidth_hz / std::f64::consts::LN_2;
        let s = model.snr_scale;
        let (mut snr, mut ln) = ([0.0; CHUNK], [0.0; CHUNK]);
        for (c, xs) in self.factors.chunks(CHUNK).enumerate() {
            let (snr, ln) = (&mut snr[..xs.len()], &mut ln[..xs.len()]);
            for (v, x) in snr.iter_mut().zip(xs) {
                *v = s * (x[0] * ta + x[1] * tb + x[2] * tc);
            }
            crate::ln1p::ln_1p_into(snr, ln);
            for (j, l) in ln.iter().enumerate() {
                f(c * CHUNK + j, k * l);
            }
        }
    }

    /// Per draw d of the pool, in order, `f(d, ∂R_d/∂d_i, ∂R_d/∂d_a)` at distances (d_i, d_a):
    /// the derivatives of [`Chance::for_each_rate`]'s rates, without the logarithm.
    fn for_each_rate_gradient(
        &self,
        model: &SnrModel,
        d_i: f64,
        d_a: f64,
        mut f: impl FnMut(usize, f64, f64),
    ) {
        let (ta, tb, tc) = Self::terms(model, d_i, d_a);
        // ∂/∂d_i of each term: −ν·a·gi/d_i, −½ν·b·cross/d_i, 0; ∂/∂d_a: 0, −½μ·b·cross/d_a,
        // −μ·c·ga/d_a.
        let (dai, dbi) = (-model.nu * ta / d_i, -0.5 * model.nu * tb / d_i);
        let (dba, dca) = (-0.5 * model.mu * tb / d_a, -model.mu * tc / d_a);
        let k = model.bandwidth_hz / std::f64::consts::LN_2;
        let s = model.snr_scale;
        for (d, x) in self.factors.iter().enumerate() {
            let snr = s * (x[0] * ta + x[1] * tb + x[2] * tc);
            let inv = k * s / (1.0 + snr);
            f(
                d,
                inv * (x[0] * dai + x[1] * dbi),
                inv * (x[1] * dba + x[2] * dca),
            );
        }
    }

    /// Per draw, the block sum S_b = Σ_{i∈b} ω_i R_i(f) of the samples `block`, each draw's
    /// terms added in sample order (from −0.0, as `Iterator::sum` does).
    fn draw_sums(&self, block: &[(usize, f64, &SnrModel, f64, f64)]) -> Vec<f64> {
        let mut sb = vec![-0.0; self.factors.len()];
        for &(_, w, m, di, da) in block {
            self.for_each_rate(m, di, da, |d, r| sb[d] += w * r);
        }
        sb
    }

    /// (Σ_b E S_b, √(Σ_b Var S_b)) of samples (block, weight ω, model, d_i, d_a) sorted by
    /// block: the two moments [`Chance::evaluate`] combines into G, with the same arithmetic
    /// in the same order (so G = mean − z·σ from these is G bit for bit), without the
    /// gradient. Blocks are independent and run in parallel; their sums are taken in order.
    pub fn moments(&self, samples: &[(usize, f64, &SnrModel, f64, f64)]) -> (f64, f64) {
        use rayon::prelude::*;
        let key = memo_key(samples);
        if let Some(m) = self.memo.get(&key, false) {
            return (m.sum_mean, m.sum_var.sqrt());
        }
        let inv_n = 1.0 / self.factors.len() as f64;
        let per_block: Vec<(f64, f64)> = block_ranges(samples)
            .par_iter()
            .map(|&(i, j)| {
                let sb = self.draw_sums(&samples[i..j]);
                let mean = sb.iter().sum::<f64>() * inv_n;
                let var = sb.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() * inv_n;
                (mean, var)
            })
            .collect();
        let (mut sum_mean, mut sum_var) = (0.0, 0.0);
        for (m, v) in per_block {
            sum_mean += m;
            sum_var += v;
        }
        let grads = None;
        let kept = Moments {
            sum_mean,
            sum_var,
            grads,
        };
        self.memo.put(key, std::sync::Arc::new(kept));
        (sum_mean, sum_var.sqrt())
    }

    /// G = Σ_b E S_b − z·√(Σ_b Var S_b) and its gradient in each sample's (d_i, d_a), for
    /// samples (block, weight ω, model, d_i, d_a) sorted by block. Blocks are independent and
    /// run in parallel (`Chance::block_terms`); their moments are summed in block order, so
    /// the result does not depend on the thread count.
    pub fn evaluate(&self, samples: &[(usize, f64, &SnrModel, f64, f64)]) -> (f64, Vec<[f64; 2]>) {
        let key = memo_key(samples);
        let m = match self.memo.get(&key, true) {
            Some(m) => m,
            None => {
                let m = std::sync::Arc::new(self.moments_with_gradients(samples));
                self.memo.put(key, m.clone());
                m
            }
        };
        let Some((g_mean, g_var)) = &m.grads else {
            unreachable!("an evaluation with derivatives keeps them");
        };
        let sigma = m.sum_var.sqrt();
        let g = m.sum_mean - self.z * sigma;
        let dsig = if sigma > 0.0 { 0.5 / sigma } else { 0.0 };
        let grad = g_mean
            .iter()
            .zip(g_var)
            .map(|(m, v): (&[f64; 2], &[f64; 2])| {
                [m[0] - self.z * dsig * v[0], m[1] - self.z * dsig * v[1]]
            })
            .collect();
        (g, grad)
    }

    /// [`Chance::evaluate`]'s z-free part: the blocks' moments and their gradients, blocks in
    /// parallel ([`Chance::block_terms`]) and summed in block order.
    fn moments_with_gradients(&self, samples: &[(usize, f64, &SnrModel, f64, f64)]) -> Moments {
        use rayon::prelude::*;
        let per_block: Vec<BlockTerms> = block_ranges(samples)
            .par_iter()
            .map(|&(i, j)| self.block_terms(&samples[i..j]))
            .collect();
        let mut sum_mean = 0.0;
        let mut sum_var = 0.0;
        // ∂(Σ E S)/∂d and ∂(Σ Var S)/∂d per sample, in sample order.
        let mut g_mean = Vec::with_capacity(samples.len());
        let mut g_var = Vec::with_capacity(samples.len());
        for b in per_block {
            sum_mean += b.mean;
            sum_var += b.var;
            g_mean.extend(b.g_mean);
            g_var.extend(b.g_var);
        }
        Moments {
            sum_mean,
            sum_var,
            grads: Some((g_mean, g_var)),
        }
    }

    /// One fading block's share of [`Chance::evaluate`]: E S_b, Var S_b and, per sample of
    /// the block, ∂E S_b/∂(d_i, d_a) and ∂Var S_b/∂(d_i, d_a).
    fn block_terms(&self, block: &[(usize, f64, &SnrModel, f64, f64)]) -> BlockTerms {
        let inv_n = 1.0 / self.factors.len() as f64;
        // S_b per draw; then, per sample, the derivatives (two passes: no per-sample table of
        // the pool's rates, 24 bytes a draw and a sample).
        let sb = self.draw_sums(block);
        let mean = sb.iter().sum::<f64>() * inv_n;
        let var = sb.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() * inv_n;
        let mut g_mean = Vec::with_capacity(block.len());
        let mut g_var = Vec::with_capacity(block.len());
        for &(_, w, m, di, da) in block {
            let mut gm = [0.0; 2];
            let mut gv = [0.0; 2];
            self.for_each_rate_gradient(m, di, da, |d, r_i, r_a| {
                let c = sb[d] - mean;
                for (t, r) in [r_i, r_a].into_iter().enumerate() {
                    gm[t] += w * r;
                    gv[t] += 2.0 * c * w * r;
                }
            });
            g_mean.push([gm[0] * inv_n, gm[1] * inv_n]);
            g_var.push([gv[0] * inv_n, gv[1] * inv_n]);
        }
        BlockTerms {
            mean,
            var,
            g_mean,
            g_var,
        }
    }

    /// Per fading block of `samples` (block, weight ω, model, d_i, d_a, sorted by block), the
    /// block sum S_b = Σ_{i∈b} ω_i R_i(f) for each draw f of the pool.
    pub fn block_sums(&self, samples: &[(usize, f64, &SnrModel, f64, f64)]) -> Vec<Vec<f64>> {
        use rayon::prelude::*;
        let nd = self.factors.len();
        let ranges = block_ranges(samples);
        ranges
            .par_iter()
            .map(|&(i, j)| {
                let mut sb = vec![0.0; nd];
                for &(_, w, m, di, da) in &samples[i..j] {
                    self.for_each_rate(m, di, da, |d, r| sb[d] += w * r);
                }
                sb
            })
            .collect()
    }

    /// The empirical tail ([`ChanceTail::Empirical`]): of `episodes` episodes, each block's
    /// draw picked uniformly from the pool (ChaCha8 seeded with `seed`, in episode and block
    /// order), how many have Σ_b S_b ≥ `threshold` (the samples' Σ ω·r_min).
    ///
    /// With a pool of 2^j draws (the planner's 1 024) every pick takes exactly one 32-bit word
    /// of the stream (rand's `random_range` over a power-of-two range never rejects), so
    /// episode e's picks are words e·B .. (e + 1)·B of it (B blocks): chunks of episodes then
    /// run in parallel, each from its word position, with the same picks and sums as the
    /// serial loop ([`empirical_successes_serial`], which other pool sizes take).
    pub fn empirical_successes(
        &self,
        samples: &[(usize, f64, &SnrModel, f64, f64)],
        threshold: f64,
        episodes: usize,
        seed: u64,
    ) -> usize {
        use rayon::prelude::*;
        let sums = self.block_sums(samples);
        let nd = self.factors.len();
        if !nd.is_power_of_two() || u32::try_from(nd).is_err() || sums.is_empty() {
            return empirical_successes_serial(&sums, threshold, episodes, seed);
        }
        let words_per_episode = sums.len() as u128;
        let chunks: Vec<(usize, usize)> = (0..episodes)
            .step_by(EMPIRICAL_CHUNK)
            .map(|e0| (e0, (e0 + EMPIRICAL_CHUNK).min(episodes)))
            .collect();
        chunks
            .par_iter()
            .map(|&(e0, e1)| {
                use rand::{Rng, SeedableRng};
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
                rng.set_word_pos(e0 as u128 * words_per_episode);
                // `random_range(0..nd)` of a word w, nd a power of two: the high word of
                // w·nd (Canon's method; the low word never exceeds −nd, so it draws no other
                // word). Episodes EPISODE_GROUP at a time: their words drawn in order, then
                // their sums taken side by side, each over the blocks in order from −0.0 as
                // `Iterator::sum` takes it, so each sum is the serial loop's bit for bit.
                let pick = |w: u32| ((u64::from(w) * nd as u64) >> 32) as usize;
                let n_b = sums.len();
                let mut words = vec![0u32; EPISODE_GROUP * n_b];
                let (mut met, mut e) = (0, e0);
                while e < e1 {
                    let g = (e1 - e).min(EPISODE_GROUP);
                    for w in &mut words[..g * n_b] {
                        *w = rng.next_u32();
                    }
                    let mut acc = [-0.0f64; EPISODE_GROUP];
                    for (b, sb) in sums.iter().enumerate() {
                        for (q, a) in acc[..g].iter_mut().enumerate() {
                            *a += sb[pick(words[q * n_b + b])];
                        }
                    }
                    met += acc[..g].iter().filter(|&&a| a >= threshold).count();
                    e += g;
                }
                met
            })
            .sum()
    }
}

/// Episodes of one parallel chunk of [`Chance::empirical_successes`].
const EMPIRICAL_CHUNK: usize = 2_000;

/// Episodes of [`Chance::empirical_successes`] summed side by side (independent chains of
/// additions, which the CPU overlaps).
const EPISODE_GROUP: usize = 4;

/// [`Chance::empirical_successes`] on the block sums `sums`, one episode after the other from
/// one generator: the definition, for any pool size.
pub fn empirical_successes_serial(
    sums: &[Vec<f64>],
    threshold: f64,
    episodes: usize,
    seed: u64,
) -> usize {
    use rand::{RngExt, SeedableRng};
    let Some(nd) = sums.first().map(Vec::len) else {
        return if 0.0 >= threshold { episodes } else { 0 };
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..episodes)
        .filter(|_| {
            let a: f64 = sums.iter().map(|sb| sb[rng.random_range(0..nd)]).sum();
            a >= threshold
        })
        .count()
}

/// One fading block's moments and their gradients ([`Chance::block_terms`]).
struct BlockTerms {
    mean: f64,
    var: f64,
    g_mean: Vec<[f64; 2]>,
    g_var: Vec<[f64; 2]>,
}

/// The chance value G of one path and its gradient per chance term ([`Chance::evaluate`] on
/// the terms of `plan::sco::chance_args`), kept with the path it was evaluated at: the SCO
/// checks each new iterate by G and linearises the next P4 around the same path, so one
/// evaluation serves both.
#[derive(Debug, Clone)]
pub struct ChanceAt {
    /// The path q_0..q_K.
    pub waypoints: Vec<crate::geometry::Vec2>,
    /// G (bit/s, summed over the samples' weights).
    pub g: f64,
    /// ∂G/∂(d_i, d_a) per chance term.
    pub grad: Vec<[f64; 2]>,
    /// G over the average's denominator: [`crate::plan::sco::chance_rate_bps`] bit for bit.
    pub rate_bps: f64,
}

/// The index ranges [i, j) of `samples` (sorted by block) that share one fading block.
fn block_ranges(samples: &[(usize, f64, &SnrModel, f64, f64)]) -> Vec<(usize, usize)> {
    let mut ranges = Vec::new();
    let mut i = 0;
    while i < samples.len() {
        let mut j = i;
        while j < samples.len() && samples[j].0 == samples[i].0 {
            j += 1;
        }
        ranges.push((i, j));
        i = j;
    }
    ranges
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pool is drawn once a process: a second plan on the same (M, N), at another P,
    /// gets the kept pool and its memo, not a new draw.
    #[test]
    fn a_second_plan_gets_the_kept_pool_and_its_memo() {
        let world = crate::world::World::from_file("worlds/paper.toml").expect("the paper world");
        let problem = crate::plan::Problem::from_world(&world);
        let (a, b) = (
            Chance::for_problem(&problem, 0.95),
            Chance::for_problem(&problem, 0.99),
        );
        assert!(
            std::sync::Arc::ptr_eq(&a.memo, &b.memo),
            "the kept pool's memo"
        );
        assert_eq!(a.factors, b.factors);
        assert_eq!(b.z.to_bits(), normal_quantile(0.99).to_bits());
    }
}

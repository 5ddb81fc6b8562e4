//! The search: random search on θ ∈ [0, 1]^d for the first [`RANDOM_FRACTION`] of the budget,
//! then the cross-entropy method, in generations of [`GENERATION`] evaluations run in parallel,
//! until an evaluation has ρ < 0 or the budget is spent.
//!
//! The cross-entropy method keeps the [`ELITE_FRACTION`] of the last population with the
//! lowest ρ (the first population is the whole random phase), fits an independent Gaussian to
//! each dimension of the elite (mean and standard deviation, the deviation at least
//! [`MIN_SIGMA`]), smooths it with the previous fit (weight [`SMOOTHING`] on the new one), and
//! draws the next generation from it, each value folded back into [0, 1] by reflection.
//!
//! Every θ is drawn from one ChaCha8 stream (the shard's index) of `--seed` before its
//! generation runs, and a generation's results are taken in index order, so the search is the
//! same for any thread count, and a resumed search (whose evaluations come from the journal)
//! draws the same θ.
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use super::eval::Outcome;
use super::journal::Journal;
use super::Evaluation;
use crate::cancel::CancelToken;
use crate::experiments::ExperimentError;
use crate::pipeline::PipelineError;

/// Evaluations per generation.
pub const GENERATION: usize = 20;
/// Share of the budget spent on random search (at least one generation).
pub const RANDOM_FRACTION: f64 = 0.4;
/// Share of a population kept as the elite (at least 2).
pub const ELITE_FRACTION: f64 = 0.15;
/// Least standard deviation of a refitted dimension.
pub const MIN_SIGMA: f64 = 0.05;
/// Weight of a new fit against the previous one.
pub const SMOOTHING: f64 = 0.7;

/// What a search did.
#[derive(Debug, Clone)]
pub struct SearchResult {
    /// Every evaluation, in index order.
    pub evaluations: Vec<Evaluation>,
    /// How many came from the journal.
    pub resumed: usize,
    /// Generations run by the cross-entropy method.
    pub cem_generations: usize,
}

impl SearchResult {
    /// The first evaluation with ρ < 0.
    pub fn failure(&self) -> Option<&Evaluation> {
        self.evaluations.iter().find(|e| e.outcome.rho < 0.0)
    }

    /// The evaluation with the least ρ (the first of equals).
    pub fn best(&self) -> Option<&Evaluation> {
        self.evaluations
            .iter()
            .min_by(|a, b| a.outcome.rho.total_cmp(&b.outcome.rho))
    }
}

/// A per-dimension Gaussian.
#[derive(Debug, Clone)]
struct Fit {
    mean: Vec<f64>,
    sigma: Vec<f64>,
}

/// Folds `x` into [0, 1] by reflection.
fn reflect(x: f64) -> f64 {
    let y = x.rem_euclid(2.0);
    if y > 1.0 {
        2.0 - y
    } else {
        y
    }
}

impl Fit {
    /// The uniform distribution's mean and deviation.
    fn uniform(d: usize) -> Fit {
        Fit {
            mean: vec![0.5; d],
            sigma: vec![(1.0f64 / 12.0).sqrt(); d],
        }
    }

    fn sample(&self, rng: &mut ChaCha8Rng) -> Vec<f64> {
        self.mean
            .iter()
            .zip(&self.sigma)
            .map(|(m, s)| {
                let z: f64 = StandardNormal.sample(rng);
                reflect(m + s * z)
            })
            .collect()
    }

    /// The fit to the elite of `population`, smoothed with `self`.
    fn refit(&self, population: &[Evaluation]) -> Fit {
        let mut order: Vec<&Evaluation> = population.iter().collect();
        order.sort_by(|a, b| {
            a.outcome
                .rho
                .total_cmp(&b.outcome.rho)
                .then(a.index.cmp(&b.index))
        });
        let n = ((ELITE_FRACTION * population.len() as f64).ceil() as usize)
            .max(2)
            .min(order.len());
        let elite = &order[..n];
        let d = self.mean.len();
        let mut fit = self.clone();
        for j in 0..d {
            let m = elite.iter().map(|e| e.theta[j]).sum::<f64>() / n as f64;
            let v = elite.iter().map(|e| (e.theta[j] - m).powi(2)).sum::<f64>() / n as f64;
            fit.mean[j] = SMOOTHING * m + (1.0 - SMOOTHING) * self.mean[j];
            fit.sigma[j] =
                (SMOOTHING * v.sqrt() + (1.0 - SMOOTHING) * self.sigma[j]).max(MIN_SIGMA);
        }
        fit
    }
}

/// Runs the search over `d` dimensions with `budget` evaluations; `evaluate` runs one θ
/// (index, θ), `journal` holds what is done and records what is new, `progress` is told the
/// evaluations done; `cancel` stops it between generations.
#[allow(clippy::too_many_arguments)]
pub fn search(
    d: usize,
    budget: usize,
    seed: u64,
    stream: u64,
    evaluate: &(dyn Fn(&[f64]) -> Result<Outcome, ExperimentError> + Sync),
    journal: &mut Journal,
    progress: &(dyn Fn(usize) + Sync),
    cancel: &CancelToken,
) -> Result<SearchResult, ExperimentError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    let n_random = ((RANDOM_FRACTION * budget as f64).ceil() as usize)
        .max(GENERATION)
        .min(budget);
    let mut fit = Fit::uniform(d);
    let mut all: Vec<Evaluation> = Vec::new();
    let (mut resumed, mut cem_generations) = (0, 0);
    while all.len() < budget {
        if cancel.is_cancelled() {
            return Err(ExperimentError::Pipeline(PipelineError::Interrupted {
                stage: format!("the search after {} evaluation(s)", all.len()),
            }));
        }
        let random = all.len() < n_random;
        let size = if random {
            GENERATION.min(n_random - all.len())
        } else {
            cem_generations += 1;
            GENERATION.min(budget - all.len())
        };
        let thetas: Vec<Vec<f64>> = (0..size)
            .map(|_| {
                if random {
                    (0..d).map(|_| rng.random::<f64>()).collect()
                } else {
                    fit.sample(&mut rng)
                }
            })
            .collect();
        let start = all.len();
        let results: Vec<Result<(Evaluation, bool), ExperimentError>> = thetas
            .into_par_iter()
            .enumerate()
            .map(|(i, theta)| {
                let index = start + i;
                let (outcome, cached) = match journal.get(index, &theta) {
                    Some(o) => (o, true),
                    None => (evaluate(&theta)?, false),
                };
                Ok((
                    Evaluation {
                        index,
                        theta,
                        outcome,
                    },
                    cached,
                ))
            })
            .collect();
        let mut generation = Vec::with_capacity(size);
        let mut first_error = None;
        for r in results {
            match r {
                Ok((e, cached)) => {
                    resumed += usize::from(cached);
                    generation.push(e);
                }
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        // What completed is kept even when an evaluation failed or was interrupted.
        journal.append(&generation)?;
        if let Some(e) = first_error {
            return Err(e);
        }
        all.extend(generation);
        progress(all.len());
        if all[start..].iter().any(|e| e.outcome.rho < 0.0) {
            break;
        }
        if all.len() >= n_random {
            let population = if random { &all[..] } else { &all[start..] };
            fit = fit.refit(population);
        }
    }
    Ok(SearchResult {
        evaluations: all,
        resumed,
        cem_generations,
    })
}

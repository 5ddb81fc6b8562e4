//! The chance constraint's row ([`crate::plan::chance`]), linearised at the previous
//! iterate: G0 + Σ ∂G/∂d·(d − d0) ≥ D·r_min, i.e. Σ_i (c_a,i t_a,i + c_i,i t_i,i) ≤
//! G0 + Σ_i (c_a,i d_a,i⁰ + c_i,i d_i,i⁰) − D·r_min with c = −∂G/∂d ≥ 0, on the distances of
//! the rate row (appended with it by `rate::DistanceEpigraphs::append_rows`).

use super::layout::{Around, Columns};
use crate::plan::chance::{Chance, ChanceAt};
use crate::plan::sco::chance_args;

/// The chance row's weights and constant (all zero without the chance constraint).
pub(super) struct ChanceRow {
    /// c_a,i ≥ 0 per sample.
    pub c_a: Vec<f64>,
    /// c_i,i ≥ 0 per sample.
    pub c_i: Vec<f64>,
    /// The right-hand side (bit/s).
    pub constant: f64,
    /// Whether the constraint is imposed.
    pub imposed: bool,
}

impl ChanceRow {
    /// Linearises G around `at` when `chance` is set, reusing `known` (G and its gradient
    /// evaluated by `plan::sco::chance_at`) when it was taken at `at`'s path.
    pub fn linearise(
        at: &Around,
        cols: &Columns,
        chance: Option<&Chance>,
        known: Option<&ChanceAt>,
    ) -> ChanceRow {
        let n_samples = at.samples.len();
        let mut row = ChanceRow {
            c_a: vec![0.0; n_samples],
            c_i: vec![0.0; n_samples],
            constant: 0.0,
            imposed: chance.is_some(),
        };
        if let Some(ch) = chance {
            let (args, owners) = chance_args(at.problem, at.promise, &at.samples, &at.classes);
            let (g0, grad) = match known {
                Some(k) if k.waypoints == at.prev && k.grad.len() == args.len() => {
                    (k.g, k.grad.clone())
                }
                _ => ch.evaluate(&args),
            };
            row.constant = g0 - at.denom() * at.problem.mission.rate_min_bps;
            // A sample on a fading-block boundary has a term in each block: its gradient is
            // the sum of the two.
            let mut g = vec![[0.0; 2]; n_samples];
            let mut dist = vec![(0.0, 0.0); n_samples];
            for ((gr, a), &i) in grad.iter().zip(&args).zip(&owners) {
                g[i][0] += gr[0];
                g[i][1] += gr[1];
                dist[i] = (a.3, a.4);
            }
            for (i, smp) in at.samples.iter().enumerate() {
                if at.sample_var(cols, smp) {
                    let (di, da) = dist[i];
                    row.c_i[i] = (-g[i][0]).max(0.0);
                    row.c_a[i] = (-g[i][1]).max(0.0);
                    row.constant += row.c_i[i] * di + row.c_a[i] * da;
                }
            }
        }
        row
    }
}

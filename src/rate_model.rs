//! The rate models the planner can promise on (DESIGN §6.1).
//!
//! - [`RateModelKind::Paper`]: the paper's one LOS-blind eq. snr_max_est fitted to the radio map
//!   ([`fit`](crate::internals::fit)), averaged by eq. avg_rate as written ((1/K)·Σ_{k=0..K}).
//! - [`RateModelKind::LosAware`]: one eq. snr_max_est per LOS class. Within a class (robot→IRS
//!   LOS or NLOS, robot→AP LOS or NLOS) the paper's own closed-form mean SNR *is* that form,
//!   with known coefficients:
//!
//!   E\[SNR*\] = (p_t/σ²)·(A d_i^−ν + B d_i^−ν/2 d_a^−μ/2 + C d_a^−μ),
//!   A = Nργ²(M + M(M−1)π/4), B = 2√N ργ·Mπ/4, C = ρN,
//!
//!   with ν, μ the exponents of the class ([`exact_class_models`]). The rate of that model at a
//!   point of its class is the exact-map rate B·log2(1 + E\[SNR*\]) there. Where a map comes from
//!   elsewhere the same form is fitted per class ([`crate::fit::fit_map_per_class`]).

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::radio::{LosClass, LosState, RadioEnv};

/// A model of the form of eq. snr_max_est (fitted to a map by [`fit`](crate::internals::fit), or exact per LOS
/// class by [`exact_class_models`]), with the constants it needs to give rates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SnrModel {
    /// Â (m^ν̂).
    pub a: f64,
    /// B̂.
    pub b: f64,
    /// Ĉ (m^μ̂).
    pub c: f64,
    /// ν̂.
    pub nu: f64,
    /// μ̂.
    pub mu: f64,
    /// p_t/σ² (linear).
    pub snr_scale: f64,
    /// B_w (Hz).
    pub bandwidth_hz: f64,
}

impl SnrModel {
    /// SNR̂*(d_i, d_a), linear (eq. snr_max_est).
    pub fn snr(&self, d_i: f64, d_a: f64) -> f64 {
        let gi = d_i.powf(-self.nu);
        let ga = d_a.powf(-self.mu);
        self.snr_scale * (self.a * gi + self.b * (gi * ga).sqrt() + self.c * ga)
    }

    /// r*(d_i, d_a) = B·log2(1 + SNR̂*) (bit/s).
    pub fn rate_bps(&self, d_i: f64, d_a: f64) -> f64 {
        crate::radio::rate_bps(self.bandwidth_hz, self.snr(d_i, d_a))
    }

    /// (∂r*/∂d_i, ∂r*/∂d_a) in bit/s per metre (eqs. rate_dev1, rate_dev2 times B_w, each
    /// paired with its own distance: DESIGN §3.3). Both are ≤ 0.
    pub fn rate_gradient(&self, d_i: f64, d_a: f64) -> (f64, f64) {
        let gi = d_i.powf(-self.nu);
        let ga = d_a.powf(-self.mu);
        let cross = self.b * (gi * ga).sqrt();
        let snr = self.snr_scale * (self.a * gi + cross + self.c * ga);
        let k = self.bandwidth_hz * self.snr_scale / (std::f64::consts::LN_2 * (1.0 + snr));
        let di = -(self.nu * self.a * gi + 0.5 * self.nu * cross) / d_i;
        let da = -(self.mu * self.c * ga + 0.5 * self.mu * cross) / d_a;
        (k * di, k * da)
    }
}

/// Which rate model the planner promises on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RateModelKind {
    /// The paper's LOS-blind fit of eq. snr_max_est, with the paper's average.
    Paper,
    /// The exact model of each LOS class (DESIGN §6.1), with the trapezoid average.
    #[default]
    LosAware,
}

impl RateModelKind {
    /// `paper` or `los-aware`.
    pub fn name(self) -> &'static str {
        match self {
            RateModelKind::Paper => "paper",
            RateModelKind::LosAware => "los-aware",
        }
    }
}

/// How the K+1 waypoint rates become the average the constraint bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Averaging {
    /// eq. avg_rate as written: (1/K)·Σ_{k=0..K} r_k (DESIGN §3.9: inflated by (K+1)/K).
    Paper,
    /// The trapezoid rule of the time average, weights (½, 1, …, 1, ½)/K (DESIGN §3.9).
    Trapezoid,
}

impl Averaging {
    /// The weight of sample `k` of `n` equally spaced samples (k = 0..n−1) spanning n − 1
    /// intervals: paper 1/(n−1) each, trapezoid ½/(n−1) at both ends.
    pub fn weight(self, k: usize, n: usize) -> f64 {
        if n < 2 {
            return 1.0;
        }
        let w = 1.0 / (n - 1) as f64;
        match self {
            Averaging::Paper => w,
            Averaging::Trapezoid if k == 0 || k + 1 == n => 0.5 * w,
            Averaging::Trapezoid => w,
        }
    }

    /// The average of equally spaced samples `r` (one sample: itself). The paper's average
    /// is computed as Σ r / (n − 1), exactly as [`crate::radio::paper_average_rate_bps`].
    pub fn average(self, r: &[f64]) -> f64 {
        let n = r.len();
        if n < 2 {
            return r.first().copied().unwrap_or(0.0);
        }
        match self {
            Averaging::Paper => crate::radio::paper_average_rate_bps(r),
            Averaging::Trapezoid => {
                let inner: f64 = r[1..n - 1].iter().sum();
                (0.5 * (r[0] + r[n - 1]) + inner) / (n - 1) as f64
            }
        }
    }

    /// The un-normalised weight of sample `k` of `n` (1, or ½ at the trapezoid's ends): the
    /// average is Σ ω̃_k r_k / (n − 1).
    pub fn raw_weight(self, k: usize, n: usize) -> f64 {
        match self {
            Averaging::Trapezoid if n >= 2 && (k == 0 || k + 1 == n) => 0.5,
            _ => 1.0,
        }
    }

    /// `paper` or `trapezoid`.
    pub fn name(self) -> &'static str {
        match self {
            Averaging::Paper => "paper",
            Averaging::Trapezoid => "trapezoid",
        }
    }
}

/// One eq. snr_max_est per LOS class, indexed by `LosClass as usize`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ClassModels {
    /// The models of [`LosClass::ALL`], in that order.
    pub models: [SnrModel; 4],
}

impl ClassModels {
    /// The model of class `c`.
    pub fn get(&self, c: LosClass) -> &SnrModel {
        &self.models[c as usize]
    }

    /// The model of a LOS state.
    pub fn of(&self, s: LosState) -> &SnrModel {
        self.get(LosClass::of(s))
    }
}

/// The exact coefficients of DESIGN §6.1 for each LOS class of `env`.
pub fn exact_class_models(env: &RadioEnv) -> ClassModels {
    let n = env.n as f64;
    let m = env.m as f64;
    let gamma = env.gamma2.sqrt();
    let a = n * env.rho * env.gamma2 * (m + m * (m - 1.0) * PI / 4.0);
    let b = 2.0 * n.sqrt() * env.rho * gamma * m * PI / 4.0;
    let c = env.rho * n;
    let exp = |clear: bool| {
        if clear {
            env.exponent_los
        } else {
            env.exponent_nlos
        }
    };
    let model = |class: LosClass| {
        let LosState { ap, irs } = class.state();
        SnrModel {
            a,
            b,
            c,
            nu: exp(irs),
            mu: exp(ap),
            snr_scale: env.snr_scale,
            bandwidth_hz: env.bandwidth_hz,
        }
    };
    ClassModels {
        models: LosClass::ALL.map(model),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trapezoid_weights_sum_to_one_and_paper_inflates_by_k_plus_one_over_k() {
        for n in 2..40 {
            let ones = vec![1.0; n];
            assert!((Averaging::Trapezoid.average(&ones) - 1.0).abs() < 1e-12);
            let k = (n - 1) as f64;
            assert!((Averaging::Paper.average(&ones) - (k + 1.0) / k).abs() < 1e-12);
        }
    }
}

//! The fitted SNR model of eq. snr_max_est and its fit to a radio map.
//!
//! SNR̂*(d_i, d_a) = (p_t/σ²)·(Â d_i^−ν̂ + B̂ d_i^−ν̂/2 d_a^−μ̂/2 + Ĉ d_a^−μ̂), with
//! Â, B̂, Ĉ, ν̂, μ̂ ≥ 0. The planner only ever sees this model ([`SnrModel`]).

use serde::Serialize;

/// The fitted model of eq. snr_max_est, with the constants it needs to give rates.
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

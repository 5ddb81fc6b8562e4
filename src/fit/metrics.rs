//! The fit errors of a model against its samples: [`FitReport`].

use serde::Serialize;

use crate::rate_model::SnrModel;
use crate::world::FitDomain;

/// The result of fitting eq. snr_max_est to a radio map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FitReport {
    /// The fitted model.
    pub model: SnrModel,
    /// Domain in which the residuals were minimised.
    pub domain: FitDomain,
    /// Number of cells fitted (the free cells of the map).
    pub cells: usize,
    /// RMS of 10·log10(model) − 10·log10(map) over the fitted cells (dB).
    pub rms_db: f64,
    /// Mean of 10·log10(model) − 10·log10(map) (dB): the bias of the model.
    pub mean_db: f64,
    /// Largest |10·log10(model) − 10·log10(map)| (dB).
    pub max_abs_db: f64,
    /// RMS of the relative residual (model − map)/map in linear SNR.
    pub rms_rel: f64,
    /// RMS of B·log2(1 + model) − B·log2(1 + map) (bit/s).
    pub rms_rate_bps: f64,
    /// Mean of B·log2(1 + model) − B·log2(1 + map) (bit/s).
    pub mean_rate_bps: f64,
    /// Residual sum of squares in the fit domain, divided by the number of cells.
    pub objective: f64,
    /// Model evaluations over the samples the fit used (a measure of its work).
    pub evaluations: usize,
}

impl FitReport {
    /// The report of a fit without samples: `model` as given, `cells = 0`, every error 0.
    pub(super) fn empty(model: SnrModel, domain: FitDomain) -> FitReport {
        FitReport {
            model,
            domain,
            cells: 0,
            rms_db: 0.0,
            mean_db: 0.0,
            max_abs_db: 0.0,
            rms_rel: 0.0,
            rms_rate_bps: 0.0,
            mean_rate_bps: 0.0,
            objective: 0.0,
            evaluations: 0,
        }
    }
}

/// The fit errors of `model` against samples (d_i, d_a, SNR), linear SNR.
pub(super) fn metrics(model: &SnrModel, points: &[(f64, f64, f64)], snr_scale: f64) -> FitReport {
    let mut n = 0usize;
    let (mut s_db, mut s_db2, mut max_db, mut s_rel2, mut s_r, mut s_r2) =
        (0.0, 0.0, 0.0f64, 0.0, 0.0, 0.0);
    for &(di, da, s) in points {
        if !([di, da, s].iter().all(|v| v.is_finite() && *v > 0.0) && s / snr_scale > 0.0) {
            continue;
        }
        let m = model.snr(di, da);
        let e_db = 10.0 * (m / s).log10();
        let e_rel = (m - s) / s;
        let e_r = model.rate_bps(di, da) - crate::radio::rate_bps(model.bandwidth_hz, s);
        n += 1;
        s_db += e_db;
        s_db2 += e_db * e_db;
        max_db = max_db.max(e_db.abs());
        s_rel2 += e_rel * e_rel;
        s_r += e_r;
        s_r2 += e_r * e_r;
    }
    let nf = n.max(1) as f64;
    FitReport {
        model: *model,
        domain: FitDomain::Db,
        cells: n,
        rms_db: (s_db2 / nf).sqrt(),
        mean_db: s_db / nf,
        max_abs_db: max_db,
        rms_rel: (s_rel2 / nf).sqrt(),
        rms_rate_bps: (s_r2 / nf).sqrt(),
        mean_rate_bps: s_r / nf,
        objective: 0.0,
        evaluations: 0,
    }
}

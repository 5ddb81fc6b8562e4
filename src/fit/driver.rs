//! The whole-map fit: [`fit_map`] and [`fit_points`].

use super::metrics::{metrics, FitReport};
use super::variable_projection::{samples_of, LeastSquares, Sample};
use crate::radiomap::RadioMap;
use crate::rate_model::SnrModel;
use crate::world::{FitDomain, World};

/// Largest number of samples the coarse (ν, μ) grid search looks at (a regular subsample of
/// the map); the refinement uses every sample.
const COARSE_SAMPLES: usize = 2000;

/// Fits eq. snr_max_est to the free cells of `map` (cells whose centre is outside every
/// obstacle footprint) in `domain`, with the link budget p_t/σ² and bandwidth of `world`.
///
/// Nonlinear least squares by variable projection (DESIGN §2): given (ν, μ) the model is
/// linear in (A, B, C) ≥ 0, solved exactly as a non-negative least-squares problem (linear
/// domain: relative residuals (model − map)/map) or by projected Gauss–Newton from that
/// solution (dB domain: residuals 10·log10(model) − 10·log10(map)); (ν, μ) is searched on a
/// grid over [0, 10]², and the best starts are refined jointly in all five parameters by a
/// bounded Levenberg–Marquardt. With M = 0 only Ĉ and μ̂ are fitted (Â = B̂ = ν̂ = 0).
///
/// A map without a free cell with positive finite SNR gives a zero model and `cells = 0`.
pub fn fit_map(world: &World, map: &RadioMap, domain: FitDomain) -> FitReport {
    let snr_scale = world.radio.snr_scale();
    let points: Vec<(f64, f64, f64)> = (0..map.len())
        .filter(|&i| map.free[i])
        .map(|i| {
            let (di, da) = map.distances_m[i];
            (di, da, map.snr_mean[i])
        })
        .collect();
    fit_points(
        &points,
        map.irs_elements > 0,
        snr_scale,
        world.radio.bandwidth_hz,
        domain,
    )
}

/// Fits eq. snr_max_est to samples (d_i, d_a, SNR) (m, m, linear SNR), as [`fit_map`] does.
/// `with_irs = false` fits only Ĉ and μ̂. Samples whose SNR or distances are not positive and
/// finite are ignored.
pub fn fit_points(
    points: &[(f64, f64, f64)],
    with_irs: bool,
    snr_scale: f64,
    bandwidth_hz: f64,
    domain: FitDomain,
) -> FitReport {
    fit_points_with(points, with_irs, snr_scale, bandwidth_hz, domain, &[])
}

/// [`fit_points`] with `extra_exponents` added to the coarse (ν, μ) grid (values outside
/// [`EXPONENT_BOUNDS`](super::EXPONENT_BOUNDS) or already on the grid are ignored).
pub(super) fn fit_points_with(
    points: &[(f64, f64, f64)],
    with_irs: bool,
    snr_scale: f64,
    bandwidth_hz: f64,
    domain: FitDomain,
    extra_exponents: &[f64],
) -> FitReport {
    let samples = samples_of(points, snr_scale);
    let mut model = SnrModel {
        a: 0.0,
        b: 0.0,
        c: 0.0,
        nu: 0.0,
        mu: 0.0,
        snr_scale,
        bandwidth_hz,
    };
    if samples.is_empty() {
        return FitReport::empty(model, domain);
    }
    let problem = LeastSquares { with_irs, domain };
    // Coarse grid over (ν, μ) on a regular subsample, with the exact inner solve.
    let stride = samples.len().div_ceil(COARSE_SAMPLES).max(1);
    let coarse: Vec<Sample> = samples.iter().step_by(stride).copied().collect();
    let (starts, mut evaluations) = problem.grid_starts(&coarse, extra_exponents);

    // Refine the best few starts jointly on the subsample, then the best on every sample.
    let mut best: Option<(f64, [f64; 5])> = None;
    for &(_, x0) in starts.iter().take(4) {
        let (x, cost, ev) = problem.refine(&coarse, x0);
        evaluations += ev * coarse.len();
        if best.as_ref().is_none_or(|b| cost < b.0) {
            best = Some((cost, x));
        }
    }
    if let Some((_, x0)) = best {
        if coarse.len() < samples.len() {
            let (x, cost, ev) = problem.refine(&samples, x0);
            evaluations += ev * samples.len();
            best = Some((cost, x));
        } else {
            best = Some((problem.full(&samples, &x0).cost, x0));
        }
    }
    let (cost, mut x) = best.unwrap_or((f64::INFINITY, [0.0; 5]));
    // With ν̂ = 0 and Ĉ = 0 the cross term B̂ d_i^0 d_a^−μ̂/2 is a direct term: write it as
    // one (Ĉ = B̂, μ̂/2), the same function, so the degenerate fit has one representation.
    if x[3] == 0.0 && x[2] == 0.0 && x[1] > 0.0 {
        x = [x[0], 0.0, x[1], 0.0, 0.5 * x[4]];
    }
    model.a = x[0];
    model.b = x[1];
    model.c = x[2];
    model.nu = x[3];
    model.mu = x[4];
    let mut report = metrics(&model, points, snr_scale);
    report.domain = domain;
    report.objective = cost / samples.len() as f64;
    report.evaluations = evaluations;
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    fn synthetic(model: &SnrModel) -> Vec<(f64, f64, f64)> {
        // Distances of a 50 × 30 room with the AP at (25, 30, 5) and the IRS at (25, 0, 2.5).
        let mut pts = Vec::new();
        for ix in 0..50 {
            for iy in 0..30 {
                let (x, y) = (ix as f64 + 0.5, iy as f64 + 0.5);
                let di = ((x - 25.0f64).powi(2) + y.powi(2) + 4.0).sqrt();
                let da = ((x - 25.0f64).powi(2) + (y - 30.0).powi(2) + 20.25).sqrt();
                pts.push((di, da, model.snr(di, da)));
            }
        }
        pts
    }

    fn assert_recovers(truth: SnrModel, with_irs: bool, domain: FitDomain) {
        let pts = synthetic(&truth);
        let r = fit_points(&pts, with_irs, truth.snr_scale, truth.bandwidth_hz, domain);
        let m = r.model;
        for (got, want, name) in [
            (m.a, truth.a, "a"),
            (m.b, truth.b, "b"),
            (m.c, truth.c, "c"),
            (m.nu, truth.nu, "nu"),
            (m.mu, truth.mu, "mu"),
        ] {
            let rel = (got - want).abs() / want.abs().max(1e-300);
            assert!(
                got == want || rel < 1e-6,
                "{domain:?}: {name} = {got:e}, want {want:e} (rel {rel:e})"
            );
        }
        assert!(r.rms_db < 1e-6, "rms_db {}", r.rms_db);
    }

    #[test]
    fn recovers_known_parameters_in_both_domains() {
        let truth = SnrModel {
            a: 3.0e-9,
            b: 4.0e-8,
            c: 1.6e-6,
            nu: 2.3,
            mu: 3.1,
            snr_scale: 1e10,
            bandwidth_hz: 2e8,
        };
        assert_recovers(truth, true, FitDomain::Db);
        assert_recovers(truth, true, FitDomain::Linear);
    }

    #[test]
    fn recovers_direct_only_model_for_m_zero() {
        let truth = SnrModel {
            a: 0.0,
            b: 0.0,
            c: 2.5e-6,
            nu: 0.0,
            mu: 2.7,
            snr_scale: 1e10,
            bandwidth_hz: 2e8,
        };
        assert_recovers(truth, false, FitDomain::Db);
        assert_recovers(truth, false, FitDomain::Linear);
    }
}

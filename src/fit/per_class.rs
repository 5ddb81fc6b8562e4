//! The segmented regression of DESIGN §6.1: [`fit_map_per_class`], one fit per LOS class.

use serde::Serialize;

use super::driver::{fit_map, fit_points_with};
use super::metrics::{metrics, FitReport};
use super::variable_projection::{samples_of, Basis, LeastSquares};
use crate::radio::{LosClass, LosState};
use crate::radiomap::RadioMap;
use crate::rate_model::{ClassModels, SnrModel};
use crate::world::{FitDomain, World};

/// Fewest cells of a class for which [`fit_map_per_class`] fits the exponents: below this it
/// fixes ν̂, μ̂ at the class's physical exponents and fits only the coefficients (a handful of
/// cells cannot pin five parameters, and a free fit there may extrapolate wildly).
pub const MIN_CLASS_CELLS: usize = 50;

/// The eq. snr_max_est fitted to each LOS class of a map separately ([`fit_map_per_class`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ClassFit {
    /// One model per class, indexed by `LosClass as usize`.
    pub models: ClassModels,
    /// The fit of each class; `None` where the map has no free cell of that class with a
    /// positive finite SNR. That class's model is then the LOS-blind fit of all free cells
    /// ([`fit_map`]), the paper's model, so a waypoint of the class off the map still gets a
    /// sane rate.
    pub reports: [Option<FitReport>; 4],
}

/// Segmented regression (DESIGN §6.1): eq. snr_max_est fitted in `domain` to the free cells
/// of each LOS class of `map` separately, as [`fit_map`] fits all of them. Within one class
/// the exact mean map *is* that form ([`crate::rate_model::exact_class_models`]), so on an
/// exact map the fit recovers it; for a map from elsewhere (measurements, a ray tracer) it is
/// the per-class model the LOS-aware planner needs.
///
/// - The world's LOS and NLOS exponents join the coarse (ν, μ) grid, so the search starts at
///   the physical exponents as well as on the integer grid.
/// - With M = 0 only Ĉ and μ̂ are fitted (Â = B̂ = ν̂ = 0), as in [`fit_map`].
/// - A class with fewer than [`MIN_CLASS_CELLS`] cells keeps ν̂, μ̂ at the class's physical
///   exponents (exponent_los where the link is clear, exponent_nlos where blocked) and fits
///   only (Â, B̂, Ĉ) ≥ 0.
/// - A class without cells falls back to the LOS-blind fit (see [`ClassFit::reports`]).
pub fn fit_map_per_class(world: &World, map: &RadioMap, domain: FitDomain) -> ClassFit {
    let snr_scale = world.radio.snr_scale();
    let bandwidth_hz = world.radio.bandwidth_hz;
    let (los, nlos) = (world.radio.exponent_los, world.radio.exponent_nlos);
    let with_irs = map.irs_elements > 0;
    let reports: [Option<FitReport>; 4] = LosClass::ALL.map(|class| {
        let points: Vec<(f64, f64, f64)> = (0..map.len())
            .filter(|&i| map.free[i] && map.class[i] == class)
            .map(|i| {
                let (di, da) = map.distances_m[i];
                (di, da, map.snr_mean[i])
            })
            .collect();
        let LosState {
            ap: ap_clear,
            irs: irs_clear,
        } = class.state();
        let exp = |clear: bool| if clear { los } else { nlos };
        let report = if points.len() < MIN_CLASS_CELLS {
            let nu = if with_irs { exp(irs_clear) } else { 0.0 };
            fit_points_fixed(
                &points,
                with_irs,
                snr_scale,
                bandwidth_hz,
                domain,
                (nu, exp(ap_clear)),
            )
        } else {
            fit_points_with(
                &points,
                with_irs,
                snr_scale,
                bandwidth_hz,
                domain,
                &[los, nlos],
            )
        };
        (report.cells > 0).then_some(report)
    });
    let fallback = reports
        .iter()
        .any(Option::is_none)
        .then(|| fit_map(world, map, domain).model);
    let models = std::array::from_fn(|c| match (&reports[c], &fallback) {
        (Some(r), _) => r.model,
        (None, Some(m)) => *m,
        (None, None) => unreachable!("a fallback exists whenever a class has no fit"),
    });
    ClassFit {
        models: ClassModels { models },
        reports,
    }
}

/// Fits only (Â, B̂, Ĉ) ≥ 0 (Ĉ alone without the IRS) with the exponents fixed at (ν, μ):
/// the inner problem of variable projection, polished by [`LeastSquares::newton`].
fn fit_points_fixed(
    points: &[(f64, f64, f64)],
    with_irs: bool,
    snr_scale: f64,
    bandwidth_hz: f64,
    domain: FitDomain,
    (nu, mu): (f64, f64),
) -> FitReport {
    let samples = samples_of(points, snr_scale);
    let problem = LeastSquares { with_irs, domain };
    let basis: Vec<Basis> = samples
        .iter()
        .map(|s| {
            let (gi, ga) = ((-nu * s.ln_di).exp(), (-mu * s.ln_da).exp());
            Basis {
                g: [gi, (gi * ga).sqrt(), ga],
                y: s.y,
            }
        })
        .collect();
    let (mut x, mut cost, mut evaluations) = ([0.0; 5], 0.0, 0);
    if !samples.is_empty() {
        let (abc, _, p) = problem.inner(&basis);
        let (xr, c, q) = problem.newton(
            &samples,
            [abc[0], abc[1], abc[2], nu, mu],
            &problem.vars(false),
            100,
        );
        (x, cost, evaluations) = (xr, c, (p + q) * samples.len());
    }
    let model = SnrModel {
        a: x[0],
        b: x[1],
        c: x[2],
        nu: x[3],
        mu: x[4],
        snr_scale,
        bandwidth_hz,
    };
    let mut report = metrics(&model, points, snr_scale);
    report.domain = domain;
    report.objective = cost / samples.len().max(1) as f64;
    report.evaluations = evaluations;
    report
}

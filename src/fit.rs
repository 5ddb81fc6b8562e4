//! The fit of eq. snr_max_est to a radio map (DESIGN §2): nonlinear least squares by variable
//! projection, over the whole map ([`fit_map`]) or per LOS class ([`fit_map_per_class`]).
//!
//! SNR̂*(d_i, d_a) = (p_t/σ²)·(Â d_i^−ν̂ + B̂ d_i^−ν̂/2 d_a^−μ̂/2 + Ĉ d_a^−μ̂), with
//! Â, B̂, Ĉ, ν̂, μ̂ ≥ 0: the model itself is [`SnrModel`], in [`crate::rate_model`].

// ---------------------------------------------------------------------------------------------
// The fit (DESIGN §2): nonlinear least squares by variable projection.
// ---------------------------------------------------------------------------------------------

use rayon::prelude::*;
use serde::Serialize;

use crate::radiomap::RadioMap;
use crate::rate_model::SnrModel;
use crate::world::{FitDomain, World};

/// Bounds of the exponents ν̂, μ̂ during the fit (DESIGN §2: with M small the IRS terms are
/// unidentifiable, and an unbounded fit runs off to huge exponents).
pub const EXPONENT_BOUNDS: (f64, f64) = (0.0, 10.0);

/// 10/ln 10: dB per neper of power.
const DB_PER_LN: f64 = 10.0 / std::f64::consts::LN_10;

/// Cells summed per parallel chunk; the chunks are summed in order, so sums do not depend on
/// the thread count.
const CHUNK: usize = 4096;

/// Largest number of samples the coarse (ν, μ) grid search looks at (a regular subsample of
/// the map); the refinement uses every sample.
const COARSE_SAMPLES: usize = 2000;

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

/// One sample to fit: distances and the map's SNR divided by p_t/σ² (so the unknowns are
/// Â, B̂, Ĉ without the link-budget factor).
#[derive(Debug, Clone, Copy)]
struct Sample {
    ln_di: f64,
    ln_da: f64,
    y: f64,
}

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
/// [`EXPONENT_BOUNDS`] or already on the grid are ignored).
fn fit_points_with(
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
        return FitReport {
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
        };
    }
    let problem = Problem { with_irs, domain };
    let mut evaluations = 0usize;

    // Coarse grid over (ν, μ) on a regular subsample, with the exact inner solve. The basis
    // functions d_i^−ν and d_a^−μ are tabulated once per grid exponent, and the inner problems
    // run in parallel (each one sequentially, so the result does not depend on the threads).
    let stride = samples.len().div_ceil(COARSE_SAMPLES).max(1);
    let coarse: Vec<Sample> = samples.iter().step_by(stride).copied().collect();
    let steps = 11;
    let (lo, hi) = EXPONENT_BOUNDS;
    let mut grid: Vec<f64> = (0..steps)
        .map(|k| lo + (hi - lo) * k as f64 / (steps - 1) as f64)
        .collect();
    for &e in extra_exponents {
        if (lo..=hi).contains(&e) && !grid.contains(&e) {
            grid.push(e);
        }
    }
    let nus: Vec<f64> = if with_irs { grid.clone() } else { vec![0.0] };
    let table = |e: f64, ln: fn(&Sample) -> f64| -> Vec<f64> {
        coarse.iter().map(|s| (-e * ln(s)).exp()).collect()
    };
    let gi_tab: Vec<Vec<f64>> = nus.iter().map(|&nu| table(nu, |s| s.ln_di)).collect();
    let ga_tab: Vec<Vec<f64>> = grid.iter().map(|&mu| table(mu, |s| s.ln_da)).collect();
    let pairs: Vec<(usize, usize)> = (0..nus.len())
        .flat_map(|i| (0..grid.len()).map(move |j| (i, j)))
        .collect();
    let inner: Vec<([f64; 3], f64, usize)> = pairs
        .par_iter()
        .map(|&(i, j)| {
            let basis: Vec<Basis> = coarse
                .iter()
                .zip(gi_tab[i].iter().zip(&ga_tab[j]))
                .map(|(s, (&gi, &ga))| Basis {
                    g: [gi, (gi * ga).sqrt(), ga],
                    y: s.y,
                })
                .collect();
            problem.inner(&basis)
        })
        .collect();
    let mut starts: Vec<(f64, [f64; 5])> = Vec::new();
    for (&(i, j), (abc, cost, ev)) in pairs.iter().zip(inner) {
        evaluations += ev * coarse.len();
        starts.push((cost, [abc[0], abc[1], abc[2], nus[i], grid[j]]));
    }
    starts.sort_by(|a, b| a.0.total_cmp(&b.0));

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

/// Fewest cells of a class for which [`fit_map_per_class`] fits the exponents: below this it
/// fixes ν̂, μ̂ at the class's physical exponents and fits only the coefficients (a handful of
/// cells cannot pin five parameters, and a free fit there may extrapolate wildly).
pub const MIN_CLASS_CELLS: usize = 50;

/// The eq. snr_max_est fitted to each LOS class of a map separately ([`fit_map_per_class`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ClassFit {
    /// One model per class, indexed by `LosClass as usize`.
    pub models: crate::rate_model::ClassModels,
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
    use crate::radio::{LosClass, LosState};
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
        models: crate::rate_model::ClassModels { models },
        reports,
    }
}

/// The samples of [`fit_points`]: positive finite distances and SNR, the SNR divided by p_t/σ².
fn samples_of(points: &[(f64, f64, f64)], snr_scale: f64) -> Vec<Sample> {
    points
        .iter()
        .filter(|(di, da, s)| {
            [*di, *da, *s].iter().all(|v| v.is_finite() && *v > 0.0) && s / snr_scale > 0.0
        })
        .map(|&(di, da, s)| Sample {
            ln_di: di.ln(),
            ln_da: da.ln(),
            y: s / snr_scale,
        })
        .collect()
}

/// Fits only (Â, B̂, Ĉ) ≥ 0 (Ĉ alone without the IRS) with the exponents fixed at (ν, μ):
/// the inner problem of variable projection, polished by [`Problem::newton`].
fn fit_points_fixed(
    points: &[(f64, f64, f64)],
    with_irs: bool,
    snr_scale: f64,
    bandwidth_hz: f64,
    domain: FitDomain,
    (nu, mu): (f64, f64),
) -> FitReport {
    let samples = samples_of(points, snr_scale);
    let problem = Problem { with_irs, domain };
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

/// The fit errors of `model` against samples (d_i, d_a, SNR), linear SNR.
fn metrics(model: &SnrModel, points: &[(f64, f64, f64)], snr_scale: f64) -> FitReport {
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

/// The least-squares problem: which parameters are free and in which domain.
struct Problem {
    with_irs: bool,
    domain: FitDomain,
}

/// Normal equations of one linearisation: JᵀJ (k × k, row-major), Jᵀr and rᵀr.
#[derive(Debug, Clone)]
struct Normal {
    k: usize,
    jtj: Vec<f64>,
    jtr: Vec<f64>,
    cost: f64,
}

impl Normal {
    fn zero(k: usize) -> Normal {
        Normal {
            k,
            jtj: vec![0.0; k * k],
            jtr: vec![0.0; k],
            cost: 0.0,
        }
    }

    fn push(&mut self, j: &[f64], r: f64) {
        let k = self.k;
        for a in 0..k {
            self.jtr[a] += j[a] * r;
            for b in a..k {
                self.jtj[a * k + b] += j[a] * j[b];
            }
        }
        self.cost += r * r;
    }

    fn symmetrise(&mut self) {
        let k = self.k;
        for a in 0..k {
            for b in 0..a {
                self.jtj[a * k + b] = self.jtj[b * k + a];
            }
        }
    }
}

/// One sample of the coarse grid at fixed (ν, μ): the three basis functions
/// d_i^−ν, (d_i^−ν d_a^−μ)^½, d_a^−μ and the target, so that the inner problem in (A, B, C)
/// needs no exponential.
#[derive(Debug, Clone, Copy)]
struct Basis {
    g: [f64; 3],
    y: f64,
}

/// Second-order sums of one point of the full problem in all five parameters: JᵀJ, the
/// Newton matrix JᵀJ + Σ r∇²r, Jᵀr and rᵀr (upper triangles, 5 × 5 row-major).
#[derive(Debug, Clone)]
struct Full {
    jtj: [f64; 25],
    hess: [f64; 25],
    jtr: [f64; 5],
    cost: f64,
}

impl Full {
    fn zero() -> Full {
        Full {
            jtj: [0.0; 25],
            hess: [0.0; 25],
            jtr: [0.0; 5],
            cost: 0.0,
        }
    }

    fn add(&mut self, o: &Full) {
        for (a, b) in self.jtj.iter_mut().zip(&o.jtj) {
            *a += b;
        }
        for (a, b) in self.hess.iter_mut().zip(&o.hess) {
            *a += b;
        }
        for (a, b) in self.jtr.iter_mut().zip(&o.jtr) {
            *a += b;
        }
        self.cost += o.cost;
    }

    /// (JᵀJ, Newton matrix, Jᵀr) restricted to `vars`, full symmetric k × k.
    fn project(&self, vars: &[usize]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let k = vars.len();
        let mut jtj = vec![0.0; k * k];
        let mut hess = vec![0.0; k * k];
        for (a, &va) in vars.iter().enumerate() {
            for (b, &vb) in vars.iter().enumerate() {
                let (lo, hi) = (va.min(vb), va.max(vb));
                jtj[a * k + b] = self.jtj[lo * 5 + hi];
                hess[a * k + b] = self.hess[lo * 5 + hi];
            }
        }
        let jtr = vars.iter().map(|&v| self.jtr[v]).collect();
        (jtj, hess, jtr)
    }
}

impl Problem {
    /// Residual and its gradient with respect to the free (A, B, C) of one coarse-grid sample
    /// (`k` = 3, or 1 for Ĉ alone). Bit for bit the residual of the full problem at the same
    /// parameters.
    #[inline]
    fn basis_residual(&self, s: &Basis, x: &[f64; 3], k: usize) -> (f64, [f64; 3]) {
        let [gi, gc, ga] = s.g;
        let m = x[0] * gi + x[1] * gc + x[2] * ga;
        let dm = if k == 3 { [gi, gc, ga] } else { [ga, 0.0, 0.0] };
        match self.domain {
            FitDomain::Linear => {
                let inv = 1.0 / s.y;
                (m * inv - 1.0, dm.map(|d| d * inv))
            }
            FitDomain::Db => {
                if m > 0.0 {
                    let inv = 1.0 / m;
                    (DB_PER_LN * (m / s.y).ln(), dm.map(|d| DB_PER_LN * d * inv))
                } else {
                    (f64::INFINITY, [0.0; 3])
                }
            }
        }
    }

    /// The indices of the parameters that are free: (A, B, C) or (A, B, C, ν, μ), without
    /// the IRS ones when M = 0.
    fn vars(&self, with_exponents: bool) -> Vec<usize> {
        let mut v: Vec<usize> = if self.with_irs {
            vec![0, 1, 2]
        } else {
            vec![2]
        };
        if with_exponents {
            if self.with_irs {
                v.push(3);
            }
            v.push(4);
        }
        v
    }

    /// Normal equations of the inner problem over `basis` at (A, B, C) = `x` (sequential:
    /// the inner problems themselves run in parallel).
    fn basis_normal(&self, basis: &[Basis], x: &[f64; 3], k: usize) -> Normal {
        let mut n = Normal::zero(k);
        for s in basis {
            let (r, g) = self.basis_residual(s, x, k);
            n.push(&g[..k], r);
        }
        n.symmetrise();
        n
    }

    /// The inner problem of variable projection: the best (A, B, C) ≥ 0 for fixed (ν, μ)
    /// (given as the basis functions at the samples), its residual sum of squares, and the
    /// number of passes over the samples.
    fn inner(&self, basis: &[Basis]) -> ([f64; 3], f64, usize) {
        // The linear-domain problem is linear least squares: one exact box-QP step from 0.
        let lin = Problem {
            with_irs: self.with_irs,
            domain: FitDomain::Linear,
        };
        let k = if self.with_irs { 3 } else { 1 };
        let to_abc = |u: &[f64]| -> [f64; 3] {
            if k == 3 {
                [u[0], u[1], u[2]]
            } else {
                [0.0, 0.0, u[0]]
            }
        };
        let vars: Vec<usize> = if k == 3 { vec![0, 1, 2] } else { vec![2] };
        let n = lin.basis_normal(basis, &[0.0; 3], k);
        let zero = [0.0; 5];
        let d =
            box_qp(&n.jtj, &n.jtj, &n.jtr, &zero, &vars, 0.0, true).unwrap_or_else(|| vec![0.0; k]);
        let mut u: Vec<f64> = d.iter().map(|dv| dv.max(0.0)).collect();
        let mut passes = 1;
        if u.iter().all(|&c| c == 0.0) {
            // Degenerate (should not happen with positive data): start from Ĉ alone.
            u[k - 1] = 1.0;
        }
        let mut x = to_abc(&u);
        let cost;
        if self.domain == FitDomain::Db {
            let (xr, c, p) = self.inner_gauss_newton(basis, x, k, 10);
            x = xr;
            cost = c;
            passes += p;
        } else {
            cost = self.basis_normal(basis, &x, k).cost;
            passes += 1;
        }
        (x, cost, passes)
    }

    /// Bounded Levenberg–Marquardt (Gauss–Newton matrix, Marquardt's diagonal scaling) of the
    /// inner problem in (A, B, C) ≥ 0; each step solves the damped, box-constrained
    /// subproblem exactly ([`box_qp`]).
    fn inner_gauss_newton(
        &self,
        basis: &[Basis],
        mut x: [f64; 3],
        k: usize,
        max_iter: usize,
    ) -> ([f64; 3], f64, usize) {
        let vars: Vec<usize> = if k == 3 { vec![0, 1, 2] } else { vec![2] };
        let mut passes = 0;
        let mut lambda = 1e-3;
        let mut n = self.basis_normal(basis, &x, k);
        passes += 1;
        let mut cost = n.cost;
        for _ in 0..max_iter {
            if !cost.is_finite() || cost == 0.0 {
                break;
            }
            let mut x5 = [0.0; 5];
            x5[..3].copy_from_slice(&x);
            let d = box_qp(&n.jtj, &n.jtj, &n.jtr, &x5, &vars, lambda, true)
                .unwrap_or_else(|| vec![0.0; k]);
            let mut xn = x;
            for (&v, dv) in vars.iter().zip(&d) {
                xn[v] = (x[v] + dv).max(0.0);
            }
            let moved = vars
                .iter()
                .any(|&v| (xn[v] - x[v]).abs() > 1e-15 * x[v].abs().max(1e-300));
            if !moved {
                break;
            }
            // The normal equations at the trial point carry its cost: one pass per trial.
            let nn = self.basis_normal(basis, &xn, k);
            passes += 1;
            let cn = nn.cost;
            if cn < cost {
                let rel = (cost - cn) / cost;
                x = xn;
                cost = cn;
                lambda = (lambda / 3.0).max(1e-12);
                n = nn;
                if rel < 1e-12 {
                    break;
                }
            } else {
                lambda *= 4.0;
                if lambda > 1e12 {
                    break;
                }
            }
        }
        (x, cost, passes)
    }

    /// Residual sums of the full problem at `x` with the second-order term Σ r∇²r, summed
    /// in fixed chunks (deterministic whatever the thread count).
    fn full(&self, samples: &[Sample], x: &[f64; 5]) -> Full {
        let parts: Vec<Full> = samples
            .par_chunks(CHUNK)
            .map(|chunk| {
                let mut f = Full::zero();
                for s in chunk {
                    self.push_full(&mut f, s, x);
                }
                f
            })
            .collect();
        let mut total = Full::zero();
        for p in &parts {
            total.add(p);
        }
        total
    }

    /// Adds one sample to `f`: its residual r, gradient ∇r and r∇²r.
    #[inline]
    fn push_full(&self, f: &mut Full, s: &Sample, x: &[f64; 5]) {
        let (li, la) = (s.ln_di, s.ln_da);
        let gi = (-x[3] * li).exp();
        let ga = (-x[4] * la).exp();
        let gc = (gi * ga).sqrt();
        let (ti, tc, ta) = (x[0] * gi, x[1] * gc, x[2] * ga);
        let m = ti + tc + ta;
        let dm = [gi, gc, ga, -li * (ti + 0.5 * tc), -la * (ta + 0.5 * tc)];
        // ∇²m: the non-zero entries of the upper triangle.
        let d2m = [
            (0, 3, -li * gi),
            (1, 3, -0.5 * li * gc),
            (1, 4, -0.5 * la * gc),
            (2, 4, -la * ga),
            (3, 3, li * li * (ti + 0.25 * tc)),
            (3, 4, 0.25 * li * la * tc),
            (4, 4, la * la * (ta + 0.25 * tc)),
        ];
        // r, ∇r = w·∇m, and r∇²r = w2·∇²m + wo·∇r∇rᵀ.
        let (r, w, w2, wo) = match self.domain {
            FitDomain::Linear => {
                let inv = 1.0 / s.y;
                let r = m * inv - 1.0;
                (r, inv, r * inv, 0.0)
            }
            FitDomain::Db => {
                if m > 0.0 {
                    let inv = 1.0 / m;
                    let r = DB_PER_LN * (m / s.y).ln();
                    (r, DB_PER_LN * inv, r * DB_PER_LN * inv, -r / DB_PER_LN)
                } else {
                    f.cost = f64::INFINITY;
                    return;
                }
            }
        };
        let j = dm.map(|d| d * w);
        for a in 0..5 {
            f.jtr[a] += j[a] * r;
            for b in a..5 {
                let o = j[a] * j[b];
                f.jtj[a * 5 + b] += o;
                f.hess[a * 5 + b] += (1.0 + wo) * o;
            }
        }
        for (a, b, v) in d2m {
            f.hess[a * 5 + b] += w2 * v;
        }
        f.cost += r * r;
    }

    /// Bounds of parameter `v`.
    fn bounds(v: usize) -> (f64, f64) {
        if v >= 3 {
            EXPONENT_BOUNDS
        } else {
            (0.0, f64::INFINITY)
        }
    }

    /// Joint refinement in all free parameters from `x` ([`Problem::newton`]).
    fn refine(&self, samples: &[Sample], x: [f64; 5]) -> ([f64; 5], f64, usize) {
        let vars = self.vars(true);
        self.newton(samples, x, &vars, 100)
    }

    /// Bounded Levenberg–Marquardt on the Newton matrix JᵀJ + Σ r∇²r (falling back to the
    /// Gauss–Newton matrix JᵀJ wherever the damped Newton matrix is not positive definite),
    /// with Marquardt's scaling diag(JᵀJ); each step solves the damped, box-constrained
    /// quadratic subproblem exactly ([`box_qp`]). With the second-order term the iteration
    /// converges quadratically at a minimum with large residuals too, where Gauss–Newton
    /// alone crawls along the (C, μ) valley.
    ///
    /// Stops when the next step would change the residuals by ‖JΔ‖² ≤ 1e-15·rᵀr (the cost
    /// is then stationary to rounding of its own sum), when the residuals vanish to
    /// 1e-14 per sample (noise-free data), on a step that moves nothing, or when the damping
    /// exceeds 1e12.
    fn newton(
        &self,
        samples: &[Sample],
        mut x: [f64; 5],
        vars: &[usize],
        max_iter: usize,
    ) -> ([f64; 5], f64, usize) {
        let mut passes = 1;
        let mut lambda = 1e-3;
        let mut f = self.full(samples, &x);
        let mut cost = f.cost;
        let floor = 1e-28 * samples.len() as f64;
        for _ in 0..max_iter {
            if !cost.is_finite() || cost <= floor {
                break;
            }
            let (jtj, hess, jtr) = f.project(vars);
            // Newton step in the variables not held at a bound by the gradient (the curvature
            // across an active bound does not matter and need not be positive).
            let held = |a: usize| {
                let (lo, hi) = Self::bounds(vars[a]);
                (x[vars[a]] <= lo && jtr[a] > 0.0) || (x[vars[a]] >= hi && jtr[a] < 0.0)
            };
            let sub: Vec<usize> = (0..vars.len()).filter(|&a| !held(a)).collect();
            let newton_step = (!sub.is_empty())
                .then(|| {
                    let sv: Vec<usize> = sub.iter().map(|&a| vars[a]).collect();
                    let pick = |m: &[f64]| -> Vec<f64> {
                        let k = vars.len();
                        sub.iter()
                            .flat_map(|&a| sub.iter().map(move |&b| m[a * k + b]))
                            .collect()
                    };
                    let g: Vec<f64> = sub.iter().map(|&a| jtr[a]).collect();
                    let ds = box_qp(&pick(&hess), &pick(&jtj), &g, &x, &sv, lambda, false)?;
                    let mut d = vec![0.0; vars.len()];
                    for (&a, v) in sub.iter().zip(ds) {
                        d[a] = v;
                    }
                    Some(d)
                })
                .flatten();
            let d = newton_step
                .or_else(|| box_qp(&jtj, &jtj, &jtr, &x, vars, lambda, true))
                .unwrap_or_else(|| vec![0.0; vars.len()]);
            let mut xn = x;
            for (&v, dv) in vars.iter().zip(&d) {
                let (lo, hi) = Self::bounds(v);
                xn[v] = (x[v] + dv).clamp(lo, hi);
            }
            let k = vars.len();
            let step: Vec<f64> = vars.iter().map(|&v| xn[v] - x[v]).collect();
            let mut q = 0.0;
            for a in 0..k {
                for b in 0..k {
                    q += step[a] * jtj[a * k + b] * step[b];
                }
            }
            let moved = vars
                .iter()
                .any(|&v| (xn[v] - x[v]).abs() > 1e-15 * x[v].abs().max(1e-300));
            if !moved || q <= 1e-15 * cost {
                break;
            }
            let fnew = self.full(samples, &xn);
            passes += 1;
            if fnew.cost < cost {
                x = xn;
                cost = fnew.cost;
                f = fnew;
                lambda = (lambda / 3.0).max(1e-12);
            } else {
                lambda *= 4.0;
                if lambda > 1e12 {
                    break;
                }
            }
        }
        (x, cost, passes)
    }
}

/// Solves the damped, box-constrained quadratic subproblem
/// min_δ 2gᵀδ + δᵀHδ + λ·Σ_j D_jj δ_j²  s.t.  lo ≤ x + δ ≤ hi
/// (H = `h`, k × k row-major, g = `g`, D = the diagonal of `d`) exactly, by enumerating which
/// variables sit at which bound (at most 3⁵ small systems): the problem is a strictly convex QP,
/// so the best feasible stationary point of all active sets is its minimum. The variables are
/// equilibrated by √D_jj first. `gn`: H is the Gauss–Newton matrix JᵀJ = `d` itself, damped
/// as H_jj(1 + λ). Otherwise, when the damped H is not positive definite (so the enumeration
/// would not find the minimum), returns None.
fn box_qp(
    h_in: &[f64],
    d: &[f64],
    g_in: &[f64],
    x: &[f64; 5],
    vars: &[usize],
    lambda: f64,
    gn: bool,
) -> Option<Vec<f64>> {
    let k = vars.len();
    let scale: Vec<f64> = (0..k)
        .map(|a| {
            let d = d[a * k + a];
            if d > 0.0 {
                1.0 / d.sqrt()
            } else {
                1.0
            }
        })
        .collect();
    // Scaled problem: δ = S u; H = S h S + λ diag(S D S) (+ tiny ridge), g = S g.
    let mut h = vec![0.0; k * k];
    for a in 0..k {
        for b in 0..k {
            h[a * k + b] = scale[a] * h_in[a * k + b] * scale[b];
        }
    }
    for a in 0..k {
        let v = h[a * k + a];
        h[a * k + a] = if gn {
            v * (1.0 + lambda)
        } else {
            v + lambda * (scale[a] * d[a * k + a] * scale[a])
        } + 1e-14;
    }
    if !gn {
        let m = nalgebra::DMatrix::<f64>::from_row_slice(k, k, &h);
        m.cholesky()?;
    }
    let g: Vec<f64> = (0..k).map(|a| scale[a] * g_in[a]).collect();
    // Bounds on u.
    let bounds: Vec<(f64, f64)> = (0..k)
        .map(|a| {
            let (lo, hi) = Problem::bounds(vars[a]);
            ((lo - x[vars[a]]) / scale[a], (hi - x[vars[a]]) / scale[a])
        })
        .collect();
    let q = |u: &[f64]| -> f64 {
        let mut v = 0.0;
        for a in 0..k {
            v += 2.0 * g[a] * u[a];
            for b in 0..k {
                v += u[a] * h[a * k + b] * u[b];
            }
        }
        v
    };
    let mut best: Option<(f64, Vec<f64>)> = None;
    let combos = 3usize.pow(k as u32);
    for code in 0..combos {
        // state per variable: 0 free, 1 at lower bound, 2 at upper bound.
        let mut state = vec![0u8; k];
        let mut c = code;
        let mut ok = true;
        for s in state.iter_mut() {
            *s = (c % 3) as u8;
            c /= 3;
        }
        let mut u = vec![0.0; k];
        for a in 0..k {
            match state[a] {
                1 => u[a] = bounds[a].0,
                2 => u[a] = bounds[a].1,
                _ => {}
            }
            if !u[a].is_finite() {
                ok = false;
            }
        }
        if !ok {
            continue;
        }
        let free: Vec<usize> = (0..k).filter(|&a| state[a] == 0).collect();
        if !free.is_empty() {
            let f = free.len();
            let mut m = nalgebra::DMatrix::<f64>::zeros(f, f);
            let mut rhs = nalgebra::DVector::<f64>::zeros(f);
            for (i, &a) in free.iter().enumerate() {
                let mut r = -g[a];
                for b in 0..k {
                    if state[b] != 0 {
                        r -= h[a * k + b] * u[b];
                    }
                }
                rhs[i] = r;
                for (j, &b) in free.iter().enumerate() {
                    m[(i, j)] = h[a * k + b];
                }
            }
            let Some(ch) = m.cholesky() else { continue };
            let sol = ch.solve(&rhs);
            for (i, &a) in free.iter().enumerate() {
                u[a] = sol[i];
                let tol = 1e-12 * (1.0 + u[a].abs());
                if !(u[a] >= bounds[a].0 - tol && u[a] <= bounds[a].1 + tol && u[a].is_finite()) {
                    ok = false;
                }
            }
            if !ok {
                continue;
            }
        }
        let v = q(&u);
        if best.as_ref().is_none_or(|b| v < b.0) {
            best = Some((v, u));
        }
    }
    let u = best.map(|b| b.1).unwrap_or_else(|| vec![0.0; k]);
    Some((0..k).map(|a| u[a] * scale[a]).collect())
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

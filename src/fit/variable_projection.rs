//! Variable projection (DESIGN §2): the least-squares problem in (Â, B̂, Ĉ, ν̂, μ̂), its inner
//! problem in (A, B, C) ≥ 0 at fixed (ν, μ) on the coarse grid, and the joint bounded
//! Levenberg–Marquardt refinement in all five parameters.

use rayon::prelude::*;

use super::box_qp::box_qp;
use super::{DB_PER_LN, EXPONENT_BOUNDS};
use crate::world::FitDomain;

/// Cells summed per parallel chunk; the chunks are summed in order, so sums do not depend on
/// the thread count.
const CHUNK: usize = 4096;

/// One sample to fit: distances and the map's SNR divided by p_t/σ² (so the unknowns are
/// Â, B̂, Ĉ without the link-budget factor).
#[derive(Debug, Clone, Copy)]
pub(super) struct Sample {
    pub(super) ln_di: f64,
    pub(super) ln_da: f64,
    pub(super) y: f64,
}

/// The samples of [`fit_points`]: positive finite distances and SNR, the SNR divided by p_t/σ².
pub(super) fn samples_of(points: &[(f64, f64, f64)], snr_scale: f64) -> Vec<Sample> {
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

/// The least-squares problem: which parameters are free and in which domain.
pub(super) struct LeastSquares {
    pub(super) with_irs: bool,
    pub(super) domain: FitDomain,
}

/// The normal equations of one linearisation: JᵀJ (k × k, row-major), Jᵀr and rᵀr.
#[derive(Debug, Clone)]
struct NormalEquations {
    k: usize,
    jtj: Vec<f64>,
    jtr: Vec<f64>,
    cost: f64,
}

impl NormalEquations {
    fn zero(k: usize) -> NormalEquations {
        NormalEquations {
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
pub(super) struct Basis {
    pub(super) g: [f64; 3],
    pub(super) y: f64,
}

/// Second-order sums of one point of the full problem in all five parameters: JᵀJ, the
/// Newton matrix JᵀJ + Σ r∇²r, Jᵀr and rᵀr (upper triangles, 5 × 5 row-major).
#[derive(Debug, Clone)]
pub(super) struct SecondOrderSums {
    jtj: [f64; 25],
    hess: [f64; 25],
    jtr: [f64; 5],
    pub(super) cost: f64,
}

impl SecondOrderSums {
    fn zero() -> SecondOrderSums {
        SecondOrderSums {
            jtj: [0.0; 25],
            hess: [0.0; 25],
            jtr: [0.0; 5],
            cost: 0.0,
        }
    }

    fn add(&mut self, o: &SecondOrderSums) {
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

impl LeastSquares {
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
    pub(super) fn vars(&self, with_exponents: bool) -> Vec<usize> {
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

    /// The normal equations of the inner problem over `basis` at (A, B, C) = `x` (sequential:
    /// the inner problems themselves run in parallel).
    fn basis_normal(&self, basis: &[Basis], x: &[f64; 3], k: usize) -> NormalEquations {
        let mut n = NormalEquations::zero(k);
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
    pub(super) fn inner(&self, basis: &[Basis]) -> ([f64; 3], f64, usize) {
        // The linear-domain problem is linear least squares: one exact box-QP step from 0.
        let lin = LeastSquares {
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
    pub(super) fn full(&self, samples: &[Sample], x: &[f64; 5]) -> SecondOrderSums {
        let parts: Vec<SecondOrderSums> = samples
            .par_chunks(CHUNK)
            .map(|chunk| {
                let mut f = SecondOrderSums::zero();
                for s in chunk {
                    self.push_full(&mut f, s, x);
                }
                f
            })
            .collect();
        let mut total = SecondOrderSums::zero();
        for p in &parts {
            total.add(p);
        }
        total
    }

    /// Adds one sample to `f`: its residual r, gradient ∇r and r∇²r.
    #[inline]
    fn push_full(&self, f: &mut SecondOrderSums, s: &Sample, x: &[f64; 5]) {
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

    /// The coarse grid search of variable projection: the exact inner solve ([`Self::inner`])
    /// over `coarse` at every (ν, μ) of an 11-point grid on [`EXPONENT_BOUNDS`] with
    /// `extra_exponents` added (values outside the bounds or already on the grid are ignored;
    /// ν = 0 alone without the IRS). Returns the starts (cost, [A, B, C, ν, μ]) sorted by
    /// cost, and the model evaluations spent.
    pub(super) fn grid_starts(
        &self,
        coarse: &[Sample],
        extra_exponents: &[f64],
    ) -> (Vec<(f64, [f64; 5])>, usize) {
        // The basis
        // functions d_i^−ν and d_a^−μ are tabulated once per grid exponent, and the inner problems
        // run in parallel (each one sequentially, so the result does not depend on the threads).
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
        let nus: Vec<f64> = if self.with_irs {
            grid.clone()
        } else {
            vec![0.0]
        };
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
                self.inner(&basis)
            })
            .collect();
        let mut evaluations = 0usize;
        let mut starts: Vec<(f64, [f64; 5])> = Vec::new();
        for (&(i, j), (abc, cost, ev)) in pairs.iter().zip(inner) {
            evaluations += ev * coarse.len();
            starts.push((cost, [abc[0], abc[1], abc[2], nus[i], grid[j]]));
        }
        starts.sort_by(|a, b| a.0.total_cmp(&b.0));
        (starts, evaluations)
    }

    /// Bounds of parameter `v`.
    pub(super) fn bounds(v: usize) -> (f64, f64) {
        if v >= 3 {
            EXPONENT_BOUNDS
        } else {
            (0.0, f64::INFINITY)
        }
    }

    /// Joint refinement in all free parameters from `x` ([`LeastSquares::newton`]).
    pub(super) fn refine(&self, samples: &[Sample], x: [f64; 5]) -> ([f64; 5], f64, usize) {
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
    pub(super) fn newton(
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

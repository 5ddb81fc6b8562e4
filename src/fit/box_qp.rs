//! The damped, box-constrained quadratic subproblem of each Levenberg–Marquardt step.

use super::variable_projection::LeastSquares;

/// Solves the damped, box-constrained quadratic subproblem
/// min_δ 2gᵀδ + δᵀHδ + λ·Σ_j D_jj δ_j²  s.t.  lo ≤ x + δ ≤ hi
/// (H = `h`, k × k row-major, g = `g`, D = the diagonal of `d`) exactly, by enumerating which
/// variables sit at which bound (at most 3⁵ small systems): the problem is a strictly convex QP,
/// so the best feasible stationary point of all active sets is its minimum. The variables are
/// equilibrated by √D_jj first. `gn`: H is the Gauss–Newton matrix JᵀJ = `d` itself, damped
/// as H_jj(1 + λ). Otherwise, when the damped H is not positive definite (so the enumeration
/// would not find the minimum), returns None.
pub(super) fn box_qp(
    h_in: &[f64],
    d: &[f64],
    g_in: &[f64],
    x: &[f64; 5],
    vars: &[usize],
    lambda: f64,
    gn: bool,
) -> Option<Vec<f64>> {
    let qp = ScaledQp::new(h_in, d, g_in, x, vars, lambda, gn)?;
    let k = qp.k;
    let mut best: Option<(f64, Vec<f64>)> = None;
    let combos = 3usize.pow(k as u32);
    for code in 0..combos {
        let Some(u) = qp.active_set_point(code) else {
            continue;
        };
        let v = qp.objective(&u);
        if best.as_ref().is_none_or(|b| v < b.0) {
            best = Some((v, u));
        }
    }
    let u = best.map(|b| b.1).unwrap_or_else(|| vec![0.0; k]);
    Some((0..k).map(|a| u[a] * qp.scale[a]).collect())
}

/// The subproblem of [`box_qp`] in the equilibrated variables u (δ = S u, S = diag(`scale`)):
/// min_u 2gᵀu + uᵀHu s.t. `bounds`, H damped and ridged.
struct ScaledQp {
    k: usize,
    scale: Vec<f64>,
    /// H = S h S + λ diag(S D S) (+ tiny ridge), k × k row-major.
    h: Vec<f64>,
    /// g = S g.
    g: Vec<f64>,
    /// Bounds on u.
    bounds: Vec<(f64, f64)>,
}

impl ScaledQp {
    /// The scaled problem of [`box_qp`]'s arguments; `None` when `gn` is false and the damped
    /// H is not positive definite.
    fn new(
        h_in: &[f64],
        d: &[f64],
        g_in: &[f64],
        x: &[f64; 5],
        vars: &[usize],
        lambda: f64,
        gn: bool,
    ) -> Option<ScaledQp> {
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
                let (lo, hi) = LeastSquares::bounds(vars[a]);
                ((lo - x[vars[a]]) / scale[a], (hi - x[vars[a]]) / scale[a])
            })
            .collect();
        Some(ScaledQp {
            k,
            scale,
            h,
            g,
            bounds,
        })
    }

    /// 2gᵀu + uᵀHu.
    fn objective(&self, u: &[f64]) -> f64 {
        let (k, g, h) = (self.k, &self.g, &self.h);
        let mut v = 0.0;
        for a in 0..k {
            v += 2.0 * g[a] * u[a];
            for b in 0..k {
                v += u[a] * h[a * k + b] * u[b];
            }
        }
        v
    }

    /// The stationary point of active set `code` (base 3, one digit per variable: 0 free,
    /// 1 at its lower bound, 2 at its upper bound), or `None` where a bound is infinite, the
    /// free block is not positive definite or the point leaves the box.
    fn active_set_point(&self, code: usize) -> Option<Vec<f64>> {
        let (k, g, h, bounds) = (self.k, &self.g, &self.h, &self.bounds);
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
            return None;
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
            let ch = m.cholesky()?;
            let sol = ch.solve(&rhs);
            for (i, &a) in free.iter().enumerate() {
                u[a] = sol[i];
                let tol = 1e-12 * (1.0 + u[a].abs());
                if !(u[a] >= bounds[a].0 - tol && u[a] <= bounds[a].1 + tol && u[a].is_finite()) {
                    ok = false;
                }
            }
            if !ok {
                return None;
            }
        }
        Some(u)
    }
}

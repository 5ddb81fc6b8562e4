//! The quadratic majoriser of a link distance over P4's trust region, and the rows' sums of
//! them (docs/planner.md, "Majorised distances").
//!
//! The rate and chance rows of P4 bound a weighted sum Σ w_i d_i of sample-to-site distances,
//! w ≥ 0. Each d_i is convex in the waypoints, and P4 can write it exactly with an epigraph
//! column and a cone of dimension 4 per sample and site ([`P4Distances::Cones`]): about 480
//! cones at K = 30 and most of P4's rows. Here each d_i is replaced by an upper bound that is
//! exact at the linearisation point, d ≤ d⁰ + ∇d⁰·Δp + ½ΔpᵀMΔp with M ⪰ ∇²d over the disc
//! the sample can reach within the trust region, so each row becomes one convex quadratic in
//! the waypoints: a few rotated cones of at most 34 rows. The row is then tighter than the
//! exact one, so every P4 solution meets the exact row, the previous iterate is still feasible
//! (the bound is exact there), and Theorem 1's energy descent holds as before.
//!
//! [`P4Distances::Cones`]: crate::plan::P4Distances::Cones

use super::layout::{Around, Columns};
use super::rate::DistanceEpigraphs;
use crate::geometry::Vec2;
use crate::world::Site;

/// A bound M ⪰ ∇²d(p) over the disc of radius R = `reach_m` around `p0` for the distance
/// d(p) = ‖(p − q_site, h)‖, h = z_site − z_r: M = `radial`·ûûᵀ + `across`·(I − ûûᵀ) with û
/// the unit vector from the site to p0. With u = p − q_site, ρ0 = ‖p0 − q_site‖ > R and
/// r_min = √((ρ0 − R)² + h²) ≤ ‖(u, h)‖, the Hessian (I − uuᵀ/r²)/r gives, for any ε ∈ (0, 1]
/// and v = αû + βe (e ⊥ û), by (x + y)² ≥ (1 − ε)x² + (1 − 1/ε)y² on u·v:
/// vᵀ∇²d v ≤ α²(R² + h² + ε(ρ0 + R)²)/r_min³ + β²(1 + (1/ε − 1)R²/r_min²)/r_min; with
/// ε = R/ρ0. The radial coefficient is capped at 1/r_min, which keeps M ⪰ I/r_min ⪰ ∇²d
/// because the across coefficient is at least 1/r_min. Where ρ0 ≤ R the bound is I/r_min with
/// r_min = |h|. `None` when r_min is too small for a useful bound.
pub(super) fn curvature_bound(p0: Vec2, site: Site, z_r: f64, reach_m: f64) -> Option<Curvature> {
    let h = site.height_m - z_r;
    let u0 = p0 - site.position_m;
    let rho0 = u0.norm();
    let r = reach_m.max(0.0);
    let r_min = (h * h + (rho0 - r).max(0.0).powi(2)).sqrt();
    if r_min <= MIN_MAJORISED_DISTANCE_M {
        return None;
    }
    if rho0 <= r {
        return Some(Curvature {
            radial: 1.0 / r_min,
            across: 1.0 / r_min,
            dir: Vec2::new(1.0, 0.0),
        });
    }
    let eps = (r / rho0).clamp(1e-6, 1.0);
    let radial = ((r * r + h * h + eps * (rho0 + r).powi(2)) / r_min.powi(3)).min(1.0 / r_min);
    let across = (1.0 + (1.0 / eps - 1.0) * r * r / (r_min * r_min)) / r_min;
    Some(Curvature {
        radial,
        across,
        dir: u0 / rho0,
    })
}

/// The bound of [`curvature_bound`] (1/m).
#[derive(Debug, Clone, Copy)]
pub(super) struct Curvature {
    pub radial: f64,
    pub across: f64,
    pub dir: Vec2,
}

impl Curvature {
    /// M's entry (a, b) (0: x, 1: y).
    pub fn entry(&self, a: usize, b: usize) -> f64 {
        let diag = if a == b { self.across } else { 0.0 };
        diag + (self.radial - self.across) * self.dir[a] * self.dir[b]
    }
}

/// Below this lower bound on a distance (m) its exact cone is kept: the majoriser's curvature
/// would exceed 10 per metre.
const MIN_MAJORISED_DISTANCE_M: f64 = 0.1;

/// One row's majorised distances: Σ_i w_i (d_i⁰ + ∇d_i⁰·Δp_i + ½Δp_iᵀM_iΔp_i) =
/// offset + linear·(q − q⁰) + (q − q⁰)ᵀH(q − q⁰), with Δp_i = Σ_k c_ik (q_k − q_k⁰) over the
/// variable waypoints and H banded over their interleaved (x, y).
pub(super) struct Majorised {
    /// ∂/∂q of the linear part, x and y interleaved per interior waypoint.
    pub linear: Vec<f64>,
    /// Σ w_i d_i⁰ over the majorised distances.
    pub offset: f64,
    /// The lower band of the Cholesky factor L of H plus its ridge (row k, column k − j at
    /// k·(band + 1) + j).
    pub chol: Vec<f64>,
    /// H's half-bandwidth (in scalars: 2·(waypoints a sample spans − 1) + 1).
    pub band: usize,
    /// The epigraph column τ of the quadratic.
    pub tau_col: usize,
}

impl Majorised {
    pub fn build(
        at: &Around,
        cols: &Columns,
        eps: &DistanceEpigraphs,
        which: usize,
        weights: [&[f64]; 2],
        scale: f64,
    ) -> Majorised {
        let n = cols.interior();
        let zr = at.problem.robot.antenna_height_m;
        let sites = [at.problem.access_point.site, at.problem.irs.site];
        let waypoint_band = at
            .samples
            .iter()
            .map(|smp| {
                let ks = smp
                    .weights()
                    .iter()
                    .filter(|&&(k, c)| c != 0.0 && cols.is_var(k));
                let (lo, hi) = ks.fold((usize::MAX, 0), |(lo, hi), &(k, _)| (lo.min(k), hi.max(k)));
                hi.saturating_sub(lo)
            })
            .max()
            .unwrap_or(0);
        // H over the interleaved (x, y) of the interior waypoints.
        let band = 2 * waypoint_band + 1;
        let mut linear = vec![0.0; 2 * n];
        let mut h = vec![0.0; 2 * n * (band + 1)];
        let mut offset = 0.0;
        for (i, smp) in at.samples.iter().enumerate() {
            // The sample's variable waypoints (0-based among the interior ones) and weights.
            let terms = || {
                smp.weights()
                    .iter()
                    .filter(|&&(k, c)| c != 0.0 && cols.is_var(k))
                    .map(|&(k, c)| (k - 1, c))
            };
            for s in 0..2 {
                let (w, Some(m)) = (weights[s][i] * scale, eps.curvature[i][s]) else {
                    continue;
                };
                if w <= 0.0 {
                    continue;
                }
                let d0 = sites[s].distance_m(smp.p, zr);
                let g = (smp.p - sites[s].position_m) / d0;
                offset += w * d0;
                for (k, c) in terms() {
                    linear[2 * k] += w * c * g.x;
                    linear[2 * k + 1] += w * c * g.y;
                    for (l, cl) in terms() {
                        for a in 0..2 {
                            for b in 0..2 {
                                let (row, col) = (2 * k + a, 2 * l + b);
                                if col <= row {
                                    h[row * (band + 1) + (row - col)] +=
                                        0.5 * w * c * cl * m.entry(a, b);
                                }
                            }
                        }
                    }
                }
            }
        }
        let chol = banded_cholesky(&h, 2 * n, band);
        Majorised {
            linear,
            offset,
            chol,
            band,
            tau_col: eps.tau_col[which],
        }
    }
}

/// The lower band of the Cholesky factor of the symmetric positive semidefinite banded
/// matrix whose lower band is `h` (row k, column k − j at k·(band + 1) + j), with 10⁻⁹ of its
/// largest diagonal entry (or 10⁻³⁰) added to the diagonal: a factor L with LLᵀ ⪰ H, which
/// keeps the majoriser an upper bound.
fn banded_cholesky(h: &[f64], n: usize, band: usize) -> Vec<f64> {
    let w = band + 1;
    let max_diag = (0..n).map(|k| h[k * w]).fold(0.0f64, f64::max);
    let ridge = (1e-9 * max_diag).max(1e-30);
    let mut l = vec![0.0; n * w];
    for k in 0..n {
        for j in k.saturating_sub(band)..=k {
            let mut sum = h[k * w + (k - j)];
            for m in k.saturating_sub(band).max(j.saturating_sub(band))..j {
                sum -= l[k * w + (k - m)] * l[j * w + (j - m)];
            }
            if j == k {
                l[k * w] = (sum + ridge).max(ridge).sqrt();
            } else {
                l[k * w + (k - j)] = sum / l[j * w];
            }
        }
    }
    l
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use crate::plan::chance::Chance;
    use crate::plan::p4::chance::ChanceRow;
    use crate::plan::p4::rate::RateRow;
    use crate::plan::sco::{solve_p4_step, Step};
    use crate::plan::{plan, ObstacleMode, P4Distances, PlanOptions, Problem, Promise};
    use crate::world::World;

    fn site(x: f64, y: f64, height_m: f64) -> Site {
        Site {
            position_m: Vec2::new(x, y),
            height_m,
        }
    }

    proptest! {
        /// d(p0 + Δ) ≤ d⁰ + ∇d⁰·Δ + ½ΔᵀMΔ for every Δ in the disc the bound was made for
        /// (up to rounding, 10⁻¹² of the distance), over sites above, below and level with the
        /// antenna, points near and far, and reaches up to 3 m; a refused bound only where the
        /// distance can come within 0.1 m of the site.
        #[test]
        fn the_majoriser_bounds_the_distance_over_its_disc(
            sx in -20.0..20.0f64, sy in -20.0..20.0f64, h in -5.0..5.0f64,
            px in -20.0..20.0f64, py in -20.0..20.0f64, reach in 1e-3..3.0f64,
            frac in 0.0..=1.0f64, angle in 0.0..std::f64::consts::TAU,
        ) {
            let s = site(sx, sy, h + 0.5);
            let p0 = Vec2::new(px, py);
            let d = |p: Vec2| s.distance_m(p, 0.5);
            let Some(m) = curvature_bound(p0, s, 0.5, reach) else {
                let r_min = (h * h + ((p0 - s.position_m).norm() - reach).max(0.0).powi(2)).sqrt();
                prop_assert!(r_min <= MIN_MAJORISED_DISTANCE_M);
                return Ok(());
            };
            let d0 = d(p0);
            let g = (p0 - s.position_m) / d0;
            let delta = Vec2::new(angle.cos(), angle.sin()) * (reach * frac);
            let quad = (0..2)
                .flat_map(|a| (0..2).map(move |b| (a, b)))
                .map(|(a, b)| m.entry(a, b) * delta[a] * delta[b])
                .sum::<f64>();
            let bound = d0 + g.dot(&delta) + 0.5 * quad;
            prop_assert!(d(p0 + delta) <= bound + 1e-12 * d0, "{} > {bound}", d(p0 + delta));
        }

        /// The banded factor meets LLᵀ = H + ridge·I to rounding, so LLᵀ ⪰ H, for H a sum of
        /// banded rank-one terms like the rows' (some rows and columns left zero).
        #[test]
        fn the_banded_factor_reproduces_h_plus_its_ridge(
            n in 1usize..24, band in 0usize..7,
            terms in prop::collection::vec(
                (0usize..24, prop::collection::vec(-2.0..2.0f64, 8), 0.0..3.0f64),
                0..40,
            ),
        ) {
            let w = band + 1;
            let mut full = vec![vec![0.0; n]; n];
            for (start, v, weight) in &terms {
                let start = start % n;
                let len = (band + 1).min(n - start);
                for a in 0..len {
                    for b in 0..len {
                        full[start + a][start + b] += weight * v[a] * v[b];
                    }
                }
            }
            let mut h = vec![0.0; n * w];
            for k in 0..n {
                for j in 0..=band.min(k) {
                    h[k * w + j] = full[k][k - j];
                }
            }
            let l = banded_cholesky(&h, n, band);
            let max_diag = (0..n).map(|k| full[k][k]).fold(0.0f64, f64::max);
            let ridge = (1e-9 * max_diag).max(1e-30);
            let at = |r: usize, c: usize| {
                if c <= r && r - c <= band { l[r * w + (r - c)] } else { 0.0 }
            };
            for r in 0..n {
                for c in 0..n {
                    let llt: f64 = (0..n).map(|m| at(r, m) * at(c, m)).sum();
                    let want = full[r][c] + if r == c { ridge } else { 0.0 };
                    prop_assert!(
                        (llt - want).abs() <= 1e-9 * (1.0 + max_diag),
                        "({r}, {c}): {llt} vs {want}"
                    );
                }
            }
        }
    }

    /// The majorised P4 is a restriction of the exact one: its solution meets the exact rate
    /// and chance rows (the weights and constants at the linearisation point, the exact
    /// distances at the solution's samples), the row's majorised sum lies between the exact
    /// sum and the row's bound (binding by the third step), and its energy is not below the
    /// exact P4's optimum. Three steps from the MR start on the paper world (far from the
    /// optimum: the steps use the whole trust region), with r_min just below MR's promise
    /// (1.611 Gbit/s) so that the rate row binds, then with the chance constraint at P = 0.95
    /// and r_min just below MR's chance value, so that the chance row binds.
    #[test]
    fn a_majorised_p4_solution_meets_the_exact_rows() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/paper.toml");
        let base = Problem::from_world(&World::from_file(path).expect("the paper world"));
        let promise = Promise::los_aware_for(&base);
        let first = plan(&base, promise, &PlanOptions::default());
        let chance = Chance::for_problem(&base, 0.95);
        let mr = first.mr_path.clone().expect("MR");
        let mut rate_only = base.clone();
        rate_only.mission.rate_min_bps = 1.6e9;
        // The chance value of MR less 10 Mbit/s, so that the chance row binds.
        let mut with_chance = base.clone();
        with_chance.mission.rate_min_bps =
            crate::plan::sco::chance_rate_bps(&base, &promise, &chance, &mr) - 1e7;
        for (problem, chance) in [(&rate_only, None), (&with_chance, Some(&chance))] {
            let mut prev = mr.clone();
            for j in 0..3 {
                let solve = |distances| {
                    let step = Step {
                        mode: ObstacleMode::Reference,
                        trust_m: problem.planner.trust_region_m,
                        max_iter: None,
                        chance,
                        known: None,
                        distances,
                    };
                    solve_p4_step(problem, &promise, &prev, &step)
                };
                let (maj, exact) = (solve(P4Distances::Majorised), solve(P4Distances::Cones));
                assert!(
                    !maj.waypoints.is_empty() && !exact.waypoints.is_empty(),
                    "step {j}"
                );
                let at = Around::new(problem, &promise, &prev);
                let cols = Columns::new(prev.len() - 1);
                let rate = RateRow::linearise(&at, &cols);
                let ch = ChanceRow::linearise(&at, &cols, chance, None);
                let reach = super::super::layout::trust_reach_m(problem.planner.trust_region_m);
                let mut c2 = Columns::new(prev.len() - 1);
                let eps = DistanceEpigraphs::allocate(
                    &at,
                    &rate,
                    &ch,
                    &mut c2,
                    P4Distances::Majorised,
                    reach,
                );
                assert!(
                    eps.ta_col
                        .iter()
                        .chain(&eps.ti_col)
                        .all(|&c| c == usize::MAX),
                    "every distance majorised"
                );
                let zr = problem.robot.antenna_height_m;
                let (mut rate_lhs, mut chance_lhs) = (0.0, 0.0);
                for (i, smp) in at.samples.iter().enumerate() {
                    let mut p = smp.v0_coefficient * at.v0;
                    for &(k, c) in smp.weights() {
                        p += c * maj.waypoints[k];
                    }
                    let (da, di) = (
                        problem.access_point.site.distance_m(p, zr),
                        problem.irs.site.distance_m(p, zr),
                    );
                    rate_lhs += rate.w_a[i] * da + rate.w_i[i] * di;
                    chance_lhs += ch.c_a[i] * da + ch.c_i[i] * di;
                }
                // The row the case makes bind is tight in its majorised form at the solution.
                let (which, weights, bound) = match chance {
                    None => (0, [&rate.w_a[..], &rate.w_i[..]], rate.constant),
                    Some(_) => (1, [&ch.c_a[..], &ch.c_i[..]], ch.constant),
                };
                let scale = 1.0 / problem.radio.bandwidth_hz;
                let m = Majorised::build(&at, &cols, &eps, which, weights, scale);
                let delta: Vec<f64> = (1..prev.len() - 1)
                    .flat_map(|k| (0..2).map(move |a| (k, a)))
                    .map(|(k, a)| maj.waypoints[k][a] - prev[k][a])
                    .collect();
                let n = delta.len();
                let quad: f64 = (0..n)
                    .map(|j| {
                        (j..n.min(j + m.band + 1))
                            .map(|k| m.chol[k * (m.band + 1) + (k - j)] * delta[k])
                            .sum::<f64>()
                            .powi(2)
                    })
                    .sum();
                let lin: f64 = m.linear.iter().zip(&delta).map(|(a, d)| a * d).sum();
                let maj_lhs = m.offset + lin + quad;
                let exact_lhs = scale * if which == 0 { rate_lhs } else { chance_lhs };
                // The bound is above the exact sum at the solution, and P4 keeps it below the
                // row's bound; by the third step the row binds.
                assert!(
                    exact_lhs <= maj_lhs + 1e-12 * maj_lhs.abs(),
                    "step {j}: {exact_lhs} > {maj_lhs}"
                );
                assert!(
                    maj_lhs <= bound * scale * (1.0 + 1e-7),
                    "step {j}: {maj_lhs} > {}",
                    bound * scale
                );
                if j == 2 {
                    assert!(
                        maj_lhs >= bound * scale * (1.0 - 1e-6),
                        "step {j}: the row does not bind"
                    );
                }
                let tol = |c: f64| c + 1e-7 * c.abs();
                assert!(
                    rate_lhs <= tol(rate.constant),
                    "step {j}: {rate_lhs} > {}",
                    rate.constant
                );
                assert!(
                    chance_lhs <= tol(ch.constant),
                    "step {j}: {chance_lhs} > {}",
                    ch.constant
                );
                let e_maj = problem.path_energy_j(&maj.waypoints);
                let e_exact = problem.path_energy_j(&exact.waypoints);
                assert!(
                    e_maj >= e_exact - 1e-6 * e_exact,
                    "step {j}: {e_maj} < {e_exact}"
                );
                prev = maj.waypoints;
            }
        }
    }
}

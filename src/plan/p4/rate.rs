//! con_Rate4 (eq. avg_rate_appx, each partial paired with its own distance, DESIGN §3.3):
//! r̄*_app ≥ r_min ⇔ Σ_i (w_a,i t_a,i + w_i,i t_i,i) ≤ Σ_i (ω_i r_i⁰ + w_a,i d_a,i⁰ +
//! w_i,i d_i,i⁰) − D·r_min, w = −ω·∂r*/∂d ≥ 0 at the previous iterate (eq. grad_rate), with
//! the distance epigraphs t_a,i ≥ ‖(p_i − q_a, z_a − z_r)‖, t_i,i ≥ ‖(p_i − q_i, z_i − z_r)‖
//! (SOC) of each sample p_i; samples on fixed waypoints only contribute constants.

use super::chance::ChanceRow;
use super::layout::{Around, Columns, Rows};
use super::majorise::{curvature_bound, Curvature, Majorised};
use crate::plan::sco::link_distances;
use crate::plan::P4Distances;

/// The rate row's weights and constant at the previous iterate.
pub(super) struct RateRow {
    /// w_a,i ≥ 0 per sample (zero on constant samples).
    pub w_a: Vec<f64>,
    /// w_i,i ≥ 0 per sample.
    pub w_i: Vec<f64>,
    /// The right-hand side Σ (ω r⁰ + w_i d_i⁰ + w_a d_a⁰) − D·r_min (bit/s).
    pub constant: f64,
}

impl RateRow {
    /// Linearises the promised average around `at` (one weight pair per sample).
    pub fn linearise(at: &Around, cols: &Columns) -> RateRow {
        let (problem, promise) = (at.problem, at.promise);
        let n_samples = at.samples.len();
        let mut constant = -at.denom() * problem.mission.rate_min_bps;
        let mut w_a = vec![0.0; n_samples];
        let mut w_i = vec![0.0; n_samples];
        for (i, smp) in at.samples.iter().enumerate() {
            let model = promise.model_for(at.classes[i]);
            let omega = promise.average.raw_weight(i, n_samples);
            let (di, da) = link_distances(problem, smp.p);
            let r0 = model.rate_bps(di, da);
            if at.sample_var(cols, smp) {
                let (gi, ga) = model.rate_gradient(di, da);
                w_i[i] = omega * (-gi).max(0.0);
                w_a[i] = omega * (-ga).max(0.0);
                constant += omega * r0 + w_i[i] * di + w_a[i] * da;
            } else {
                constant += omega * r0;
            }
        }
        RateRow { w_a, w_i, constant }
    }

    /// True when some weight is positive (else the row is a constant and left out).
    pub fn needed(&self) -> bool {
        (0..self.w_a.len()).any(|i| self.w_a[i] > 0.0 || self.w_i[i] > 0.0)
    }
}

/// The distance epigraph columns t_a,i, t_i,i: one where the rate row or the chance row has
/// a positive weight (`usize::MAX`: none) and the distance is not majorised.
pub(super) struct DistanceEpigraphs {
    pub ta_col: Vec<usize>,
    pub ti_col: Vec<usize>,
    /// Per sample, AP then IRS: the curvature bound M (1/m) of the quadratic majoriser
    /// d(p) ≤ d⁰ + ∇d⁰·(p − p⁰) + ½(p − p⁰)ᵀM(p − p⁰) that stands for the distance in the
    /// rows ([`Majorised`]), or `None` where the distance keeps its exact cone.
    pub curvature: Vec<[Option<Curvature>; 2]>,
    /// The first of the epigraph columns τ_b of each row's quadratic, one per block of
    /// [`QUADRATIC_BLOCK_ROWS`] rows (rate, chance; `usize::MAX`: none).
    pub tau_col: [usize; 2],
}

impl DistanceEpigraphs {
    /// Adds the columns, per sample t_a then t_i, or none for a distance `form` majorises.
    pub fn allocate(
        at: &Around,
        rate: &RateRow,
        chance: &ChanceRow,
        cols: &mut Columns,
        form: P4Distances,
        trust_reach_m: f64,
    ) -> DistanceEpigraphs {
        let n_samples = rate.w_a.len();
        let mut ta_col = vec![usize::MAX; n_samples];
        let mut ti_col = vec![usize::MAX; n_samples];
        let mut curvature = vec![[None, None]; n_samples];
        let zr = at.problem.robot.antenna_height_m;
        let sites = [at.problem.access_point.site, at.problem.irs.site];
        for (i, smp) in at.samples.iter().enumerate() {
            let weighted = [
                rate.w_a[i] > 0.0 || chance.c_a[i] > 0.0,
                rate.w_i[i] > 0.0 || chance.c_i[i] > 0.0,
            ];
            for s in 0..2 {
                if !weighted[s] {
                    continue;
                }
                if form == P4Distances::Majorised {
                    let reach: f64 = smp
                        .weights()
                        .iter()
                        .filter(|&&(k, _)| cols.is_var(k))
                        .map(|&(_, c)| c.abs())
                        .sum::<f64>()
                        * trust_reach_m;
                    curvature[i][s] = curvature_bound(smp.p, sites[s], zr, reach);
                }
                if curvature[i][s].is_none() {
                    let col = cols.push();
                    if s == 0 {
                        ta_col[i] = col;
                    } else {
                        ti_col[i] = col;
                    }
                }
            }
        }
        let mut tau_col = [usize::MAX; 2];
        if curvature.iter().flatten().any(Option::is_some) {
            for (r, w) in [(&rate.w_a, &rate.w_i), (&chance.c_a, &chance.c_i)]
                .iter()
                .enumerate()
            {
                let used = (0..n_samples).any(|i| {
                    (w.0[i] > 0.0 && curvature[i][0].is_some())
                        || (w.1[i] > 0.0 && curvature[i][1].is_some())
                });
                if used {
                    tau_col[r] = cols.n;
                    for _ in 0..quadratic_blocks(cols) {
                        cols.push();
                    }
                }
            }
        }
        DistanceEpigraphs {
            ta_col,
            ti_col,
            curvature,
            tau_col,
        }
    }

    /// Appends the rate row when it is needed and the chance row when it is imposed, both
    /// scaled by 1/B ([`DistanceEpigraphs::weighted_row`]); their majorised quadratics, whose
    /// cones [`DistanceEpigraphs::append_majorised`] appends.
    pub fn append_rows(
        &self,
        at: &Around,
        cols: &Columns,
        rate: &RateRow,
        chance: &ChanceRow,
        rows: &mut Rows,
    ) -> [Option<Majorised>; 2] {
        let rate_q = if rate.needed() {
            self.weighted_row(at, cols, 0, [&rate.w_a, &rate.w_i], rate.constant, rows)
        } else {
            None
        };
        let chance_q = if chance.imposed {
            self.weighted_row(
                at,
                cols,
                1,
                [&chance.c_a, &chance.c_i],
                chance.constant,
                rows,
            )
        } else {
            None
        };
        [rate_q, chance_q]
    }

    /// The row Σ_i (w_ap,i t_a,i + w_irs,i t_i,i)/B ≤ constant/B over the allocated columns,
    /// with each majorised distance's t replaced by its majoriser: the linear part joins the
    /// row on the waypoints, the quadratic part is the epigraph τ of row `which` (0 rate,
    /// 1 chance), whose cone [`DistanceEpigraphs::append_majorised`] appends.
    pub fn weighted_row(
        &self,
        at: &Around,
        cols: &Columns,
        which: usize,
        [w_ap, w_irs]: [&[f64]; 2],
        constant: f64,
        rows: &mut Rows,
    ) -> Option<Majorised> {
        let scale = 1.0 / at.problem.radio.bandwidth_hz;
        let mut ent = Vec::new();
        for i in 0..self.ta_col.len() {
            if self.ta_col[i] != usize::MAX {
                ent.push((self.ta_col[i], w_ap[i] * scale));
            }
            if self.ti_col[i] != usize::MAX {
                ent.push((self.ti_col[i], w_irs[i] * scale));
            }
        }
        let maj = (self.tau_col[which] != usize::MAX)
            .then(|| Majorised::build(at, cols, self, which, [w_ap, w_irs], scale));
        let mut rhs = constant * scale;
        if let Some(m) = &maj {
            for k in 1..cols.k_slots {
                for dd in 0..2 {
                    let a = m.linear[2 * (k - 1) + dd];
                    ent.push((cols.q(k) + dd, a));
                    rhs += a * at.prev[k][dd];
                }
            }
            for b in 0..quadratic_blocks(cols) {
                ent.push((m.tau_col + b, 1.0));
            }
            rhs -= m.offset;
        }
        rows.row(&ent, rhs);
        maj
    }

    /// The cones τ_b ≥ ‖G_b (q − q⁰)‖² of the majorised rows, one per block G_b of
    /// [`QUADRATIC_BLOCK_ROWS`] rows of G, as second-order cones ‖(τ_b − 1, 2G_b(q − q⁰))‖ ≤
    /// τ_b + 1.
    pub fn append_majorised(
        at: &Around,
        cols: &Columns,
        quadratics: [Option<Majorised>; 2],
        rows: &mut Rows,
    ) {
        let n = 2 * cols.interior();
        let col_of = |j: usize| cols.q(j / 2 + 1) + j % 2;
        let q0_of = |j: usize| at.prev[j / 2 + 1][j % 2];
        let per = QUADRATIC_BLOCK_ROWS;
        for m in quadratics.iter().flatten() {
            for (b, j0) in (0..n).step_by(per).enumerate() {
                let tau = m.tau_col + b;
                rows.row(&[(tau, -1.0)], 1.0);
                rows.row(&[(tau, -1.0)], -1.0);
                let j1 = n.min(j0 + per);
                for j in j0..j1 {
                    let mut ent = Vec::with_capacity(m.band + 1);
                    let mut rhs = 0.0;
                    for k in j..n.min(j + m.band + 1) {
                        let l = m.chol[k * (m.band + 1) + (k - j)];
                        ent.push((col_of(k), -2.0 * l));
                        rhs -= 2.0 * l * q0_of(k);
                    }
                    rows.row(&ent, rhs);
                }
                rows.second_order_cone(2 + j1 - j0);
            }
        }
    }

    /// The cones t ≥ ‖(p_i − q_site, z_site − z_r)‖ of each sample p_i, AP then IRS.
    pub fn append_cones(&self, at: &Around, cols: &Columns, rows: &mut Rows) {
        let problem = at.problem;
        let zr = problem.robot.antenna_height_m;
        let (ap, irs) = (problem.access_point.site, problem.irs.site);
        for (i, smp) in at.samples.iter().enumerate() {
            for (col, site) in [(self.ta_col[i], ap), (self.ti_col[i], irs)] {
                if col == usize::MAX {
                    continue;
                }
                rows.row(&[(col, -1.0)], 0.0);
                for dd in 0..2 {
                    let (ent, fixed) = at.sample_affine(cols, smp, dd);
                    rows.row(&ent, -site.position_m[dd] + fixed);
                }
                rows.row(&[], site.height_m - zr);
                rows.second_order_cone(4);
            }
        }
    }
}

/// Rows of G per cone of a majorised row: the quadratic ‖G(q − q⁰)‖² is a sum over blocks
/// of 32 rows, each block's part bounded by its own τ_b in a cone of dimension 34, the row
/// holding Σ_b τ_b. One cone of dimension 2K instead made clarabel's KKT system dearer
/// at K = 300 (criterion `plan_k300` 639 against 594 ms; 2-row blocks 703 ms), at the same
/// K = 30 time (BENCHMARKS.md, session 10).
const QUADRATIC_BLOCK_ROWS: usize = 32;

/// The epigraph columns τ_b of one row's quadratic.
fn quadratic_blocks(cols: &Columns) -> usize {
    (2 * cols.interior()).div_ceil(QUADRATIC_BLOCK_ROWS)
}

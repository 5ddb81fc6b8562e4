//! con_Rate4 (eq. avg_rate_appx, each partial paired with its own distance, DESIGN §3.3):
//! r̄*_app ≥ r_min ⇔ Σ_i (w_a,i t_a,i + w_i,i t_i,i) ≤ Σ_i (ω_i r_i⁰ + w_a,i d_a,i⁰ +
//! w_i,i d_i,i⁰) − D·r_min, w = −ω·∂r*/∂d ≥ 0 at the previous iterate (eq. grad_rate), with
//! the distance epigraphs t_a,i ≥ ‖(p_i − q_a, z_a − z_r)‖, t_i,i ≥ ‖(p_i − q_i, z_i − z_r)‖
//! (SOC) of each sample p_i; samples on fixed waypoints only contribute constants.

use super::chance::ChanceRow;
use super::layout::{Around, Columns, Rows};
use crate::plan::sco::link_distances;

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

    /// Appends the rate row, scaled by 1/B, when needed.
    pub fn append(&self, at: &Around, eps: &DistanceEpigraphs, rows: &mut Rows) {
        if self.needed() {
            eps.weighted_row(at, &self.w_a, &self.w_i, self.constant, rows);
        }
    }
}

/// The distance epigraph columns t_a,i, t_i,i: one where the rate row or the chance row has
/// a positive weight (`usize::MAX`: none).
pub(super) struct DistanceEpigraphs {
    pub ta_col: Vec<usize>,
    pub ti_col: Vec<usize>,
}

impl DistanceEpigraphs {
    /// Adds the columns, per sample t_a then t_i.
    pub fn allocate(rate: &RateRow, chance: &ChanceRow, cols: &mut Columns) -> DistanceEpigraphs {
        let n_samples = rate.w_a.len();
        let mut ta_col = vec![usize::MAX; n_samples];
        let mut ti_col = vec![usize::MAX; n_samples];
        for i in 0..n_samples {
            if rate.w_a[i] > 0.0 || chance.c_a[i] > 0.0 {
                ta_col[i] = cols.push();
            }
            if rate.w_i[i] > 0.0 || chance.c_i[i] > 0.0 {
                ti_col[i] = cols.push();
            }
        }
        DistanceEpigraphs { ta_col, ti_col }
    }

    /// The row Σ_i (a_i t_a,i + i_i t_i,i)/B ≤ constant/B over the allocated columns.
    pub fn weighted_row(&self, at: &Around, a: &[f64], i_: &[f64], constant: f64, rows: &mut Rows) {
        let scale = 1.0 / at.problem.radio.bandwidth_hz;
        let mut ent = Vec::new();
        for i in 0..self.ta_col.len() {
            if self.ta_col[i] != usize::MAX {
                ent.push((self.ta_col[i], a[i] * scale));
            }
            if self.ti_col[i] != usize::MAX {
                ent.push((self.ti_col[i], i_[i] * scale));
            }
        }
        rows.row(&ent, constant * scale);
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

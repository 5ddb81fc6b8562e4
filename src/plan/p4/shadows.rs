//! The LOS classes frozen for one P4 (DESIGN §6.2). A sample NLOS to a site stays in the
//! shadow (of one obstacle) that contains it, by the cone ‖L·p + λ·u + w‖ ≤ λ with its own
//! λ ∈ [λ_min, λ_max], unless it cannot leave that shadow within the trust region (then it
//! needs no cone); a sample LOS to a site stays out of every shadow of that site that it
//! could reach within the trust region, by the supporting half-plane at the shadow's point
//! nearest to it. The previous iterate satisfies both, so P4 stays feasible there.

use super::layout::{trust_reach_m, Around, Columns, Rows};
use crate::geometry::shadow::Shadow;
use crate::geometry::Vec2;

/// How far a LOS sample is kept from a shadow beyond its supporting line (m): the exact
/// LOS test must see the ray clear, not grazing.
pub const SHADOW_MARGIN_M: f64 = 1e-6;

/// How far inside its shadow's cone a NLOS sample is kept (in the cone's units, λ − ‖·‖).
pub const SHADOW_MARGIN_CONE: f64 = 1e-7;

/// True when `p` is certainly farther than `reach` from the shadow `sh`: a bounded shadow lies
/// in the capsule of radius λ_max·(larger semi-axis) around the segment joining the centres of
/// its nearest and farthest homothets (each homothet E_λ is in the disc of radius λ·a about
/// its centre, which moves along that segment). Unbounded shadows are never skipped.
fn shadow_far(sh: &Shadow, p: Vec2, reach: f64) -> bool {
    let lm = sh.lambda_max();
    if !lm.is_finite() {
        return false;
    }
    let o = sh.obstacle();
    let s = sh.site();
    let c0 = s + sh.lambda_min() * (o.center - s);
    let c1 = s + lm * (o.center - s);
    let d = c1 - c0;
    let t = if d.norm_squared() > 0.0 {
        ((p - c0).dot(&d) / d.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let r = lm * o.semi_axes[0].max(o.semi_axes[1]);
    (p - (c0 + t * d)).norm() - r > reach
}

/// A LOS half-plane n·p_i ≥ h on sample i.
type LosPlane = (usize, Vec2, f64);

/// The shadow constraints of one P4 (module docs).
#[derive(Default)]
pub(super) struct ShadowRows {
    /// (sample, site, shadow) of each NLOS cone.
    cone_of: Vec<(usize, usize, usize)>,
    /// The λ column of each NLOS cone.
    lambda_col: Vec<usize>,
    /// The LOS half-planes.
    los_planes: Vec<LosPlane>,
}

impl ShadowRows {
    /// The cones (adding their λ columns) and half-planes of a LOS-aware promise around `at`
    /// with trust region `trust_m`; none for a LOS-blind one.
    pub fn collect(at: &Around, cols: &mut Columns, trust_m: f64) -> ShadowRows {
        let mut out = ShadowRows::default();
        if at.promise.is_los_aware() {
            out.nlos_cones(at, cols, trust_m);
            out.los_planes_of(at, cols, trust_reach_m(trust_m));
        }
        out
    }

    /// One cone per variable sample NLOS to a site, in the first shadow containing it,
    /// unless the sample cannot leave that shadow: a sample Σ c_k q_k moves by at most
    /// Σ |c_k|·T (variable k) in the trust region, and when the disc of that radius (with the
    /// trust reach's allowance) lies in the shadow with the cone's margin
    /// ([`Shadow::contains_disc`]), the cone cannot bind. Leaving it out does not change P4's
    /// feasible set, only its size (most of the NLOS cones of the README's plan: BENCHMARKS.md,
    /// issue 21 session 8).
    fn nlos_cones(&mut self, at: &Around, cols: &mut Columns, trust_m: f64) {
        // No certificate without a trust region (a negative T, the solver-fault override).
        let per_move = (trust_m > 0.0).then(|| trust_reach_m(trust_m));
        for (i, smp) in at.samples.iter().enumerate() {
            if !at.sample_var(cols, smp) {
                continue;
            }
            // How far the sample can move: Σ |c_k| over its variable waypoints, times the reach.
            let reach = per_move.map(|r| {
                let moves: f64 = smp
                    .weights()
                    .iter()
                    .filter(|&&(k, _)| cols.is_var(k))
                    .map(|&(_, c)| c.abs())
                    .sum();
                moves * r
            });
            for site in 0..2 {
                let clear = if site == 0 {
                    at.classes[i].ap
                } else {
                    at.classes[i].irs
                };
                let shadows = &at.problem.shadows[site];
                if clear {
                    continue;
                }
                if let Some(j) = shadows.iter().position(|sh| sh.lambda_for(smp.p).is_some()) {
                    if reach.is_some_and(|r| shadows[j].contains_disc(smp.p, r, SHADOW_MARGIN_CONE))
                    {
                        continue;
                    }
                    self.cone_of.push((i, site, j));
                    self.lambda_col.push(cols.push());
                }
                // NLOS without a containing shadow (the two exact tests disagree on the
                // boundary): no constraint; the NLOS model is below the LOS one for d ≥ 1 m,
                // so the promise stays a lower bound.
            }
        }
    }

    /// LOS samples, per segment, site and reachable shadow. When every sample of the segment
    /// is LOS to the site, one half-plane on the segment's two waypoints keeps the whole
    /// segment (hence every sample) out of that shadow, by convexity: the supporting
    /// half-plane at the sample nearest the shadow, used when the previous segment lies in it
    /// (so the previous iterate stays feasible). Otherwise each LOS sample gets its own.
    fn los_planes_of(&mut self, at: &Around, cols: &Columns, reach_los: f64) {
        let (samples, prev) = (&at.samples, at.prev);
        let n_samples = samples.len();
        let s_sub = at.promise.subsamples.max(1);
        let clear_of = |i: usize, site: usize| {
            if site == 0 {
                at.classes[i].ap
            } else {
                at.classes[i].irs
            }
        };
        for k in 0..cols.k_slots {
            let (i0, i1) = (k * s_sub, ((k + 1) * s_sub).min(n_samples - 1));
            for site in 0..2 {
                let all_clear = (i0..=i1).all(|i| clear_of(i, site));
                for sh in &at.problem.shadows[site] {
                    let mut planes: Vec<LosPlane> = Vec::new();
                    for i in i0..=i1 {
                        let p = samples[i].p;
                        if !clear_of(i, site) || !at.sample_var(cols, &samples[i]) {
                            continue;
                        }
                        if shadow_far(sh, p, reach_los) {
                            continue;
                        }
                        if let Some((n, h)) = sh.supporting_half_plane(p) {
                            if n.dot(&p) - h <= reach_los {
                                planes.push((i, n, h + SHADOW_MARGIN_M));
                            }
                        }
                    }
                    if planes.is_empty() {
                        continue;
                    }
                    // On the blended reference a sample near a boundary depends on both
                    // neighbouring segments, so the one-plane-per-segment argument does not
                    // hold: every LOS sample gets its own plane.
                    if all_clear && at.promise.blend.is_none() {
                        let nearest = planes
                            .iter()
                            .copied()
                            .min_by(|a, b| {
                                let da = a.1.dot(&samples[a.0].p) - a.2;
                                let db = b.1.dot(&samples[b.0].p) - b.2;
                                da.total_cmp(&db)
                            })
                            .expect("not empty");
                        let (_, n, h) = nearest;
                        if n.dot(&prev[k]) >= h && n.dot(&prev[k + 1]) >= h {
                            for i in [i0, i1] {
                                if at.sample_var(cols, &samples[i]) {
                                    self.los_planes.push((i, n, h));
                                }
                            }
                            continue;
                        }
                    }
                    self.los_planes.extend(planes);
                }
            }
        }
    }

    /// LOS half-planes n·p ≥ h on the samples: −n·(Σ c·q) ≤ −h + n·(fixed part).
    pub fn append_los_planes(&self, at: &Around, cols: &Columns, rows: &mut Rows) {
        for &(i, n, h) in &self.los_planes {
            let mut ent = Vec::new();
            let mut b = -h;
            for dd in 0..2 {
                let (e, fixed) = at.sample_affine(cols, &at.samples[i], dd);
                for (col, v) in e {
                    ent.push((col, n[dd] * v));
                }
                b += n[dd] * fixed;
            }
            rows.row(&ent, b);
        }
    }

    /// λ bounds of the NLOS cones: λ_min ≤ λ ≤ λ_max (no upper row when unbounded).
    pub fn append_lambda_bounds(&self, at: &Around, rows: &mut Rows) {
        for (&(_, site, j), &col) in self.cone_of.iter().zip(&self.lambda_col) {
            let sh = &at.problem.shadows[site][j];
            rows.row(&[(col, -1.0)], -sh.lambda_min());
            let lm = sh.lambda_max();
            if lm.is_finite() {
                rows.row(&[(col, 1.0)], lm);
            }
        }
    }

    /// NLOS cones ‖L·p + λ·u + w‖ ≤ λ − ε (ε keeps the sample strictly inside the shadow).
    pub fn append_cones(&self, at: &Around, cols: &Columns, rows: &mut Rows) {
        for (&(i, site, j), &col) in self.cone_of.iter().zip(&self.lambda_col) {
            let sh = &at.problem.shadows[site][j];
            rows.row(&[(col, -1.0)], -SHADOW_MARGIN_CONE);
            for r in 0..2 {
                let mut ent = Vec::new();
                let mut b = sh.w()[r];
                for dd in 0..2 {
                    let (e, fixed) = at.sample_affine(cols, &at.samples[i], dd);
                    for (c2, v) in e {
                        ent.push((c2, sh.l()[(r, dd)] * v));
                    }
                    b += sh.l()[(r, dd)] * fixed;
                }
                ent.push((col, -sh.u()[r]));
                rows.row(&ent, b);
            }
            rows.second_order_cone(3);
        }
    }
}

//! Problem P4 on clarabel: one convex step of Algorithm 1 around the previous iterate.
//!
//! Variables x = [q_1..q_{K−1} (x, y interleaved), s_1..s_K, t_a,k, t_i,k], the ends
//! q_0 = q_s and q_K = q_d substituted as constants. clarabel minimises ½xᵀPx + cᵀx subject to
//! Ax + s = b, s in a product of cones, listed in row order:
//!
//! * objective (eq. en_mot, P4's objective): Σ_k c1‖Δq_k‖²/Δt in P (upper triangle only),
//!   c2·s_k linear, with the epigraphs s_k ≥ ‖Δq_k‖ (SOC, k = 1..K);
//! * Con_Dist4: s_k ≤ D_max (non-negative rows);
//! * con_Rate4 (eq. avg_rate_appx with each partial paired with its own distance, DESIGN §3.3):
//!   r̄*_app ≥ r_min ⇔ Σ_k (w_a,k t_a,k + w_i,k t_i,k) ≤ Σ_k (r_k⁰ + w_a,k d_a,k⁰ + w_i,k d_i,k⁰)
//!   − K·r_min, w = −∂r*/∂d ≥ 0, with t_a,k ≥ ‖(q_k − q_a, z_a − z_r)‖ and
//!   t_i,k ≥ ‖(q_k − q_i, z_i − z_r)‖ (SOC); the fixed ends contribute constants;
//! * Con_Trust: ‖q_k − q_{j−1,k}‖ ≤ T (SOC);
//! * Con_Ob4, linearised with the gradient 2P⁻¹(q − q_c) (DESIGN §3.1): in
//!   [`ObstacleMode::Segments`] at the point p* of each previous segment where f is smallest,
//!   imposed on both ends of the new segment (DESIGN §3.2); in [`ObstacleMode::Waypoints`] at
//!   each previous waypoint, on that waypoint (the paper's form). Only obstacles the segment
//!   (or waypoint) could reach within the trust region get a row;
//! * the room: T-near walls keep waypoints the robot radius inside (non-negative rows).
//!
//! Every constraint is satisfied by the previous iterate when it is feasible for P3 (the
//! tangent of a convex function is exact at its point; p* is a minimiser along the old
//! segment), so the previous iterate is feasible for P4 and the energy cannot increase
//! (Theorem 1).

#![allow(clippy::needless_range_loop)] // index maths over k mirrors the paper

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::chance::Chance;
use super::promise::{Promise, Sample};
use super::ObstacleMode;
use super::Problem;
use crate::geometry::{EllipticCylinder, Vec2};

/// How far a LOS sample is kept from a shadow beyond its supporting line (m): the exact
/// LOS test must see the ray clear, not grazing.
pub const SHADOW_MARGIN_M: f64 = 1e-6;

/// How far inside its shadow's cone a NLOS sample is kept (in the cone's units, λ − ‖·‖).
pub const SHADOW_MARGIN_CONE: f64 = 1e-7;

/// The result of one P4 solve.
#[derive(Debug, Clone)]
pub struct P4Solution {
    /// The clarabel status.
    pub status: SolverStatus,
    /// The new waypoints q_0..q_K (ends fixed), present when the solver returned a point.
    pub waypoints: Vec<Vec2>,
    /// Wall-clock time of setup + solve (ms).
    pub solve_ms: f64,
    /// Number of variables and constraint rows.
    pub size: (usize, usize),
}

/// Distances (d_i, d_a) of a robot antenna at `q` to the IRS and the AP (3D, m).
pub fn link_distances(problem: &Problem, q: Vec2) -> (f64, f64) {
    let z = problem.robot.antenna_height_m;
    (
        problem.irs.site.distance_m(q, z),
        problem.access_point.site.distance_m(q, z),
    )
}

/// True when `p` is certainly farther than `reach` from the shadow `sh`: a bounded shadow lies
/// in the capsule of radius λ_max·(larger semi-axis) around the segment joining the centres of
/// its nearest and farthest homothets (each homothet E_λ is in the disc of radius λ·a about
/// its centre, which moves along that segment). Unbounded shadows are never skipped.
fn shadow_far(sh: &crate::geometry::shadow::Shadow, p: Vec2, reach: f64) -> bool {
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

/// The fading block of a sample: the slot it lies in (the last waypoint, at t = K·Δt, opens
/// block K, as in the simulation).
pub fn sample_block(s: &Sample) -> usize {
    if s.tau < 1.0 {
        s.seg
    } else {
        s.seg + 1
    }
}

/// The chance constraint's per-sample data (block, ω, model, d_i, d_a).
fn chance_args<'a>(
    problem: &Problem,
    promise: &'a Promise,
    samples: &[Sample],
    classes: &[crate::radio::LosState],
) -> Vec<(usize, f64, &'a crate::rate_model::SnrModel, f64, f64)> {
    let n = samples.len();
    samples
        .iter()
        .zip(classes)
        .enumerate()
        .map(|(i, (s, &los))| {
            let (di, da) = link_distances(problem, s.p);
            (
                sample_block(s),
                promise.average.raw_weight(i, n),
                promise.model_for(los),
                di,
                da,
            )
        })
        .collect()
}

/// The chance-constrained average of a path, (E A − z·σ_A) over the pool of `chance`
/// ([`crate::plan::chance`]; bit/s): the path meets `--qos-confidence` when it is ≥ r_min.
pub fn chance_rate_bps(
    problem: &Problem,
    promise: &Promise,
    chance: &Chance,
    waypoints: &[Vec2],
) -> f64 {
    let samples = promise.samples(waypoints);
    let classes: Vec<crate::radio::LosState> = samples
        .iter()
        .map(|s| {
            if promise.is_los_aware() {
                problem.env.los(s.p)
            } else {
                crate::radio::LosState {
                    ap: true,
                    irs: true,
                }
            }
        })
        .collect();
    let args = chance_args(problem, promise, &samples, &classes);
    let (mean, sigma) = chance.moments(&args);
    (mean - chance.z * sigma) / (samples.len().max(2) - 1) as f64
}

/// The mean and the standard deviation over fading of a path's episode average A by the
/// chance model of `chance`'s pool ([`crate::plan::chance`]; bit/s each), on the nodes of
/// [`super::promise::integration_nodes`] (each with its own class, block and weight): the
/// chance model of the time integral.
pub fn chance_moments_nodes_bps(
    problem: &Problem,
    promise: &Promise,
    chance: &Chance,
    nodes: &[super::promise::IntegrationNode],
) -> (f64, f64) {
    let args: Vec<(usize, f64, &crate::rate_model::SnrModel, f64, f64)> = nodes
        .iter()
        .map(|n| {
            let (di, da) = link_distances(problem, n.p);
            (n.block, n.weight, promise.model_for(n.los), di, da)
        })
        .collect();
    let d: f64 = nodes.iter().map(|n| n.weight).sum();
    let (mean, sigma) = chance.moments(&args);
    (mean / d, sigma / d)
}

/// A lower bound of the Euclidean distance (m) from any point where f ≥ `f_val` to the
/// inflated ellipse f ≤ d_s: (√f − √d_s)·b_min (the homothetic ellipses are b_min-balls apart
/// per unit of scale).
fn reach_bound(f_val: f64, safety: f64, semi_axes: [f64; 2]) -> f64 {
    (f_val.max(0.0).sqrt() - safety.sqrt()) * semi_axes[0].min(semi_axes[1])
}

/// The linearised obstacle constraint of eq. grad_obs / Con_Ob4 at the point `p`, with the
/// correct gradient ∇f(p) = 2P⁻¹(p − q_c) (DESIGN §3.1): f(p) + ∇f(p)ᵀ(q − p) ≥ d_s, returned
/// normalised as (ĝ, h) meaning ĝ·q ≥ h with ‖ĝ‖ = 1. f is convex, so every q of the
/// half-plane has f(q) ≥ d_s. `None` at the centre (no direction).
pub fn obstacle_half_plane(o: &EllipticCylinder, p: Vec2, safety: f64) -> Option<(Vec2, f64)> {
    let f = o.quad_form(p);
    let g = o.quad_form_gradient(p);
    let gn = g.norm();
    if gn.is_nan() || gn <= 0.0 {
        return None;
    }
    Some((g / gn, (safety - f + g.dot(&p)) / gn))
}

/// Sparse problem data under construction.
struct Builder {
    ri: Vec<usize>,
    ci: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
}

impl Builder {
    fn row(&mut self, entries: &[(usize, f64)], b: f64) {
        let r = self.b.len();
        for &(c, v) in entries {
            if v != 0.0 {
                self.ri.push(r);
                self.ci.push(c);
                self.v.push(v);
            }
        }
        self.b.push(b);
    }
}

/// Builds and solves P4 around `prev` (q_0..q_K, K ≥ 2) for `problem` and the rate promise
/// `promise`, with trust region `trust_m`.
pub fn solve_p4(
    problem: &Problem,
    promise: impl Into<Promise>,
    prev: &[Vec2],
    mode: ObstacleMode,
    trust_m: f64,
) -> P4Solution {
    solve_p4_with(problem, &promise.into(), prev, mode, trust_m, None, None)
}

/// [`solve_p4`] with clarabel's iteration limit replaced by `max_iter` (when `Some`).
pub fn solve_p4_with(
    problem: &Problem,
    promise: &Promise,
    prev: &[Vec2],
    mode: ObstacleMode,
    trust_m: f64,
    max_iter: Option<u32>,
    chance: Option<&Chance>,
) -> P4Solution {
    let t0 = std::time::Instant::now();
    let k_slots = prev.len() - 1;
    let nin = k_slots - 1; // interior waypoints q_1..q_{K−1}
    let nq = 2 * nin;
    let xi = |k: usize| 2 * (k - 1); // column of x_k (k = 1..K−1); y_k is xi + 1
    let is_var = |k: usize| k >= 1 && k < k_slots;
    let s_col = |k: usize| nq + (k - 1); // k = 1..K
    let dt = problem.mission.slot_s;
    let e = problem.robot.energy;
    let d_max = problem.d_max_m();
    let ds = problem.planner.safety;
    let zr = problem.robot.antenna_height_m;
    let ap = problem.access_point.site;
    let irs = problem.irs.site;
    // The affine form of a sample's coordinate dd: (entries −c·x on the variable waypoints,
    // Σ c·q of the fixed ones), so that slack = b − A·x is the coordinate itself.
    let v0 = promise.blend.map_or(Vec2::zeros(), |b| b.v0);
    let sample_affine = |smp: &super::promise::Sample, dd: usize| {
        let mut ent: Vec<(usize, f64)> = Vec::new();
        let mut fixed = smp.v0w * v0[dd];
        for &(k, c) in smp.weights() {
            if c == 0.0 {
                continue;
            }
            if is_var(k) {
                ent.push((xi(k) + dd, -c));
            } else {
                fixed += c * prev[k][dd];
            }
        }
        (ent, fixed)
    };

    // Rate weights at the previous iterate (eq. grad_rate, paired per DESIGN §3.3), one per
    // sample of the promise (the waypoints for the paper's). Each sample is the point
    // c0·q_seg + c1·q_{seg+1}; a sample none of whose waypoints is a variable is a constant.
    let samples = promise.samples(prev);
    let n_samples = samples.len();
    let denom = (n_samples.max(2) - 1) as f64;
    let mut rate_const = -denom * problem.mission.rate_min_bps;
    let mut w_a = vec![0.0; n_samples];
    let mut w_i = vec![0.0; n_samples];
    let mut classes = Vec::with_capacity(n_samples);
    let sample_var =
        |smp: &super::promise::Sample| smp.weights().iter().any(|&(k, c)| c != 0.0 && is_var(k));
    for (i, smp) in samples.iter().enumerate() {
        let los = if promise.is_los_aware() {
            problem.env.los(smp.p)
        } else {
            crate::radio::LosState {
                ap: true,
                irs: true,
            }
        };
        classes.push(los);
        let model = promise.model_for(los);
        let omega = promise.average.raw_weight(i, n_samples);
        let (di, da) = link_distances(problem, smp.p);
        let r0 = model.rate_bps(di, da);
        if sample_var(smp) {
            let (gi, ga) = model.rate_gradient(di, da);
            w_i[i] = omega * (-gi).max(0.0);
            w_a[i] = omega * (-ga).max(0.0);
            rate_const += omega * r0 + w_i[i] * di + w_a[i] * da;
        } else {
            rate_const += omega * r0;
        }
    }
    // The chance constraint's linearisation (plan::chance): G0 + Σ ∂G/∂d·(d − d0) ≥ D·r_min,
    // i.e. Σ c_i·t_i ≤ G0 + Σ c_i·d0_i − D·r_min with c = −∂G/∂d ≥ 0.
    let mut c_a = vec![0.0; n_samples];
    let mut c_i = vec![0.0; n_samples];
    let mut chance_const = 0.0;
    if let Some(ch) = chance {
        let args = chance_args(problem, promise, &samples, &classes);
        let (g0, grad) = ch.evaluate(&args);
        chance_const = g0 - denom * problem.mission.rate_min_bps;
        for (i, smp) in samples.iter().enumerate() {
            if sample_var(smp) {
                let (di, da) = (args[i].3, args[i].4);
                c_i[i] = (-grad[i][0]).max(0.0);
                c_a[i] = (-grad[i][1]).max(0.0);
                chance_const += c_i[i] * di + c_a[i] * da;
            }
        }
    }
    // Distance epigraph variables only where a weight is positive.
    let mut ncols = nq + k_slots;
    let mut ta_col = vec![usize::MAX; n_samples];
    let mut ti_col = vec![usize::MAX; n_samples];
    for i in 0..n_samples {
        if w_a[i] > 0.0 || c_a[i] > 0.0 {
            ta_col[i] = ncols;
            ncols += 1;
        }
        if w_i[i] > 0.0 || c_i[i] > 0.0 {
            ti_col[i] = ncols;
            ncols += 1;
        }
    }
    let rate_row_needed = (0..n_samples).any(|i| w_a[i] > 0.0 || w_i[i] > 0.0);

    // LOS classes frozen for this P4 (DESIGN §6.2): a sample NLOS to a site stays in the
    // shadow (of one obstacle) that contains it, by the cone ‖L·p + λ·u + w‖ ≤ λ with its own
    // λ ∈ [1, λ_max]; a sample LOS to a site stays out of every shadow of that site that it
    // could reach within the trust region, by the supporting half-plane at the shadow's point
    // nearest to it. The previous iterate satisfies both, so P4 stays feasible there.
    let reach_los = 1.05 * trust_m + 1e-3;
    let mut cone_of: Vec<(usize, usize, usize)> = Vec::new(); // (sample, site, shadow)
    let mut lambda_col: Vec<usize> = Vec::new();
    let mut los_planes: Vec<(usize, Vec2, f64)> = Vec::new(); // (sample, n, h): n·p ≥ h
    if promise.is_los_aware() {
        for (i, smp) in samples.iter().enumerate() {
            if !sample_var(smp) {
                continue;
            }
            for site in 0..2 {
                let clear = if site == 0 {
                    classes[i].ap
                } else {
                    classes[i].irs
                };
                let shadows = &problem.shadows[site];
                if clear {
                    continue;
                }
                if let Some(j) = shadows.iter().position(|sh| sh.lambda_for(smp.p).is_some()) {
                    cone_of.push((i, site, j));
                    lambda_col.push(ncols);
                    ncols += 1;
                }
                // NLOS without a containing shadow (the two exact tests disagree on the
                // boundary): no constraint; the NLOS model is below the LOS one for d ≥ 1 m,
                // so the promise stays a lower bound.
            }
        }
        // LOS samples, per segment, site and reachable shadow. When every sample of the
        // segment is LOS to the site, one half-plane on the segment's two waypoints keeps the
        // whole segment (hence every sample) out of that shadow, by convexity: the supporting
        // half-plane at the sample nearest the shadow, used when the previous segment lies in
        // it (so the previous iterate stays feasible). Otherwise each LOS sample gets its own.
        let s_sub = promise.subsamples.max(1);
        let clear_of = |i: usize, site: usize| {
            if site == 0 {
                classes[i].ap
            } else {
                classes[i].irs
            }
        };
        for k in 0..k_slots {
            let (i0, i1) = (k * s_sub, ((k + 1) * s_sub).min(n_samples - 1));
            for site in 0..2 {
                let all_clear = (i0..=i1).all(|i| clear_of(i, site));
                for sh in &problem.shadows[site] {
                    let mut planes: Vec<(usize, Vec2, f64)> = Vec::new();
                    for i in i0..=i1 {
                        let p = samples[i].p;
                        if !clear_of(i, site) || !sample_var(&samples[i]) {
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
                    if all_clear && promise.blend.is_none() {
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
                                if sample_var(&samples[i]) {
                                    los_planes.push((i, n, h));
                                }
                            }
                            continue;
                        }
                    }
                    los_planes.extend(planes);
                }
            }
        }
    }

    // Objective: ½xᵀPx with P = (2c1/Δt)·LᵀL per coordinate (upper triangle), c.
    let a2 = 2.0 * e.c1 / dt;
    let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    let mut c = vec![0.0; ncols];
    for k in 1..k_slots {
        for d in 0..2 {
            pi.push(xi(k) + d);
            pj.push(xi(k) + d);
            pv.push(2.0 * a2);
            if k + 1 < k_slots {
                pi.push(xi(k) + d);
                pj.push(xi(k + 1) + d);
                pv.push(-a2);
            }
        }
    }
    if nin >= 1 {
        let (q0, qk) = (prev[0], prev[k_slots]);
        c[xi(1)] -= a2 * q0.x;
        c[xi(1) + 1] -= a2 * q0.y;
        c[xi(k_slots - 1)] -= a2 * qk.x;
        c[xi(k_slots - 1) + 1] -= a2 * qk.y;
    }
    for k in 1..=k_slots {
        c[s_col(k)] = e.c2;
    }
    // The acceleration term (plan::accel): β·‖Σ coef·q_k + const‖² per velocity change,
    // i.e. ½xᵀ(2β·a·aᵀ)x + 2β·b·aᵀx per coordinate, with a the coefficients on the variable
    // waypoints and b the constant with the fixed ones folded in.
    if let Some(ac) = &problem.acceleration {
        for jump in ac.jumps(k_slots, dt) {
            for d in 0..2 {
                let mut b = jump.constant[d];
                let mut a: Vec<(usize, f64)> = Vec::new();
                for &(k, coef) in &jump.coefs {
                    if is_var(k) {
                        a.push((xi(k) + d, coef));
                    } else {
                        b += coef * prev[k][d];
                    }
                }
                for &(r, ar) in &a {
                    c[r] += 2.0 * ac.beta * b * ar;
                    for &(col, ac_) in &a {
                        if r <= col {
                            pi.push(r);
                            pj.push(col);
                            pv.push(2.0 * ac.beta * ar * ac_);
                        }
                    }
                }
            }
        }
    }
    let p_mat = CscMatrix::new_from_triplets(ncols, ncols, pi, pj, pv);

    let mut bld = Builder {
        ri: Vec::new(),
        ci: Vec::new(),
        v: Vec::new(),
        b: Vec::new(),
    };
    // ---- non-negative rows ----
    for k in 1..=k_slots {
        bld.row(&[(s_col(k), 1.0)], d_max);
    }
    if rate_row_needed {
        let scale = 1.0 / problem.radio.bandwidth_hz;
        let mut ent = Vec::new();
        for i in 0..n_samples {
            if ta_col[i] != usize::MAX {
                ent.push((ta_col[i], w_a[i] * scale));
            }
            if ti_col[i] != usize::MAX {
                ent.push((ti_col[i], w_i[i] * scale));
            }
        }
        bld.row(&ent, rate_const * scale);
    }
    if chance.is_some() {
        let scale = 1.0 / problem.radio.bandwidth_hz;
        let mut ent = Vec::new();
        for i in 0..n_samples {
            if ta_col[i] != usize::MAX {
                ent.push((ta_col[i], c_a[i] * scale));
            }
            if ti_col[i] != usize::MAX {
                ent.push((ti_col[i], c_i[i] * scale));
            }
        }
        bld.row(&ent, chance_const * scale);
    }
    let reach = 1.05 * trust_m + 1e-3;
    // Half-plane g·q ≥ h (unit g) on variable waypoint k: −g·q_k ≤ −h.
    let half_plane = |bld: &mut Builder, k: usize, g: Vec2, h: f64| {
        if is_var(k) {
            bld.row(&[(xi(k), -g.x), (xi(k) + 1, -g.y)], -h);
        }
    };
    for o in &problem.planning_obstacles {
        match mode {
            ObstacleMode::Segments => {
                for k in 1..=k_slots {
                    let (p0, p1) = (prev[k - 1], prev[k]);
                    let (t, f) = o.segment_min_quad_form(p0, p1);
                    if reach_bound(f, ds, o.semi_axes) > reach {
                        continue;
                    }
                    let Some((gu, h)) = obstacle_half_plane(o, p0 + t * (p1 - p0), ds) else {
                        continue;
                    };
                    half_plane(&mut bld, k - 1, gu, h);
                    half_plane(&mut bld, k, gu, h);
                }
            }
            ObstacleMode::Waypoints => {
                for k in 1..k_slots {
                    let p = prev[k];
                    let f = o.quad_form(p);
                    if reach_bound(f, ds, o.semi_axes) > reach {
                        continue;
                    }
                    if let Some((gu, h)) = obstacle_half_plane(o, p, ds) {
                        half_plane(&mut bld, k, gu, h);
                    }
                }
            }
        }
    }
    let r = problem.robot.radius_m;
    let (w, d) = (problem.room_m[0], problem.room_m[1]);
    for k in 1..k_slots {
        let p = prev[k];
        if p.x - r <= reach {
            bld.row(&[(xi(k), -1.0)], -r);
        }
        if w - r - p.x <= reach {
            bld.row(&[(xi(k), 1.0)], w - r);
        }
        if p.y - r <= reach {
            bld.row(&[(xi(k) + 1, -1.0)], -r);
        }
        if d - r - p.y <= reach {
            bld.row(&[(xi(k) + 1, 1.0)], d - r);
        }
    }
    // LOS half-planes n·p ≥ h on the samples: −n·(Σ c·q) ≤ −h + n·(fixed part).
    for &(i, n, h) in &los_planes {
        let mut ent = Vec::new();
        let mut b = -h;
        for dd in 0..2 {
            let (e, fixed) = sample_affine(&samples[i], dd);
            for (col, v) in e {
                ent.push((col, n[dd] * v));
            }
            b += n[dd] * fixed;
        }
        bld.row(&ent, b);
    }
    // λ bounds of the NLOS cones: λ_min ≤ λ ≤ λ_max.
    for (&(_, site, j), &col) in cone_of.iter().zip(&lambda_col) {
        let sh = &problem.shadows[site][j];
        bld.row(&[(col, -1.0)], -sh.lambda_min());
        let lm = sh.lambda_max();
        if lm.is_finite() {
            bld.row(&[(col, 1.0)], lm);
        }
    }
    let n_nonneg = bld.b.len();
    let mut cones: Vec<SupportedConeT<f64>> = vec![SupportedConeT::NonnegativeConeT(n_nonneg)];
    // ---- second-order cones ----
    // s_k ≥ ‖q_k − q_{k−1}‖: the slack is (s_k, Δx, Δy) = b − A x.
    for k in 1..=k_slots {
        bld.row(&[(s_col(k), -1.0)], 0.0);
        for dd in 0..2 {
            let mut ent = Vec::new();
            let mut b = 0.0;
            if is_var(k) {
                ent.push((xi(k) + dd, -1.0));
            } else {
                b += prev[k][dd];
            }
            if is_var(k - 1) {
                ent.push((xi(k - 1) + dd, 1.0));
            } else {
                b -= prev[k - 1][dd];
            }
            bld.row(&ent, b);
        }
        cones.push(SupportedConeT::SecondOrderConeT(3));
    }
    // Trust region ‖q_k − q_{j−1,k}‖ ≤ T.
    for k in 1..k_slots {
        bld.row(&[], trust_m);
        bld.row(&[(xi(k), -1.0)], -prev[k].x);
        bld.row(&[(xi(k) + 1, -1.0)], -prev[k].y);
        cones.push(SupportedConeT::SecondOrderConeT(3));
    }
    // Distance epigraphs t ≥ ‖(p_i − q_site, z_site − z_r)‖ of each sample p_i.
    for (i, smp) in samples.iter().enumerate() {
        for (col, site) in [(ta_col[i], ap), (ti_col[i], irs)] {
            if col == usize::MAX {
                continue;
            }
            bld.row(&[(col, -1.0)], 0.0);
            for dd in 0..2 {
                let (ent, fixed) = sample_affine(smp, dd);
                bld.row(&ent, -site.position_m[dd] + fixed);
            }
            bld.row(&[], site.height_m - zr);
            cones.push(SupportedConeT::SecondOrderConeT(4));
        }
    }
    // NLOS cones ‖L·p + λ·u + w‖ ≤ λ − ε (ε keeps the sample strictly inside the shadow).
    for (&(i, site, j), &col) in cone_of.iter().zip(&lambda_col) {
        let sh = &problem.shadows[site][j];
        bld.row(&[(col, -1.0)], -SHADOW_MARGIN_CONE);
        for r in 0..2 {
            let mut ent = Vec::new();
            let mut b = sh.w()[r];
            for dd in 0..2 {
                let (e, fixed) = sample_affine(&samples[i], dd);
                for (c2, v) in e {
                    ent.push((c2, sh.l()[(r, dd)] * v));
                }
                b += sh.l()[(r, dd)] * fixed;
            }
            ent.push((col, -sh.u()[r]));
            bld.row(&ent, b);
        }
        cones.push(SupportedConeT::SecondOrderConeT(3));
    }
    let nrows = bld.b.len();
    let a_mat = CscMatrix::new_from_triplets(nrows, ncols, bld.ri, bld.ci, bld.v);

    let mut builder = DefaultSettingsBuilder::default();
    builder.verbose(false);
    // The LOS-aware P4 solves its KKT systems without iterative refinement: the interior
    // point method only needs good-enough directions, and its stopping test uses the exact
    // residuals, so the tolerances still hold (BENCHMARKS.md: about 30% less time per P4 on
    // the calibrated world, the same IPM iterations ±3, the plan's energy the same to 1e-8
    // relative). The paper's fitted promise keeps clarabel's defaults, so that its
    // documented numbers hold bit for bit.
    if promise.is_los_aware() {
        builder.iterative_refinement_enable(false);
    }
    if let Some(n) = max_iter {
        builder.max_iter(n);
    }
    // A setup clarabel refuses is reported like a numerical failure of the solve.
    let failed = || P4Solution {
        status: SolverStatus::NumericalError,
        waypoints: Vec::new(),
        solve_ms: t0.elapsed().as_secs_f64() * 1e3,
        size: (ncols, nrows),
    };
    let Ok(settings) = builder.build() else {
        return failed();
    };
    let Ok(mut solver) = DefaultSolver::new(&p_mat, &c, &a_mat, &bld.b, &cones, settings) else {
        return failed();
    };
    solver.solve();
    let status = solver.solution.status;
    let x = &solver.solution.x;
    let mut wp = prev.to_vec();
    for k in 1..k_slots {
        wp[k] = Vec2::new(x[xi(k)], x[xi(k) + 1]);
    }
    let ok = wp.iter().all(|p| p.x.is_finite() && p.y.is_finite());
    P4Solution {
        status,
        waypoints: if ok { wp } else { Vec::new() },
        solve_ms: t0.elapsed().as_secs_f64() * 1e3,
        size: (ncols, nrows),
    }
}

//! The infeasibility certificate: an upper bound on the promised average rate r̄* of *every*
//! path the planner could return (docs/planner.md, "What each status proves").
//!
//! **What is bounded.** Feasibility is decided by [`super::meets_rate_min`]: the promise
//! r̄* = Σ_i ω_i·r*(p_i) over the promise's samples p_i (at the fixed times t_i = i·Δt/S, on
//! the straight segments or on the blended reference), and with `--qos-confidence` also the
//! chance value; both must reach r_min, so a bound on r̄* below r_min proves that no path
//! meets r_min by either.
//!
//! **The reachable set.** Every sample is an affine form p_i = Σ_k c_k·q_k + c_v·v₀ with
//! Σ_k c_k = 1 ([`crate::trajectory::AffineInWaypoints`]), so
//! p_i − q_0 = Σ_j w_j·(q_{j+1} − q_j) + c_v·v₀ with w_j = Σ_{k>j} c_k, and every step is at
//! most D_max (Con_Dist): ‖p_i − s‖ ≤ ρ_s = D_max·Σ_j |w_j| + |c_v|·‖v₀‖, and likewise
//! ‖p_i − g‖ ≤ ρ_g with w′_j = Σ_{k≤j} c_k. On straight segments this is ρ_s = v_max·t_i and
//! ρ_g = v_max·(T − t_i). When every c_k ≥ 0 (and c_v = 0) p_i is a convex combination of
//! waypoints inside the room box, so it lies in the box too. Obstacles are ignored: they only
//! shrink the set, so the bound stays an upper bound.
//!
//! **The rate.** r*(d_i, d_a) = B·log2(1 + s·(a·d_i^−ν + b·(d_i^−ν·d_a^−μ)^½ + c·d_a^−μ)),
//! the model of the sample's LOS class (or the fitted one). Over a cell of the floor with
//! distance ranges [d⁻, d⁺] to each site, each term is at most its coefficient times the
//! largest (coefficient ≥ 0) or smallest (< 0) value of its power factors, which sit at an end
//! of the range. The class: a site is taken as seen unless one shadow of it
//! ([`crate::geometry::shadow`], a closed convex set) holds the whole cell, and the largest
//! over the class models left is the cell's bound (no ordering of the classes is assumed). The
//! sup over the reachable set is found by branch and bound on cells to a relative gap of
//! [`CERTIFICATE_REL_GAP`]; the value returned is the largest cell bound left, an upper bound.
//! The certificate is Σ_i ω_i·sup_i with the promise's own weights.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use super::promise::{RateModel, Sample};
use super::{Problem, Promise};
use crate::geometry::Vec2;
use crate::radio::LosState;
use crate::rate_model::SnrModel;

/// Relative gap of the branch and bound: each sample's sup is bounded within this fraction
/// of a value the rate envelope attains in its reachable set.
pub const CERTIFICATE_REL_GAP: f64 = 1e-3;

/// Cells examined per sample at most (the largest cell bound left is returned then: still a
/// bound, only looser).
const MAX_CELLS: usize = 20_000;

/// Slack on the distances and the room (m), above the post-solve checks' tolerances.
const SLACK_M: f64 = 1e-5;

/// An upper bound on the promised average of every path ([`rate_certificate`]).
#[derive(Debug, Clone)]
pub struct Certificate {
    /// The bound on r̄* (bit/s).
    pub bound_bps: f64,
    /// Per sample of the promise, the bound on its rate (bit/s).
    pub sample_bounds_bps: Vec<f64>,
    /// Wall-clock time to compute it (ms).
    pub ms: f64,
}

impl Certificate {
    /// True when the bound proves that no path meets `rate_min_bps`: the bound is below it by
    /// more than the tolerance an accepted plan is held to
    /// ([`CHECK_REL_TOL`](super::violations::CHECK_REL_TOL): a path within it of r_min counts
    /// as meeting r_min there), and is a number.
    pub fn proves_below(&self, rate_min_bps: f64) -> bool {
        self.bound_bps < rate_min_bps * (1.0 - super::violations::CHECK_REL_TOL)
    }
}

/// The part of the floor a sample can reach: the room box ∩ two discs.
#[derive(Debug, Clone, Copy)]
struct Reach {
    lo: Vec2,
    hi: Vec2,
    /// True when `lo`, `hi` are the room box (the sample is a convex combination of waypoints).
    boxed: bool,
    s: Vec2,
    rho_s: f64,
    g: Vec2,
    rho_g: f64,
}

impl Reach {
    /// The smallest axis-aligned box holding the set: the room box ∩ the discs' boxes.
    fn bounding_box(&self) -> (Vec2, Vec2) {
        let lo = Vec2::new(
            self.lo
                .x
                .max(self.s.x - self.rho_s)
                .max(self.g.x - self.rho_g),
            self.lo
                .y
                .max(self.s.y - self.rho_s)
                .max(self.g.y - self.rho_g),
        );
        let hi = Vec2::new(
            self.hi
                .x
                .min(self.s.x + self.rho_s)
                .min(self.g.x + self.rho_g),
            self.hi
                .y
                .min(self.s.y + self.rho_s)
                .min(self.g.y + self.rho_g),
        );
        (lo, hi)
    }

    fn contains(&self, q: Vec2) -> bool {
        q.x >= self.lo.x
            && q.y >= self.lo.y
            && q.x <= self.hi.x
            && q.y <= self.hi.y
            && (q - self.s).norm() <= self.rho_s
            && (q - self.g).norm() <= self.rho_g
    }

    /// A point of the set: on the start–goal segment, ρ_s/(ρ_s + ρ_g) of the way (in both
    /// discs when they meet; in the box when s and g are). `None` when the discs miss.
    fn anchor(&self) -> Option<Vec2> {
        let d = (self.g - self.s).norm();
        if !self.rho_s.is_finite() || !self.rho_g.is_finite() {
            return [self.s, self.g].into_iter().find(|&p| self.contains(p));
        }
        if self.rho_s + self.rho_g < d {
            return None;
        }
        let p = self.s + (self.g - self.s) * (self.rho_s / (self.rho_s + self.rho_g).max(1e-300));
        self.contains(p).then_some(p)
    }

    /// The point of the set nearest `c` on the segment from `c` to `anchor` (a point of the
    /// set; the set is convex), to 2⁻²⁴ of the segment (always a point of the set).
    fn pull(&self, c: Vec2, anchor: Vec2) -> Vec2 {
        if self.contains(c) {
            return c;
        }
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..24 {
            let mid = 0.5 * (lo + hi);
            if self.contains(c + (anchor - c) * mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        c + (anchor - c) * hi
    }

    /// False when the cell [a, b] surely misses the set.
    fn may_meet(&self, a: Vec2, b: Vec2) -> bool {
        rect_distance(self.s, a, b) <= self.rho_s && rect_distance(self.g, a, b) <= self.rho_g
    }
}

/// Distance from `p` to the rectangle [a, b] (0 inside).
fn rect_distance(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    let dx = (a.x - p.x).max(p.x - b.x).max(0.0);
    let dy = (a.y - p.y).max(p.y - b.y).max(0.0);
    dx.hypot(dy)
}

/// Distance from `p` to the farthest corner of [a, b].
fn rect_far(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    let dx = (p.x - a.x).abs().max((p.x - b.x).abs());
    let dy = (p.y - a.y).abs().max((p.y - b.y).abs());
    dx.hypot(dy)
}

/// The rate bounded: the promise's model of each LOS class (one fitted model for the paper's),
/// the sites (floor point, height above the antenna) and the shadows that decide the class.
struct Envelope<'a> {
    problem: &'a Problem,
    promise: &'a Promise,
    /// (class, model); the class is ignored for a fitted model.
    models: Vec<(LosState, &'a SnrModel)>,
    irs: (Vec2, f64),
    ap: (Vec2, f64),
}

impl Envelope<'_> {
    /// The promised rate at `q` (bit/s): a value the bounded function attains.
    fn at(&self, q: Vec2) -> f64 {
        self.promise.rate_bps(self.problem, q)
    }

    /// True when the cell [a, b] may see site `i` (0 the AP, 1 the IRS): no shadow of it holds
    /// the cell grown by [`SLACK_M`] (each shadow is convex, so holding the four corners is
    /// holding the cell, and every point of the cell is then inside the shadow, where the exact
    /// LOS test is blocked).
    fn may_see(&self, i: usize, a: Vec2, b: Vec2) -> bool {
        let (a, b) = (
            a - Vec2::new(SLACK_M, SLACK_M),
            b + Vec2::new(SLACK_M, SLACK_M),
        );
        let corners = [a, b, Vec2::new(a.x, b.y), Vec2::new(b.x, a.y)];
        !self.problem.shadows[i]
            .iter()
            .any(|sh| corners.iter().all(|&c| sh.contains(c)))
    }

    /// An upper bound of the promised rate over the cell [a, b] (bit/s; module docs); with
    /// `shadows` false every class is allowed (cheaper, and looser).
    fn bound(&self, a: Vec2, b: Vec2, shadows: bool) -> f64 {
        let d = |site: (Vec2, f64)| {
            (
                rect_distance(site.0, a, b).hypot(site.1),
                rect_far(site.0, a, b).hypot(site.1),
            )
        };
        let (i_lo, i_hi) = d(self.irs);
        let (a_lo, a_hi) = d(self.ap);
        let aware = shadows && self.promise.is_los_aware();
        let (ap_clear, irs_clear) = if aware {
            (self.may_see(0, a, b), self.may_see(1, a, b))
        } else {
            (true, true)
        };
        let mut best = f64::NEG_INFINITY;
        for &(class, m) in &self.models {
            if aware && (class.ap && !ap_clear || class.irs && !irs_clear) {
                continue;
            }
            // The power factors' ranges: d^−e is monotone in d, so its extremes are at the ends.
            let range = |lo: f64, hi: f64, e: f64| {
                let (x, y) = (lo.powf(-e), hi.powf(-e));
                (x.min(y), x.max(y))
            };
            let (gi_min, gi_max) = range(i_lo, i_hi, m.nu);
            let (ga_min, ga_max) = range(a_lo, a_hi, m.mu);
            // A zero coefficient is a zero term, even where the power factor is infinite (a
            // cell holding a site's floor point at its height): 0·∞ would be NaN.
            let term = |c: f64, min: f64, max: f64| {
                if c == 0.0 {
                    0.0
                } else if c > 0.0 {
                    c * max
                } else {
                    c * min
                }
            };
            let snr = m.snr_scale
                * (term(m.a, gi_min, gi_max)
                    + term(m.b, (gi_min * ga_min).sqrt(), (gi_max * ga_max).sqrt())
                    + term(m.c, ga_min, ga_max));
            let rate = crate::radio::rate_bps(m.bandwidth_hz, snr);
            // An undefined rate bounds nothing: count it as unbounded rather than drop it.
            best = best.max(if rate.is_nan() { f64::INFINITY } else { rate });
        }
        best
    }
}

/// A cell of the branch and bound, ordered by its bound.
struct Cell {
    ub: f64,
    a: Vec2,
    b: Vec2,
    /// True when `ub` took the shadows into account.
    refined: bool,
}

impl Cell {
    /// The two halves of the cell, split across its longer side.
    fn halves(&self) -> [(Vec2, Vec2); 2] {
        let c = (self.a + self.b) * 0.5;
        let size = self.b - self.a;
        if size.x >= size.y {
            [
                (self.a, Vec2::new(c.x, self.b.y)),
                (Vec2::new(c.x, self.a.y), self.b),
            ]
        } else {
            [
                (self.a, Vec2::new(self.b.x, c.y)),
                (Vec2::new(self.a.x, c.y), self.b),
            ]
        }
    }
}

impl PartialEq for Cell {
    fn eq(&self, o: &Self) -> bool {
        self.ub.total_cmp(&o.ub) == Ordering::Equal
    }
}
impl Eq for Cell {}
impl PartialOrd for Cell {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Cell {
    fn cmp(&self, o: &Self) -> Ordering {
        self.ub.total_cmp(&o.ub)
    }
}

/// An upper bound of the promised rate over `reach` (bit/s; −∞ for an empty set), within
/// [`CERTIFICATE_REL_GAP`] of a value attained in it, and that point. `global`: the room's
/// maximiser and its bound, returned when the set holds the maximiser.
fn sup_over(
    env: &Envelope,
    reach: &Reach,
    global: Option<(Vec2, f64)>,
    hint: Option<Vec2>,
) -> (f64, Option<Vec2>) {
    // The room's bound covers only points in the room box: a sample whose set is not boxed
    // (a start velocity term) may leave the room towards a site on a wall.
    if let Some((q, ub)) = global.filter(|_| reach.boxed) {
        if reach.contains(q) {
            return (ub, Some(q));
        }
    }
    let (a, b) = reach.bounding_box();
    let Some(anchor) = reach.anchor() else {
        return (f64::NEG_INFINITY, None);
    };
    if a.x > b.x || a.y > b.y {
        return (f64::NEG_INFINITY, None);
    }
    let (mut best_lb, mut best_q) = (env.at(anchor), anchor);
    if let Some(h) = hint {
        let q = reach.pull(h, anchor);
        let v = env.at(q);
        if v > best_lb {
            (best_lb, best_q) = (v, q);
        }
    }
    let gap = |lb: f64| {
        if lb.is_finite() {
            lb + CERTIFICATE_REL_GAP * lb.abs().max(1.0)
        } else {
            lb
        }
    };
    let mut heap = BinaryHeap::new();
    heap.push(Cell {
        ub: env.bound(a, b, false),
        a,
        b,
        refined: false,
    });
    let mut examined = 0;
    while let Some(mut cell) = heap.pop() {
        if cell.ub <= gap(best_lb) || examined >= MAX_CELLS {
            // The heap's top bounds every cell still in it; a dropped cell was at most
            // gap(best_lb) when dropped, and best_lb only grows.
            return (cell.ub.max(gap(best_lb)), Some(best_q));
        }
        if !cell.refined {
            // The shadows only matter for a cell that could still hold the sup.
            cell.ub = cell.ub.min(env.bound(cell.a, cell.b, true));
            cell.refined = true;
            heap.push(cell);
            continue;
        }
        examined += 1;
        let c = (cell.a + cell.b) * 0.5;
        let q = reach.pull(c, anchor);
        let v = env.at(q);
        if v > best_lb {
            (best_lb, best_q) = (v, q);
        }
        for (ha, hb) in cell.halves() {
            if !reach.may_meet(ha, hb) {
                continue;
            }
            let ub = env.bound(ha, hb, false).min(cell.ub);
            if ub > gap(best_lb) {
                heap.push(Cell {
                    ub,
                    a: ha,
                    b: hb,
                    refined: false,
                });
            }
        }
    }
    // Every cell was dropped: none can beat the best point by more than the gap.
    (gap(best_lb), Some(best_q))
}

/// The set sample `x` of a K-slot path from `ends` = (s, g) can reach (module docs): the
/// discs of radii ρ_s, ρ_g from its affine form, steps of at most `d_max`, start speed `v0`,
/// and the `room` box when the form is a convex combination of waypoints.
fn sample_reach(
    x: &Sample,
    k: usize,
    ends: (Vec2, Vec2),
    d_max: f64,
    v0: f64,
    room: (Vec2, Vec2),
) -> Reach {
    let w = x.weights();
    let total: f64 = w.iter().map(|&(_, c)| c).sum();
    let convex = w.iter().all(|&(_, c)| c >= 0.0) && (x.v0_coefficient == 0.0 || v0 == 0.0);
    let unbounded = (Vec2::new(-1e9, -1e9), Vec2::new(1e9, 1e9));
    let (lo, hi) = if convex { room } else { unbounded };
    let translation_invariant = (total - 1.0).abs() <= 1e-9;
    let radius = |after: bool| {
        let steps: f64 = (0..k)
            .map(|j| {
                let wj: f64 = w
                    .iter()
                    .filter(|&&(kk, _)| if after { kk > j } else { kk <= j })
                    .map(|&(_, c)| c)
                    .sum();
                wj.abs()
            })
            .sum();
        if translation_invariant {
            steps * d_max + x.v0_coefficient.abs() * v0 + SLACK_M
        } else {
            f64::INFINITY
        }
    };
    Reach {
        lo,
        hi,
        boxed: convex,
        s: ends.0,
        rho_s: radius(true),
        g: ends.1,
        rho_g: radius(false),
    }
}

/// The certificate of `problem` under `promise` (module docs): an upper bound on the promised
/// average r̄* of every path q_0 = start, q_K = goal, ‖q_k − q_{k−1}‖ ≤ D_max, waypoints the
/// robot radius inside the room, whatever the obstacles. 0 when no such path exists.
pub fn rate_certificate(problem: &Problem, promise: &Promise) -> Certificate {
    let t = std::time::Instant::now();
    let k = problem.mission.timeslots;
    let z = problem.robot.antenna_height_m;
    let clear = LosState {
        ap: true,
        irs: true,
    };
    let models: Vec<(LosState, &SnrModel)> = match &promise.model {
        RateModel::Fitted(m) => vec![(clear, m)],
        RateModel::Classes(c) => crate::radio::LosClass::ALL
            .iter()
            .map(|&cl| (cl.state(), c.get(cl)))
            .collect(),
    };
    let env = Envelope {
        problem,
        promise,
        models,
        irs: (problem.irs.site.position_m, problem.irs.site.height_m - z),
        ap: (
            problem.access_point.site.position_m,
            problem.access_point.site.height_m - z,
        ),
    };
    let (s, g) = (problem.robot.start_m, problem.robot.goal_m);
    let d_max = problem.d_max_m() * (1.0 + super::CHECK_REL_TOL) + 1e-9;
    let r = problem.robot.radius_m;
    let room = (
        Vec2::new(r - SLACK_M, r - SLACK_M),
        Vec2::new(
            problem.room_m[0] - r + SLACK_M,
            problem.room_m[1] - r + SLACK_M,
        ),
    );
    // The samples' affine forms do not depend on the waypoints: take them from any path.
    let dummy: Vec<Vec2> = (0..=k).map(|i| Vec2::new(i as f64, 0.0)).collect();
    let v0 = promise.blend.map_or(0.0, |b| b.v0.norm());
    let samples = promise.samples(&dummy);
    // The room's maximiser: the bound of every sample whose set holds it.
    let far = 2.0 * (problem.room_m[0] + problem.room_m[1]);
    let global = {
        let whole = Reach {
            lo: room.0,
            hi: room.1,
            boxed: true,
            s,
            rho_s: far,
            g,
            rho_g: far,
        };
        match sup_over(&env, &whole, None, None) {
            (ub, Some(q)) => Some((q, ub)),
            _ => None,
        }
    };
    let mut hint: Option<Vec2> = None;
    let sample_bounds_bps: Vec<f64> = samples
        .iter()
        .map(|x| {
            let reach = sample_reach(x, k, (s, g), d_max, v0, room);
            let (ub, at) = sup_over(&env, &reach, global, hint);
            hint = at.or(hint);
            ub
        })
        .collect();
    let bound_bps = if sample_bounds_bps.contains(&f64::NEG_INFINITY) {
        0.0
    } else {
        promise.average.average(&sample_bounds_bps)
    };
    Certificate {
        bound_bps,
        sample_bounds_bps,
        ms: super::ms(t),
    }
}

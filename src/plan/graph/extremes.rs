//! The two extreme walks of the time-expanded graph: ME, the least motion energy (exact, with
//! energy-bound pruning), and MR, the largest summed node rate; and ME with MR beside it on
//! the other core, as the multi-start planner finds them. Both are best walks of
//! [`TimeGraph`] ([`super::walks`]).

use super::{fingerprint, TimeGraph};
use crate::cancel::CancelToken;
use crate::geometry::Vec2;
use crate::plan::Problem;

/// MR's length penalty per metre (bit/s): rates are ~1e9 bit/s, so far below one bit/s per
/// metre, it breaks ties between equal-rate walks towards the shorter one.
const MR_TIE_BREAK: f64 = 1e-3;

impl TimeGraph {
    /// ME: the walk of least motion energy, eq. en_mot (each graph edge charged the energy of
    /// its n sub-slots, n·e(L/n)). Returns q_0..q_K.
    ///
    /// Exact, with pruning: a walk at node v after k of the K slots has motion energy at
    /// least LB_k(v) = c1/Δt·(‖v − q_s‖²/k + ‖q_d − v‖²/(K − k)) + c2·(‖v − q_s‖ + ‖q_d − v‖)
    /// (Jensen on each side of v). With U = φ(α‖q_d − q_s‖), φ(L) = c1L²/(KΔt) + c2L (the
    /// energy of a straight walk α times longer), the DP is first run on the nodes with
    /// LB_k(v) ≤ U; a walk it finds with energy ≤ U is optimal on the whole graph (every node of
    /// a walk cheaper than U passes the test). Otherwise α grows until no node is pruned.
    pub fn min_energy(&mut self, problem: &Problem) -> Option<Vec<Vec2>> {
        let walk = self.min_energy_walk(problem)?;
        let pts = self.waypoints(&walk);
        self.me_walk = Some(walk);
        Some(pts)
    }

    /// ME's walk ([`TimeGraph::min_energy`]), each pass building the neighbour lists of the
    /// nodes it relaxes. [`TimeGraph::min_energy_walk_built`] finds the same walk on a graph
    /// whose lists are all built: a node's list does not depend on when it was built.
    fn min_energy_walk(&mut self, problem: &Problem) -> Option<Vec<usize>> {
        let e = problem.robot.energy;
        let dt = problem.mission.slot_s;
        let (table, dsg, widest) = self.me_bounds(problem);
        let n = self.nodes.len();
        let steps = self.steps();
        me_passes(
            problem,
            self.step_slots.iter().sum(),
            dsg,
            widest,
            |u| match u {
                None => {
                    self.build_all_edges();
                    self.best_walk(|_, _| true, None, e.c1 / dt, e.c2)
                }
                Some(u) => {
                    self.ensure_rows(|v| (1..=steps).any(|j| table[j * n + v] <= u));
                    self.best_walk(|j, v| table[j * n + v] <= u, None, e.c1 / dt, e.c2)
                }
            },
        )
    }

    /// [`TimeGraph::min_energy_walk`] on a graph whose neighbour lists are all built.
    fn min_energy_walk_built(&self, problem: &Problem) -> Option<Vec<usize>> {
        let e = problem.robot.energy;
        let dt = problem.mission.slot_s;
        let (table, dsg, widest) = self.me_bounds(problem);
        let n = self.nodes.len();
        me_passes(problem, self.step_slots.iter().sum(), dsg, widest, |u| {
            let keep = |j: usize, v: usize| u.is_none_or(|u| table[j * n + v] <= u);
            self.best_walk(keep, None, e.c1 / dt, e.c2)
        })
    }

    /// What ME's pruned passes read: the motion-energy lower bounds per layer and node
    /// ([`TimeGraph::motion_lower_bounds`]), ‖q_d − q_s‖ and the largest ‖v − q_s‖ + ‖q_d − v‖.
    fn me_bounds(&self, problem: &Problem) -> (Vec<f64>, f64, f64) {
        let (qs, qg) = (self.nodes[self.start], self.nodes[self.goal]);
        let widest = self
            .nodes
            .iter()
            .map(|q| (q - qs).norm() + (qg - q).norm())
            .fold(0.0f64, f64::max);
        (self.motion_lower_bounds(problem), (qg - qs).norm(), widest)
    }

    /// ME ([`TimeGraph::min_energy`]) and, beside it on the other core, MR
    /// ([`TimeGraph::max_rate`]) for the node rates `node_rate` computes: the DPs gain little
    /// from a second core, and the planner needs MR whenever ME misses r_min. `judge` tells
    /// from ME's waypoints its verdict and whether MR is still needed; MR's DP stops at its
    /// next layer once it is not. Every neighbour list is built first (MR needs them all).
    /// Returns ME's waypoints, the verdict, and the node rates when MR was found (it is then
    /// cached: [`TimeGraph::max_rate`] on the same rates costs nothing). The same walks as
    /// [`TimeGraph::min_energy`] and [`TimeGraph::max_rate`] one after the other.
    pub fn min_energy_beside_max_rate<T: Send>(
        &mut self,
        problem: &Problem,
        judge: impl FnOnce(&[Vec2]) -> (T, bool) + Send,
        node_rate: impl FnOnce(&[Vec2]) -> Vec<f64> + Send,
    ) -> Option<(Vec<Vec2>, T, Option<Vec<f64>>)> {
        self.build_all_edges();
        let not_needed = CancelToken::new();
        let (me, mr) = {
            let this = &*self;
            rayon::join(
                || {
                    let Some(walk) = this.min_energy_walk_built(problem) else {
                        // No walk at all: MR finds none either.
                        not_needed.cancel();
                        return None;
                    };
                    let pts = this.waypoints(&walk);
                    let (verdict, mr_needed) = judge(&pts);
                    if !mr_needed {
                        not_needed.cancel();
                    }
                    Some((walk, pts, verdict))
                },
                || {
                    if not_needed.is_cancelled() {
                        return None;
                    }
                    let rates = node_rate(&this.nodes);
                    let walk = this
                        .best_walk_until(|_, _| true, Some(&rates), 0.0, MR_TIE_BREAK, &not_needed)
                        .map(|(w, _)| w);
                    walk.map(|w| (rates, w))
                },
            )
        };
        let (walk, pts, verdict) = me?;
        self.me_walk = Some(walk);
        let rates = mr.filter(|_| !not_needed.is_cancelled()).map(|(rates, w)| {
            self.mr_cache = Some((fingerprint(&rates), w));
            rates
        });
        Some((pts, verdict, rates))
    }

    /// ME without the energy-bound pruning: the plain layered DP over every node. The
    /// reference [`TimeGraph::min_energy`] is tested against (slower; same optimum).
    pub fn min_energy_exhaustive(&mut self, problem: &Problem) -> Option<Vec<Vec2>> {
        self.build_all_edges();
        let e = problem.robot.energy;
        let dt = problem.mission.slot_s;
        let (walk, _) = self.best_walk(|_, _| true, None, e.c1 / dt, e.c2)?;
        Some(self.waypoints(&walk))
    }

    /// MR: the walk of largest summed rate, `node_rate[v]` per slot spent reaching node v
    /// (the start's own rate is common to every walk). Returns q_0..q_K.
    pub fn max_rate(&mut self, node_rate: &[f64]) -> Option<Vec<Vec2>> {
        let walk = self.max_rate_walk(node_rate)?;
        Some(self.waypoints(&walk))
    }

    /// MR's walk of graph nodes.
    pub(super) fn max_rate_walk(&mut self, node_rate: &[f64]) -> Option<Vec<usize>> {
        let key = fingerprint(node_rate);
        if let Some((k, w)) = &self.mr_cache {
            if *k == key {
                return Some(w.clone());
            }
        }
        self.build_all_edges();
        let (walk, _) = self.best_walk(|_, _| true, Some(node_rate), 0.0, MR_TIE_BREAK)?;
        self.mr_cache = Some((key, walk.clone()));
        Some(walk)
    }
}

/// ME's passes ([`TimeGraph::min_energy`]): `pass(Some(U))` runs the DP on the nodes whose
/// lower bound is at most U, `pass(None)` on all; U = φ(α‖q_d − q_s‖) grows (α doubling from
/// 0.05) until a pass finds a walk of energy ≤ U or no node is pruned. `k_total` slots,
/// `dsg` = ‖q_d − q_s‖, `widest` the largest ‖v − q_s‖ + ‖q_d − v‖.
fn me_passes(
    problem: &Problem,
    k_total: usize,
    dsg: f64,
    widest: f64,
    mut pass: impl FnMut(Option<f64>) -> Option<(Vec<usize>, f64)>,
) -> Option<Vec<usize>> {
    let e = problem.robot.energy;
    let dt = problem.mission.slot_s;
    let phi = |l: f64| e.c1 * l * l / (k_total as f64 * dt) + e.c2 * l;
    let mut slack = 0.05;
    loop {
        let limit = dsg * (1.0 + slack);
        let all = limit >= widest;
        let u = phi(limit) * (1.0 + 1e-12) + 1e-9;
        match pass((!all).then_some(u)) {
            Some((walk, v)) if all || -v <= u => return Some(walk),
            _ if all => return None,
            _ => slack *= 2.0,
        }
    }
}

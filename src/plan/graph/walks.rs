//! The exact layered DPs over the time-expanded graph (the best walk for given edge and node
//! weights) and the Lagrangian walks between ME and MR ([`super::extremes`]).

use super::list_max::{candidate, max_candidate};
use super::{TimeGraph, NONE};
use crate::cancel::CancelToken;
use crate::geometry::Vec2;
use crate::plan::Problem;

/// Nodes per parallel task of a DP layer.
const CHUNK: usize = 256;

/// What one layer of the DP's forward pass reads: the previous layer's values by node and on
/// the padded grid, the layer's stencil costs, a = c1/(n_j·Δt) and b of the edge cost, the
/// layer's slots n_j and the node reward.
struct Layer<'a> {
    prev: &'a [f64],
    grid: &'a [f64],
    costs: &'a [f64],
    a: f64,
    b: f64,
    slots: f64,
    reward: Option<&'a [f64]>,
}

impl TimeGraph {
    /// Exact dynamic programming over the layers: maximises Σ_j [n_j·reward[v] − (a/n_j)·L²
    /// − b·L] over the graph steps j = 1..K' of a walk start → goal of exactly K' steps among
    /// the nodes v with `keep(j, v)` in layer j, where step j (spanning n_j slots) goes from u to v along an
    /// edge of length L. A node is only relaxed in layer j if it is within j steps of the
    /// start and K' − j steps of the goal (Euclidean, so the pruning is exact). Each layer is
    /// computed in parallel (rayon) node by node; every node's value is computed in the same
    /// order whatever the thread count, so the result is deterministic. Returns the walk
    /// (K'+1 nodes) and its value.
    ///
    /// The forward pass keeps each layer's values only (a max over a node's list needs no
    /// argmax, so it runs on four independent accumulators, and for nodes whose list is the
    /// whole stencil it is read off the grid, [`super::stencil`]); the walk is then recovered
    /// backwards, taking at each node the first neighbour in list order whose candidate equals
    /// the node's best. Max is exact in floating point, so this is the walk a
    /// first-strict-maximum argmax in the forward pass would keep, bit for bit.
    pub(super) fn best_walk(
        &self,
        keep: impl Fn(usize, usize) -> bool + Sync,
        reward: Option<&[f64]>,
        a: f64,
        b: f64,
    ) -> Option<(Vec<usize>, f64)> {
        self.best_walk_until(keep, reward, a, b, &CancelToken::never())
    }

    /// [`TimeGraph::best_walk`], finding no walk once `stop` (or the graph's own token) is
    /// raised: it is read before each layer.
    pub(super) fn best_walk_until(
        &self,
        keep: impl Fn(usize, usize) -> bool + Sync,
        reward: Option<&[f64]>,
        a: f64,
        b: f64,
        stop: &CancelToken,
    ) -> Option<(Vec<usize>, f64)> {
        use rayon::prelude::*;
        let n = self.nodes.len();
        let kg = self.steps();
        let (qs, qg) = (self.nodes[self.start], self.nodes[self.goal]);
        let reach = self.step_reach_m * (1.0 + 1e-9) + 1e-9;
        let ds: Vec<f64> = self.nodes.iter().map(|q| (q - qs).norm() / reach).collect();
        let dg: Vec<f64> = self.nodes.iter().map(|q| (q - qg).norm() / reach).collect();
        // vals[j][v]: the best value of a walk at v after j graph steps.
        let mut vals: Vec<Vec<f64>> = Vec::with_capacity(kg + 1);
        let mut first = vec![f64::NEG_INFINITY; n];
        first[self.start] = 0.0;
        vals.push(first);
        // The previous layer's grid values on the padded grid, for the nodes whose list is the
        // whole stencil ([`super::stencil`]).
        let st = &self.stencil_grid;
        let mut grid = st.empty_values();
        for j in 1..=kg {
            if self.cancelled() || stop.is_cancelled() {
                return None;
            }
            let (jf, rest) = (j as f64, (kg - j) as f64);
            let nj = self.step_slots[j - 1] as f64;
            let aj = a / nj;
            let prev = &vals[j - 1];
            st.scatter(&prev[..self.n_grid], &mut grid);
            let (grid, costs) = (&grid, st.costs(aj, b));
            let mut next = vec![f64::NEG_INFINITY; n];
            let admitted = |v: usize| ds[v] <= jf && dg[v] <= rest && keep(j, v);
            let layer = Layer {
                prev,
                grid,
                costs: &costs,
                a: aj,
                b,
                slots: nj,
                reward,
            };
            next.par_chunks_mut(CHUNK)
                .enumerate()
                .for_each(|(c, nx)| self.relax_chunk(&layer, &admitted, c * CHUNK, nx));
            vals.push(next);
        }
        let total = vals[kg][self.goal];
        if total == f64::NEG_INFINITY {
            return None;
        }
        let mut walk = vec![self.goal; kg + 1];
        let mut v = self.goal;
        for j in (1..=kg).rev() {
            let aj = a / self.step_slots[j - 1] as f64;
            let (adj, len) = self.full_list(v);
            let prev = &vals[j - 1];
            let best = max_candidate(prev, &adj, &len, aj, b);
            let u = adj
                .iter()
                .zip(&len)
                .find(|&(&u, &l)| candidate(prev, u, l, aj, b) == best)
                .map(|(&u, _)| u)?;
            v = u as usize;
            walk[j - 1] = v;
        }
        Some((walk, total))
    }

    /// One layer's values of the nodes `first..first + out.len()` (those `admitted`), into
    /// `out`: the max over each node's list ([`max_candidate`]), taken off the grid for runs of
    /// nodes whose list is the whole stencil ([`super::stencil`]), plus the node's reward.
    fn relax_chunk(
        &self,
        layer: &Layer,
        admitted: &(impl Fn(usize) -> bool + Sync),
        first: usize,
        out: &mut [f64],
    ) {
        let st = &self.stencil_grid;
        let (prev, a, b) = (layer.prev, layer.a, layer.b);
        // The max over node v's stored list: its whole list, or the tail of one holding the
        // whole stencil.
        let list_max = |v: usize| {
            let (lo, cnt) = self.rows[v];
            let (lo, hi) = (lo as usize, lo as usize + cnt as usize);
            max_candidate(prev, &self.adj[lo..hi], &self.len[lo..hi], a, b)
        };
        let n_out = out.len();
        let mut set = |o: usize, best: f64| {
            if best != f64::NEG_INFINITY {
                out[o] = best + layer.reward.map_or(0.0, |r| layer.slots * r[first + o]);
            }
        };
        let mut run_max = [0.0; CHUNK];
        let mut o = 0;
        while o < n_out {
            let v = first + o;
            let listed = self.rows[v].1 != NONE;
            debug_assert!(
                listed || !admitted(v),
                "neighbour list of an admitted node not built"
            );
            if !listed || !admitted(v) {
                o += 1;
                continue;
            }
            if self.grid_entries[v] == NONE {
                set(o, list_max(v));
                o += 1;
                continue;
            }
            // A run of admitted nodes with whole stencils at consecutive cells of a grid row:
            // their grid maxima off the grid at once, each tail (the start, the goal) off its
            // list.
            let cell0 = st.cell_of[v];
            let mut r = 1;
            while o + r < n_out
                && v + r < self.n_grid
                && st.cell_of[v + r] == cell0 + r as u32
                && self.grid_entries[v + r] != NONE
                && self.rows[v + r].1 != NONE
                && admitted(v + r)
            {
                r += 1;
            }
            st.max_run(layer.grid, cell0, layer.costs, &mut run_max[..r]);
            for (i, &grid_max) in run_max[..r].iter().enumerate() {
                // The stored list is the tail (the grid part is implied).
                let tail = list_max(v + i);
                set(o + i, if tail > grid_max { tail } else { grid_max });
            }
            o += r;
        }
    }

    /// Expands a walk of graph nodes into the K+1 waypoints q_0..q_K ([`super::refine`]).
    pub fn waypoints(&self, walk: &[usize]) -> Vec<Vec2> {
        let points: Vec<Vec2> = walk.iter().map(|&v| self.nodes[v]).collect();
        super::refine(&points, &self.step_slots)
    }

    /// Σ_j n_j·node_rate\[v_j\] of a walk of graph nodes (the start excluded): the quantity MR
    /// maximises.
    fn walk_rate(&self, walk: &[usize], node_rate: &[f64]) -> f64 {
        walk[1..]
            .iter()
            .zip(&self.step_slots)
            .map(|(&v, &n)| n as f64 * node_rate[v])
            .sum()
    }

    /// The Lagrangian DP (DESIGN §6, "Initial paths"): the walk minimising
    /// Σ energy − λ·Σ_j n_j·node_rate\[v_j\], the energy charged as in [`TimeGraph::min_energy`]
    /// (each edge n·e(L/n)) and the rate as in [`TimeGraph::max_rate`] (per slot spent
    /// reaching a node; the start's own rate is common to every walk). Exact (the plain
    /// layered DP over every node); λ = 0 is ME, λ → ∞ a max-rate walk (the least energy
    /// among them). `lambda` (≥ 0) is in J per bit/s·slot. Returns q_0..q_K.
    ///
    /// For λ₁ < λ₂ the optima satisfy (λ₂ − λ₁)(R₂ − R₁) ≥ 0 and E₂ − E₁ ≥ λ₁(R₂ − R₁) ≥ 0:
    /// energy and rate are non-decreasing in λ. The walks found, over all λ, are the vertices
    /// of the lower convex hull of the (Σ rate, energy) points of all graph walks (minimising
    /// E − λR is a supporting line of slope λ); a walk on the Pareto front but inside the hull
    /// is never found. Still, a hull walk that meets a rate target is feasible at far lower
    /// energy than MR, which buys the last bit/s at any price.
    pub fn lagrangian(
        &mut self,
        problem: &Problem,
        node_rate: &[f64],
        lambda: f64,
    ) -> Option<Vec<Vec2>> {
        let walk = self.lagrangian_walk(problem, node_rate, lambda)?;
        Some(self.waypoints(&walk))
    }

    /// [`TimeGraph::lagrangian`]'s walk of graph nodes.
    fn lagrangian_walk(
        &mut self,
        problem: &Problem,
        node_rate: &[f64],
        lambda: f64,
    ) -> Option<Vec<usize>> {
        self.lagrangian_walk_capped(problem, node_rate, lambda, None)
    }

    /// [`TimeGraph::lagrangian_walk`] on the nodes whose motion-energy lower bound
    /// ([`TimeGraph::motion_lower_bounds`]) in their layer is at most `cap` (J), when given:
    /// exact for every λ whose walk costs at most `cap` (each node of such a walk passes).
    fn lagrangian_walk_capped(
        &mut self,
        problem: &Problem,
        node_rate: &[f64],
        lambda: f64,
        cap: Option<(&[f64], f64)>,
    ) -> Option<Vec<usize>> {
        debug_assert!(lambda >= 0.0 && lambda.is_finite(), "λ = {lambda}");
        self.build_all_edges();
        let e = problem.robot.energy;
        let dt = problem.mission.slot_s;
        // best_walk maximises Σ [n·reward − (a/n)L² − bL]: with reward λ·rate, a = c1/Δt and
        // b = c2 that is −(Σ energy − λ·Σ rate) up to the constant c3·K·Δt. λ = 0 passes no
        // reward at all, so the walk is ME's bit for bit.
        let reward: Option<Vec<f64>> =
            (lambda != 0.0).then(|| node_rate.iter().map(|r| lambda * r).collect());
        let n = self.nodes.len();
        let keep = |j: usize, v: usize| cap.is_none_or(|(lb, u)| lb[j * n + v] <= u);
        let (walk, _) = self.best_walk(keep, reward.as_deref(), e.c1 / dt, e.c2)?;
        Some(walk)
    }

    /// The motion energy of a walk (J): Σ over graph steps of n_j·e(L/n_j) without c3, the
    /// quantity [`TimeGraph::motion_lower_bounds`] bounds.
    fn walk_motion_energy(&self, problem: &Problem, walk: &[usize]) -> f64 {
        let e = problem.robot.energy;
        let dt = problem.mission.slot_s;
        walk.windows(2)
            .zip(&self.step_slots)
            .map(|(w, &nj)| {
                let l = (self.nodes[w[1]] - self.nodes[w[0]]).norm();
                e.c1 / (nj as f64 * dt) * l * l + e.c2 * l
            })
            .sum()
    }

    /// Per layer j = 0..K' and node v (index j·n + v), a lower bound of the motion energy
    /// of any walk through v at layer j: c1/Δt·(a²/k + b²/(K−k)) + c2·(a + b) with a, b the
    /// distances to the start and the goal and k the slots elapsed (Jensen on each side).
    pub(super) fn motion_lower_bounds(&self, problem: &Problem) -> Vec<f64> {
        let e = problem.robot.energy;
        let dt = problem.mission.slot_s;
        let k_total: usize = self.step_slots.iter().sum();
        let (qs, qg) = (self.nodes[self.start], self.nodes[self.goal]);
        let side = |d: f64, n: f64| {
            if n > 0.0 {
                d * d / n
            } else if d > 1e-12 {
                f64::INFINITY
            } else {
                0.0
            }
        };
        let mut out = Vec::with_capacity((self.steps() + 1) * self.nodes.len());
        let mut k = 0usize;
        for j in 0..=self.steps() {
            if j > 0 {
                k += self.step_slots[j - 1];
            }
            let rest = (k_total - k) as f64;
            for q in &self.nodes {
                let (a, b) = ((q - qs).norm(), (qg - q).norm());
                out.push(e.c1 / dt * (side(a, k as f64) + side(b, rest)) + e.c2 * (a + b));
            }
        }
        out
    }

    /// The Lagrangian initial path: the walk of [`TimeGraph::lagrangian`] for the smallest λ
    /// whose walk is `feasible` (e.g. "meets r_min by the promise"), and that λ.
    ///
    /// λ = 0 (ME, the walk [`TimeGraph::min_energy`] found if it ran) first; if ME is not
    /// feasible, λ starts at the slope λ₀ = (E_MR − E_ME)/(R_MR − R_ME) of the chord from ME to
    /// MR and is doubled until the walk is feasible (the bracket is [0, λ₀] when λ₀ already
    /// is), then bisected at most `max_bisections` times between the last infeasible and the
    /// first feasible λ, stopping once the bracket is within 2% of λ. MR's walk is cached per
    /// node-rate vector, so [`TimeGraph::max_rate`] after this costs nothing. `None` when no walk
    /// exists, or when λ reaches a max-rate walk (Σ rate ≥ MR's, or after 64 doublings)
    /// without a feasible walk. The bisection assumes feasibility is monotone in λ, as it is
    /// for "Σ rate ≥ target" (rate is non-decreasing in λ); otherwise it still returns a
    /// feasible walk, with a λ that is locally, not globally, smallest.
    pub fn lagrangian_start(
        &mut self,
        problem: &Problem,
        node_rate: &[f64],
        feasible: impl Fn(&[Vec2]) -> bool,
        max_bisections: usize,
    ) -> Option<(Vec<Vec2>, f64)> {
        const MAX_DOUBLINGS: usize = 64;
        // Every Lagrangian walk costs at most MR's motion energy (E_λ − λR_λ ≤ E_MR − λR_MR
        // and R_λ ≤ R_MR, up to MR's 1e-3 bit/s/m tie-break), so the DPs below run on the nodes
        // whose energy bound admits that cost: exact, and far fewer nodes.
        let mr = self.max_rate_walk(node_rate)?;
        let r_max = self.walk_rate(&mr, node_rate);
        let lb = self.motion_lower_bounds(problem);
        let cap_j = self.walk_motion_energy(problem, &mr) * (1.0 + 1e-9) + 1e-6;
        let cap = Some((lb.as_slice(), cap_j));
        // ME: the walk min_energy found, when it ran on this graph (λ = 0 otherwise).
        let me = match self.me_walk.clone() {
            Some(w) => w,
            None => self.lagrangian_walk_capped(problem, node_rate, 0.0, cap)?,
        };
        let me_pts = self.waypoints(&me);
        if feasible(&me_pts) {
            return Some((me_pts, 0.0));
        }
        let (e_me, r_me) = (
            self.walk_motion_energy(problem, &me),
            self.walk_rate(&me, node_rate),
        );
        let e_mr = self.walk_motion_energy(problem, &mr);
        // The first λ: the slope of the chord from ME to MR in the (Σ rate, energy) plane,
        // the multiplier at which both cost the same; the walk there is a vertex of the lower
        // hull between them. Then bracket: down to 0 if it is feasible, else doubling up.
        let lambda0 = if r_max > r_me && e_mr > e_me {
            (e_mr - e_me) / (r_max - r_me)
        } else if r_me > 0.0 {
            e_me / r_me
        } else if r_max > 0.0 {
            e_me.max(1e-9) / r_max
        } else {
            // No rate anywhere: every λ gives ME.
            return None;
        };
        let (mut lo, mut hi) = (0.0, lambda0);
        let mut best = None;
        for _ in 0..MAX_DOUBLINGS {
            let walk = self.lagrangian_walk_capped(problem, node_rate, hi, cap)?;
            let pts = self.waypoints(&walk);
            if feasible(&pts) {
                best = Some((pts, self.walk_motion_energy(problem, &walk)));
                break;
            }
            if walk == mr || self.walk_rate(&walk, node_rate) >= r_max {
                return None;
            }
            lo = hi;
            hi *= 2.0;
        }
        let (mut best, mut best_e) = best?;
        for _ in 0..max_bisections {
            let mid = 0.5 * (lo + hi);
            // A bracket within 2% of λ changes the walk little: stop.
            if !(mid > lo && mid < hi) || hi - lo <= 0.02 * hi {
                break;
            }
            // Below hi the Lagrangian walk spends at most the feasible walk's motion energy
            // (the energy of the minimiser of E − λR does not increase as λ falls), so the
            // DP keeps only the nodes whose lower bound admits it: exact, and fewer nodes.
            let cap_mid = Some((lb.as_slice(), (best_e * (1.0 + 1e-9) + 1e-6).min(cap_j)));
            let walk = self.lagrangian_walk_capped(problem, node_rate, mid, cap_mid)?;
            let pts = self.waypoints(&walk);
            if feasible(&pts) {
                hi = mid;
                best = pts;
                best_e = self.walk_motion_energy(problem, &walk);
            } else {
                lo = mid;
            }
        }
        Some((best, hi))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// The layered DP as it was written before the value-only forward pass: an argmax per
    /// node that keeps the first strict maximum in list order, parents per layer.
    fn argmax_walk(
        g: &TimeGraph,
        keep: impl Fn(usize, usize) -> bool,
        reward: Option<&[f64]>,
        a: f64,
        b: f64,
    ) -> Option<(Vec<usize>, f64)> {
        let n = g.nodes.len();
        let kg = g.steps();
        let mut val = vec![f64::NEG_INFINITY; n];
        val[g.start] = 0.0;
        let mut parent: Vec<Vec<u32>> = Vec::new();
        for j in 1..=kg {
            let nj = g.step_slots[j - 1] as f64;
            let aj = a / nj;
            let mut next = vec![f64::NEG_INFINITY; n];
            let mut par = vec![NONE; n];
            for v in 0..n {
                if !keep(j, v) {
                    continue;
                }
                if g.rows[v].1 == NONE {
                    continue;
                }
                let (adj, len) = g.full_list(v);
                let mut best = f64::NEG_INFINITY;
                let mut arg = NONE;
                for (&u, &l) in adj.iter().zip(&len) {
                    let l = f64::from(l);
                    let cand = val[u as usize] - (aj * l + b) * l;
                    if cand > best {
                        best = cand;
                        arg = u;
                    }
                }
                if arg != NONE {
                    next[v] = best + reward.map_or(0.0, |r| nj * r[v]);
                    par[v] = arg;
                }
            }
            val = next;
            parent.push(par);
        }
        let total = val[g.goal];
        if total == f64::NEG_INFINITY {
            return None;
        }
        let mut walk = vec![g.goal; kg + 1];
        let mut v = g.goal;
        for j in (1..=kg).rev() {
            v = parent[j - 1][v] as usize;
            walk[j - 1] = v;
        }
        Some((walk, total))
    }

    /// The value-only forward pass with the backward recovery gives the first-strict-argmax
    /// walk and value bit for bit, ties included: rewards drawn from {0, 1} and no edge costs
    /// make almost every candidate tie; real costs and rates, the general case. On the paper
    /// and factory worlds, with every list built and every node admitted, and with a third of
    /// the lists unbuilt and an admission that drops nodes layer by layer (as ME's pruning
    /// does), which breaks the grid's runs at other places in every layer.
    #[test]
    fn the_recovered_walk_is_the_first_strict_argmax_walk() {
        for world in ["paper", "factory"] {
            for partial in [false, true] {
                recovered_walk_case(world, partial);
            }
        }
    }

    fn recovered_walk_case(world: &str, partial: bool) {
        let file = format!("{}/worlds/{world}.toml", env!("CARGO_MANIFEST_DIR"));
        let world = crate::world::World::from_file(&file).expect("the shipped world loads");
        let problem = Problem::from_world(&world);
        let mut g = TimeGraph::build(&problem).expect("graph");
        let n_grid = g.n_grid;
        if partial {
            g.ensure_rows(|v| v % 3 != 0 || v >= n_grid);
        } else {
            g.build_all_edges();
        }
        let built: Vec<bool> = g.rows.iter().map(|r| r.1 != NONE).collect();
        let keep = |j: usize, v: usize| {
            built[v] && (!partial || v >= n_grid || !(j * 31 + v).is_multiple_of(7))
        };
        let e = problem.robot.energy;
        let dt = problem.mission.slot_s;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for case in 0..12 {
            let ties = case % 2 == 0;
            let reward: Vec<f64> = (0..g.nodes.len())
                .map(|_| {
                    if ties {
                        f64::from(rng.random_range(0..2u8))
                    } else {
                        rng.random_range(0.0..3.0e9) * 1e-7
                    }
                })
                .collect();
            let (a, b) = if ties { (0.0, 0.0) } else { (e.c1 / dt, e.c2) };
            let r = (case % 3 != 2).then_some(reward.as_slice());
            let want = argmax_walk(&g, keep, r, a, b);
            let got = g.best_walk(keep, r, a, b);
            match (want, got) {
                (Some((w1, v1)), Some((w2, v2))) => {
                    assert_eq!(w1, w2, "case {case}: walks differ");
                    assert_eq!(v1.to_bits(), v2.to_bits(), "case {case}: values differ");
                }
                (w, g2) => panic!("case {case}: {:?} vs {:?}", w.is_some(), g2.is_some()),
            }
        }
    }
}

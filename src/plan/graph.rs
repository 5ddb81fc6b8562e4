//! The time-expanded graph of the initial solutions (paper §IV, "as done in MAPP").
//!
//! Positions: the centres of the cells of a grid of spacing `planner.graph_resolution_m` that
//! lie outside every inflated ellipse and at least the robot radius inside the walls, plus the
//! start and the goal. Edges: positions at most D_max' apart whose straight segment is clear of
//! every inflated ellipse (exactly: [`EllipticCylinder::segment_min_quad_form`]); staying in
//! place is an edge. The graph is the same in every timeslot, so each node's neighbour list is
//! built once and the K+1 layers are never materialised: the layered DAG is solved exactly by
//! dynamic programming over the layers, pruned to the nodes that can be reached from the start
//! in k steps and can still reach the goal in the remaining steps (hop distances by BFS).
//!
//! **Time coarsening.** When D_max is small against the grid (long horizons: K = 300 with the
//! paper's deadline gives D_max = 0.3 m on a 0.5 m grid, and the graph would have no edges),
//! one graph step spans `m` slots, m the smallest integer with m·D_max ≥ 2√2·resolution.
//! The K slots are split into K' = ⌊K/m⌋ graph steps (the first K mod m of them span m + 1
//! slots), and every graph edge is cut into equal sub-segments, one per slot, so each slot
//! still moves at most D_max along a clear segment. ME then charges each edge the exact energy
//! of its n sub-slots, n·e(L/n); MR counts the rate of a graph node once per slot spent
//! reaching it (the rate along the sub-segments is not evaluated). With m = 1 (the paper's
//! K = 30 world) the graph is exactly the paper's.

use crate::geometry::Vec2;
use crate::world::World;

/// A node index that means "none".
const NONE: u32 = u32::MAX;

/// The graph: positions and, per position, its clear neighbours (CSR).
#[derive(Debug, Clone)]
pub struct TimeGraph {
    /// Node positions (m). The start is node `start`, the goal node `goal`.
    pub nodes: Vec<Vec2>,
    /// Index of the start node.
    pub start: usize,
    /// Index of the goal node.
    pub goal: usize,
    /// CSR offsets into `adj`: the neighbours of node i are `adj[offs[i]..offs[i+1]]`.
    offs: Vec<u32>,
    /// Neighbour indices, each node itself included (waiting).
    adj: Vec<u32>,
    /// Edge lengths (m), parallel to `adj`.
    len: Vec<f32>,
    /// Slots per graph step (1 unless coarsened), one entry per graph step.
    pub step_slots: Vec<usize>,
    /// D_max of one graph step (m).
    pub step_reach_m: f64,
}

/// Why no graph could be built.
#[derive(Debug, Clone, PartialEq)]
pub enum GraphError {
    /// The start or the goal is inside an inflated ellipse or outside the room.
    EndNotFree(&'static str),
    /// The goal cannot be reached from the start in K slots on the graph.
    Unreachable,
}

impl std::fmt::Display for GraphError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GraphError::EndNotFree(w) => write!(
                f,
                "the {w} is inside an inflated obstacle (Con_Ob) or outside the room"
            ),
            GraphError::Unreachable => write!(
                f,
                "the goal cannot be reached from the start within K slots on the time-expanded graph"
            ),
        }
    }
}

/// True when the segment p0→p1 stays outside every inflated ellipse (f ≥ d_s all along).
pub fn segment_clear(world: &World, p0: Vec2, p1: Vec2) -> bool {
    world
        .obstacles
        .iter()
        .all(|o| o.segment_min_quad_form(p0, p1).1 >= world.planner.safety)
}

/// Lower bound of the Euclidean distance from `q` to every inflated ellipse (m): ‖q − q_c‖
/// minus the largest inflated semi-axis, over the obstacles.
fn clearance_lower_bound(world: &World, q: Vec2) -> f64 {
    let s = world.planner.safety.sqrt();
    world
        .obstacles
        .iter()
        .map(|o| (q - o.center).norm() - s * o.semi_axes[0].max(o.semi_axes[1]))
        .fold(f64::INFINITY, f64::min)
}

impl TimeGraph {
    /// Builds the graph of `world` (see the module docs).
    pub fn build(world: &World) -> Result<TimeGraph, GraphError> {
        let k_slots = world.mission.timeslots;
        let d_max = world.d_max_m();
        let h = world.planner.graph_resolution_m;
        let r = world.robot.radius_m;
        let (w, d) = (world.room_m[0], world.room_m[1]);
        let inside = |q: Vec2| q.x >= r && q.y >= r && q.x <= w - r && q.y <= d - r;
        let start = world.robot.start_m;
        let goal = world.robot.goal_m;
        if !(inside(start) && world.is_free(start)) {
            return Err(GraphError::EndNotFree("start"));
        }
        if !(inside(goal) && world.is_free(goal)) {
            return Err(GraphError::EndNotFree("goal"));
        }

        // Time coarsening (module docs).
        let want = 2.0 * std::f64::consts::SQRT_2 * h;
        let mut m = if d_max >= want {
            1
        } else {
            (want / d_max).ceil() as usize
        };
        m = m.clamp(1, k_slots.max(1));
        let k_graph = (k_slots / m).max(1);
        let extra = k_slots - k_graph * m;
        let step_slots: Vec<usize> = (0..k_graph).map(|j| m + usize::from(j < extra)).collect();
        let reach = m as f64 * d_max;

        // Grid nodes.
        let nx = (w / h).floor().max(0.0) as usize;
        let ny = (d / h).floor().max(0.0) as usize;
        let mut cell: Vec<u32> = vec![NONE; nx * ny];
        let mut nodes: Vec<Vec2> = Vec::new();
        for iy in 0..ny {
            for ix in 0..nx {
                let q = Vec2::new((ix as f64 + 0.5) * h, (iy as f64 + 0.5) * h);
                if inside(q) && world.is_free(q) {
                    cell[iy * nx + ix] = nodes.len() as u32;
                    nodes.push(q);
                }
            }
        }
        let n_grid = nodes.len();
        let start_id = nodes.len();
        nodes.push(start);
        let goal_id = nodes.len();
        nodes.push(goal);
        let near_obstacle: Vec<bool> = nodes
            .iter()
            .map(|&q| clearance_lower_bound(world, q) < reach + 1e-9)
            .collect();

        // The stencil of grid offsets within reach.
        let rr = (reach / h).floor() as i64;
        let mut stencil: Vec<(i64, i64, f64)> = Vec::new();
        for dy in -rr..=rr {
            for dx in -rr..=rr {
                let l = h * ((dx * dx + dy * dy) as f64).sqrt();
                if l <= reach + 1e-12 {
                    stencil.push((dx, dy, l));
                }
            }
        }

        let ends = [start_id, goal_id];
        let mut offs: Vec<u32> = Vec::with_capacity(nodes.len() + 1);
        let mut adj: Vec<u32> = Vec::with_capacity(nodes.len() * stencil.len());
        let mut len: Vec<f32> = Vec::with_capacity(nodes.len() * stencil.len());
        offs.push(0);
        let push_edge = |adj: &mut Vec<u32>, len: &mut Vec<f32>, i: usize, j: usize| {
            let (p, q) = (nodes[i], nodes[j]);
            let l = (q - p).norm();
            if l > reach + 1e-12 {
                return;
            }
            if i != j && (near_obstacle[i] || near_obstacle[j]) && !segment_clear(world, p, q) {
                return;
            }
            adj.push(j as u32);
            len.push(l as f32);
        };
        for i in 0..nodes.len() {
            if i < n_grid {
                let ix = ((nodes[i].x / h) - 0.5).round() as i64;
                let iy = ((nodes[i].y / h) - 0.5).round() as i64;
                for &(dx, dy, _) in &stencil {
                    let (jx, jy) = (ix + dx, iy + dy);
                    if jx < 0 || jy < 0 || jx >= nx as i64 || jy >= ny as i64 {
                        continue;
                    }
                    let j = cell[jy as usize * nx + jx as usize];
                    if j != NONE {
                        push_edge(&mut adj, &mut len, i, j as usize);
                    }
                }
                for &e in &ends {
                    push_edge(&mut adj, &mut len, i, e);
                }
            } else {
                for j in 0..nodes.len() {
                    push_edge(&mut adj, &mut len, i, j);
                }
            }
            offs.push(adj.len() as u32);
        }

        let g = TimeGraph {
            nodes,
            start: start_id,
            goal: goal_id,
            offs,
            adj,
            len,
            step_slots,
            step_reach_m: reach,
        };
        let hg = g.hops_from(goal_id);
        if hg[start_id] as usize > k_graph {
            return Err(GraphError::Unreachable);
        }
        Ok(g)
    }

    /// Number of graph steps K' (= K unless coarsened).
    pub fn steps(&self) -> usize {
        self.step_slots.len()
    }

    /// Number of neighbour entries (edges, waiting included) stored.
    pub fn edge_count(&self) -> usize {
        self.adj.len()
    }

    /// Neighbours of node `i` with the edge lengths.
    fn neighbours(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let (a, b) = (self.offs[i] as usize, self.offs[i + 1] as usize);
        self.adj[a..b]
            .iter()
            .zip(&self.len[a..b])
            .map(|(&j, &l)| (j as usize, l as f64))
    }

    /// Hop distances from `src` (BFS; the graph is undirected). u32::MAX where unreachable.
    fn hops_from(&self, src: usize) -> Vec<u32> {
        let mut dist = vec![u32::MAX; self.nodes.len()];
        let mut queue = std::collections::VecDeque::new();
        dist[src] = 0;
        queue.push_back(src);
        while let Some(u) = queue.pop_front() {
            let du = dist[u];
            for (v, _) in self.neighbours(u) {
                if dist[v] == u32::MAX {
                    dist[v] = du + 1;
                    queue.push_back(v);
                }
            }
        }
        dist
    }

    /// Exact dynamic programming over the layers: maximises Σ_j gain(j, u, v, L) over the
    /// graph steps j = 1..K' of a walk start → goal of exactly K' steps, where the step j goes
    /// from u to v along an edge of length L. Returns the node sequence (K'+1 nodes).
    fn best_walk(&self, gain: impl Fn(usize, usize, usize, f64) -> f64) -> Option<Vec<usize>> {
        let n = self.nodes.len();
        let kg = self.steps();
        let hs = self.hops_from(self.start);
        let hg = self.hops_from(self.goal);
        let mut val = vec![f64::NEG_INFINITY; n];
        val[self.start] = 0.0;
        // parent[j][v]: the predecessor of v at layer j (layers 1..=K').
        let mut parent: Vec<Vec<u32>> = Vec::with_capacity(kg);
        let active: Vec<u32> = (0..n as u32).collect();
        for j in 1..=kg {
            let mut next = vec![f64::NEG_INFINITY; n];
            let mut par = vec![NONE; n];
            for &v in &active {
                let v = v as usize;
                if hs[v] as usize > j || hg[v] as usize > kg - j {
                    continue;
                }
                let mut best = f64::NEG_INFINITY;
                let mut arg = NONE;
                for (u, l) in self.neighbours(v) {
                    let vu = val[u];
                    if vu == f64::NEG_INFINITY {
                        continue;
                    }
                    let c = vu + gain(j, u, v, l);
                    if c > best {
                        best = c;
                        arg = u as u32;
                    }
                }
                next[v] = best;
                par[v] = arg;
            }
            val = next;
            parent.push(par);
        }
        if val[self.goal] == f64::NEG_INFINITY {
            return None;
        }
        let mut walk = vec![self.goal; kg + 1];
        let mut v = self.goal;
        for j in (1..=kg).rev() {
            let u = parent[j - 1][v];
            if u == NONE {
                return None;
            }
            v = u as usize;
            walk[j - 1] = v;
        }
        Some(walk)
    }

    /// Expands a walk of graph nodes into the K+1 waypoints q_0..q_K (equal sub-segments per
    /// graph step; one per slot).
    pub fn waypoints(&self, walk: &[usize]) -> Vec<Vec2> {
        let mut out = Vec::with_capacity(self.step_slots.iter().sum::<usize>() + 1);
        out.push(self.nodes[walk[0]]);
        for (j, &n) in self.step_slots.iter().enumerate() {
            let (p, q) = (self.nodes[walk[j]], self.nodes[walk[j + 1]]);
            for s in 1..=n {
                if s == n {
                    out.push(q);
                } else {
                    out.push(p + (q - p) * (s as f64 / n as f64));
                }
            }
        }
        out
    }

    /// ME: the walk of least motion energy, eq. en_mot (each graph edge charged the energy of
    /// its n sub-slots, n·e(L/n)). Returns q_0..q_K.
    pub fn min_energy(&self, world: &World) -> Option<Vec<Vec2>> {
        let e = world.robot.energy;
        let dt = world.mission.slot_s;
        let walk = self.best_walk(|j, _, _, l| {
            let n = self.step_slots[j - 1] as f64;
            -(e.c1 * l * l / (n * dt) + e.c2 * l)
        })?;
        Some(self.waypoints(&walk))
    }

    /// MR: the walk of largest summed rate, `node_rate[v]` per slot spent reaching node v
    /// (the start's own rate is common to every walk). Returns q_0..q_K.
    pub fn max_rate(&self, node_rate: &[f64]) -> Option<Vec<Vec2>> {
        // Rates are ~1e9; a tiny energy tie-breaker (per metre, far below one bit/s) keeps
        // the walk from wandering when rates tie.
        let walk =
            self.best_walk(|j, _, v, l| self.step_slots[j - 1] as f64 * node_rate[v] - 1e-3 * l)?;
        Some(self.waypoints(&walk))
    }
}

//! The time-expanded graph of the initial solutions (paper §IV, "as done in MAPP").
//!
//! Positions: the centres of the cells of a grid of spacing `planner.graph_resolution_m` that
//! lie outside every inflated ellipse and at least the robot radius inside the walls, plus the
//! start and the goal. Edges: positions at most D_max' apart whose straight segment is clear of
//! every inflated ellipse (exactly: [`crate::geometry::EllipticCylinder::segment_min_quad_form`]); staying in
//! place is an edge. The graph is the same in every timeslot, so each node's neighbour list is
//! built once, on demand (ME needs only the nodes its energy bound admits), and the K+1 layers
//! are never materialised: the layered DAG is solved exactly by
//! dynamic programming over the layers, pruned to the nodes that can be reached from the start
//! in k steps and can still reach the goal in the remaining steps (Euclidean, so exact).
//!
//! **Time coarsening.** When D_max is small against the grid (long horizons: K = 300 with the
//! paper's deadline gives D_max = 0.3 m on a 0.5 m grid, and the graph would have no edges),
//! one graph step spans `m` slots, m the smallest integer with m·D_max ≥ 2√2·resolution (or
//! more when the DPs' layers would exceed their memory cap: [`crate::world::capacity`], the
//! rule the validator checks worlds by).
//! The K slots are shared out over K' = ⌊K/m⌋ graph steps as evenly as possible: step j spans
//! n_j ∈ {⌊K/K'⌋, ⌈K/K'⌉} slots (the first K mod K' steps the longer ones), Σ n_j = K, and
//! n_j ≥ m since K'·m ≤ K. Every graph edge (length ≤ m·D_max) is cut into n_j equal
//! sub-segments, one per slot, so each slot still moves at most D_max along a clear segment
//! and a walk expands to exactly K+1 waypoints ([`refine`]). (A step of n_j > m slots could reach farther
//! than m·D_max; the graph keeps the reach of m slots for all steps.) ME then charges each edge the exact energy
//! of its n sub-slots, n·e(L/n); MR counts the rate of a graph node once per slot spent
//! reaching it (the rate along the sub-segments is not evaluated). With m = 1 (the paper's
//! K = 30 world) the graph is exactly the paper's.
//!
//! **Between ME and MR** ([`TimeGraph::lagrangian`], DESIGN §6): the same DP minimising
//! Σ energy − λ·Σ rate traces, as λ grows from 0 (ME) to ∞ (a max-rate walk), the lower convex
//! hull of the (energy, rate) points of the graph's walks; [`TimeGraph::lagrangian_start`]
//! bisects λ for the cheapest hull walk that is feasible, which meets a rate target at far
//! lower energy than MR.

use super::Problem;
use crate::geometry::Vec2;

mod extremes;
mod list_max;
mod stencil;
mod walks;

/// One chunk of the parallel build: per node, the cumulative count of entries and its whole
/// stencil's grid entries (`NONE` when not whole, [`TimeGraph::edges_of`]); the (neighbour,
/// length) entries.
type ChunkEdges = (Vec<(u32, u32)>, Vec<(u32, f32)>);

pub use crate::world::capacity::MAX_EDGE_ENTRIES;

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
    /// Per node, (offset, count) of the stored part of its neighbour list in `adj`/`len`:
    /// the whole list, or only its tail (the start, the goal) where the list holds the whole
    /// stencil and its grid part is implied (`grid_entries`, [`TimeGraph::grid_part`]);
    /// count = `NONE` until the list is built (lists are built on demand: ME needs only the
    /// nodes it can use).
    rows: Vec<(u32, u32)>,
    /// Stored neighbour indices (a node itself is in its own list: waiting).
    adj: Vec<u32>,
    /// Edge lengths (m), parallel to `adj`.
    len: Vec<f32>,
    /// What building a list needs: the grid map cell → node (or `NONE`), its size, the
    /// number of grid nodes, the stencil of offsets within reach, per-node obstacle masks,
    /// the obstacles and d_s.
    cell: Vec<u32>,
    nx: usize,
    ny: usize,
    n_grid: usize,
    stencil: Vec<(i64, i64, f64)>,
    near: Vec<u64>,
    obstacles: Vec<crate::geometry::EllipticCylinder>,
    safety: f64,
    /// The stencil laid out on the grid, and per node the number of grid entries of its list
    /// when they are the whole stencil (else `NONE`, also until the list is built): the DPs
    /// take those nodes' max off the grid ([`stencil`]).
    stencil_grid: stencil::StencilGrid,
    grid_entries: Vec<u32>,
    /// Slots per graph step (1 unless coarsened), one entry per graph step.
    pub step_slots: Vec<usize>,
    /// D_max of one graph step (m).
    pub step_reach_m: f64,
    /// Grid spacing used (m): `planner.graph_resolution_m`, or coarser when the neighbour
    /// lists would exceed [`MAX_EDGE_ENTRIES`].
    pub resolution_m: f64,
    /// ME's walk, kept by [`TimeGraph::min_energy`] for the Lagrangian search.
    me_walk: Option<Vec<usize>>,
    /// MR's walk and a fingerprint of the node rates it was computed for.
    mr_cache: Option<(u64, Vec<usize>)>,
    /// Raised to stop the DPs at their next layer (they then find no walk).
    cancel: crate::cancel::CancelToken,
}

/// A fingerprint of a node-rate vector (FNV-1a over the bits): MR is cached per vector.
fn fingerprint(rates: &[f64]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for r in rates {
        h ^= r.to_bits();
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h ^ rates.len() as u64
}

/// Why no graph could be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GraphError {
    /// The start or the goal is inside an inflated ellipse or outside the room.
    #[error("the {0} is inside an inflated obstacle (Con_Ob) or outside the room")]
    EndNotFree(&'static str),
}

/// True when the segment p0→p1 stays outside every inflated ellipse (f ≥ d_s all along).
pub fn segment_clear(problem: &Problem, p0: Vec2, p1: Vec2) -> bool {
    problem
        .planning_obstacles
        .iter()
        .all(|o| o.segment_min_quad_form(p0, p1).1 >= problem.planner.safety)
}

/// The graph steps and their reach for K = `k_slots` slots of at most `d_max` (m) on a grid
/// of spacing `h` in a room `room` = (w, d): [`crate::world::capacity::graph_size`], the rule
/// the validator checks worlds by. Returns (slots per step, reach (m), the grid spacing used
/// (m)).
fn graph_steps(k_slots: usize, d_max: f64, h: f64, room: (f64, f64)) -> (Vec<usize>, f64, f64) {
    let g = crate::world::capacity::graph_size(k_slots, d_max, h, room);
    (g.step_slots, g.reach_m, g.resolution_m)
}

/// Refines a coarse walk, `points` p_0..p_K' (one per graph step), into the K + 1 waypoints of
/// its `step_slots` (n_j slots for step j, Σ n_j = K): step j's segment cut into n_j equal
/// sub-segments, one per slot, the nodes themselves kept exactly. Each slot of a step of length
/// L moves L/n_j; on the graph L ≤ m·D_max and n_j ≥ m, so at most D_max, along the step's own
/// (clear) segment.
pub fn refine(points: &[Vec2], step_slots: &[usize]) -> Vec<Vec2> {
    debug_assert_eq!(
        points.len(),
        step_slots.len() + 1,
        "one point per graph step and the start"
    );
    let mut out = Vec::with_capacity(step_slots.iter().sum::<usize>() + 1);
    out.push(points[0]);
    for (j, &n) in step_slots.iter().enumerate() {
        let (p, q) = (points[j], points[j + 1]);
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

impl TimeGraph {
    /// Builds the graph of `world` (see the module docs).
    pub fn build(problem: &Problem) -> Result<TimeGraph, GraphError> {
        let k_slots = problem.mission.timeslots;
        let d_max = problem.d_max_m();
        let h = problem.planner.graph_resolution_m;
        let r = problem.robot.radius_m;
        let (w, d) = (problem.room_m[0], problem.room_m[1]);
        let inside = |q: Vec2| q.x >= r && q.y >= r && q.x <= w - r && q.y <= d - r;
        let start = problem.robot.start_m;
        let goal = problem.robot.goal_m;
        if !(inside(start) && problem.is_free(start)) {
            return Err(GraphError::EndNotFree("start"));
        }
        if !(inside(goal) && problem.is_free(goal)) {
            return Err(GraphError::EndNotFree("goal"));
        }

        let (step_slots, reach, h) = graph_steps(k_slots, d_max, h, (w, d));

        // Grid nodes.
        let nx = (w / h).floor().max(0.0) as usize;
        let ny = (d / h).floor().max(0.0) as usize;
        let mut cell: Vec<u32> = vec![NONE; nx * ny];
        let mut nodes: Vec<Vec2> = Vec::new();
        let mut cell_xy: Vec<(usize, usize)> = Vec::new();
        for iy in 0..ny {
            for ix in 0..nx {
                let q = Vec2::new((ix as f64 + 0.5) * h, (iy as f64 + 0.5) * h);
                if inside(q) && problem.is_free(q) {
                    cell[iy * nx + ix] = nodes.len() as u32;
                    nodes.push(q);
                    cell_xy.push((ix, iy));
                }
            }
        }
        let n_grid = nodes.len();
        let start_id = nodes.len();
        nodes.push(start);
        let goal_id = nodes.len();
        nodes.push(goal);
        // Per node, the obstacles a segment of length ≤ reach from it could touch (a bit
        // mask; with more than 64 obstacles every node checks them all).
        let sq = problem.planner.safety.sqrt();
        let many = problem.planning_obstacles.len() > 64;
        let near: Vec<u64> = nodes
            .iter()
            .map(|&q| {
                if many {
                    return u64::MAX;
                }
                let mut mask = 0u64;
                for (i, o) in problem.planning_obstacles.iter().enumerate() {
                    let r_out = sq * o.semi_axes[0].max(o.semi_axes[1]);
                    if (q - o.center).norm() - r_out < reach + 1e-9 {
                        mask |= 1 << i;
                    }
                }
                mask
            })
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

        let n = nodes.len();
        let stencil_grid = stencil::StencilGrid::new(nx, ny, cell_xy.into_iter(), &stencil);
        Ok(TimeGraph {
            nodes,
            start: start_id,
            goal: goal_id,
            rows: vec![(0, NONE); n],
            adj: Vec::new(),
            len: Vec::new(),
            step_slots,
            step_reach_m: reach,
            resolution_m: h,
            me_walk: None,
            mr_cache: None,
            cancel: crate::cancel::CancelToken::never(),
            cell,
            nx,
            ny,
            n_grid,
            stencil,
            near,
            obstacles: problem.planning_obstacles.clone(),
            safety: problem.planner.safety,
            stencil_grid,
            grid_entries: vec![NONE; n],
        })
    }

    /// True when the segment p→q is clear of the obstacles in `mask`.
    fn clear(&self, p: Vec2, q: Vec2, mask: u64) -> bool {
        let many = self.obstacles.len() > 64;
        self.obstacles.iter().enumerate().all(|(i, o)| {
            (!many && mask & (1 << i) == 0) || o.segment_min_quad_form(p, q).1 >= self.safety
        })
    }

    /// Node i's neighbour list (itself included), in a fixed order: for a grid node, the
    /// stencil cells that are nodes and are clear, in the stencil's order, then the start and
    /// the goal when in reach and clear. Returns the list's number of grid entries when they
    /// are the whole stencil over the grid (every stencil cell that is a node is listed), else
    /// `NONE`. For such a node (the DPs read its max off the grid,
    /// [`stencil::StencilGrid::max_run`]) only the rest of the list, its tail, is appended to
    /// `out`: the grid part is implied by the stencil ([`TimeGraph::grid_part`]). Otherwise
    /// the whole list is.
    fn edges_of(&self, i: usize, out: &mut Vec<(u32, f32)>) -> u32 {
        let p = self.nodes[i];
        let reach = self.step_reach_m;
        let mask = self.near[i];
        // The entry for the edge to j, if it is listed: in reach and clear. `known`: its length
        // when it comes from the stencil (grid to grid).
        let entry = |j: usize, known: Option<f64>| {
            let q = self.nodes[j];
            let l = known.unwrap_or_else(|| (q - p).norm());
            let listed = l <= reach + 1e-12 && (i == j || mask == 0 || self.clear(p, q, mask));
            listed.then_some((j as u32, l as f32))
        };
        if i < self.n_grid {
            let first = out.len();
            let (mut cells, mut listed) = (0u32, 0u32);
            if mask == 0 {
                // No obstacle within reach, and every stencil offset is within it: every
                // stencil cell that is a node is listed, so the grid part is implied.
                cells = self.grid_part(i).count() as u32;
                listed = cells;
            } else {
                for (j, l) in self.stencil_cells(i) {
                    cells += 1;
                    if let Some(e) = entry(j as usize, Some(l)) {
                        out.push(e);
                        listed += 1;
                    }
                }
                if listed == cells {
                    out.truncate(first);
                }
            }
            out.extend(
                [self.start, self.goal]
                    .into_iter()
                    .filter_map(|e| entry(e, None)),
            );
            if listed == cells {
                listed
            } else {
                NONE
            }
        } else {
            out.extend((0..self.nodes.len()).filter_map(|j| entry(j, None)));
            NONE
        }
    }

    /// The stencil cells of grid node `i` that are nodes, in the stencil's order, with the
    /// stencil's edge lengths (m).
    fn stencil_cells(&self, i: usize) -> impl Iterator<Item = (u32, f64)> + '_ {
        let p = self.nodes[i];
        let h = self.resolution_m;
        let ix = ((p.x / h) - 0.5).round() as i64;
        let iy = ((p.y / h) - 0.5).round() as i64;
        self.stencil.iter().filter_map(move |&(dx, dy, l)| {
            let (jx, jy) = (ix + dx, iy + dy);
            if jx < 0 || jy < 0 || jx >= self.nx as i64 || jy >= self.ny as i64 {
                return None;
            }
            let j = self.cell[jy as usize * self.nx + jx as usize];
            (j != NONE).then_some((j, l))
        })
    }

    /// The grid part of the neighbour list of a node whose list holds the whole stencil
    /// (`grid_entries[i] != NONE`), which is not stored: the entries [`TimeGraph::edges_of`]
    /// lists there, (node, length as f32) in the stencil's order.
    pub(super) fn grid_part(&self, i: usize) -> impl Iterator<Item = (u32, f32)> + '_ {
        self.stencil_cells(i).map(|(j, l)| (j, l as f32))
    }

    /// Node `v`'s whole neighbour list (its built rows, with the grid part of a node whose
    /// list holds the whole stencil): nodes and lengths, in list order.
    pub(super) fn full_list(&self, v: usize) -> (Vec<u32>, Vec<f32>) {
        let (lo, cnt) = self.rows[v];
        debug_assert!(cnt != NONE, "neighbour list of node {v} not built");
        let (lo, hi) = (lo as usize, lo as usize + cnt as usize);
        let grid: Vec<(u32, f32)> = if self.grid_entries[v] != NONE {
            self.grid_part(v).collect()
        } else {
            Vec::new()
        };
        let adj = grid
            .iter()
            .map(|e| e.0)
            .chain(self.adj[lo..hi].iter().copied());
        let len = grid
            .iter()
            .map(|e| e.1)
            .chain(self.len[lo..hi].iter().copied());
        (adj.collect(), len.collect())
    }

    /// Builds the neighbour lists of the nodes with `want(v)` that are not built yet, in
    /// parallel by chunks, appended in node order (deterministic).
    fn ensure_rows(&mut self, want: impl Fn(usize) -> bool + Sync) {
        use rayon::prelude::*;
        let missing: Vec<usize> = (0..self.nodes.len())
            .filter(|&v| self.rows[v].1 == NONE && want(v))
            .collect();
        if missing.is_empty() {
            return;
        }
        let this = &*self;
        let chunks: Vec<ChunkEdges> = missing
            .par_chunks(512)
            .map(|ids| {
                let mut counts = Vec::with_capacity(ids.len());
                // Most lists store only their tail (`edges_of`): a few entries each.
                let mut out = Vec::with_capacity(ids.len() * 4);
                for &i in ids {
                    let whole = this.edges_of(i, &mut out);
                    counts.push((out.len() as u32, whole));
                }
                (counts, out)
            })
            .collect();
        // Appended after one reservation (half a million entries at K = 30 on the paper
        // world: pushed one at a time into growing vectors, the copy took 4.8 ms, 3.2 so).
        let total: usize = chunks.iter().map(|(_, out)| out.len()).sum();
        self.adj.reserve(total);
        self.len.reserve(total);
        let mut k = 0;
        for (counts, out) in chunks {
            let base = self.adj.len() as u32;
            let mut prev = 0u32;
            for (c, whole) in counts {
                let v = missing[k];
                self.rows[v] = (base + prev, c - prev);
                self.grid_entries[v] = whole;
                prev = c;
                k += 1;
            }
            self.adj.extend(out.iter().map(|&(j, _)| j));
            self.len.extend(out.iter().map(|&(_, l)| l));
        }
    }

    /// Builds every node's neighbour list (MR and the exhaustive ME need them all).
    pub fn build_all_edges(&mut self) {
        self.ensure_rows(|_| true);
    }

    /// Stops the DPs at their next layer once `cancel` is raised: they then find no walk.
    pub fn set_cancel(&mut self, cancel: crate::cancel::CancelToken) {
        self.cancel = cancel;
    }

    /// True once the token of [`TimeGraph::set_cancel`] was raised.
    pub fn cancelled(&self) -> bool {
        self.cancel.is_cancelled()
    }

    /// Number of graph steps K' (= K unless coarsened).
    pub fn steps(&self) -> usize {
        self.step_slots.len()
    }

    /// Number of neighbour entries (edges, waiting included) in the lists built so far, their
    /// implied grid parts included: what [`MAX_EDGE_ENTRIES`] bounds.
    pub fn edge_count(&self) -> usize {
        let implied: usize = (0..self.nodes.len())
            .filter(|&v| self.rows[v].1 != NONE && self.grid_entries[v] != NONE)
            .map(|v| self.grid_entries[v] as usize)
            .sum();
        implied + self.adj.len()
    }

    /// Number of neighbour entries stored ([`TimeGraph::edge_count`] without the implied grid
    /// parts).
    pub fn stored_edge_count(&self) -> usize {
        self.adj.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Node i's whole neighbour list as the graph defines it, written out plainly: for a grid
    /// node every stencil cell that is a node, in the stencil's order, in reach and clear, then
    /// the start and the goal; for the start and the goal every node in reach and clear.
    fn plain_list(g: &TimeGraph, i: usize) -> Vec<(u32, f32)> {
        let p = g.nodes[i];
        let listed = |j: usize, l: f64| {
            l <= g.step_reach_m + 1e-12 && (i == j || g.clear(p, g.nodes[j], g.near[i]))
        };
        let mut out = Vec::new();
        if i < g.n_grid {
            for (j, l) in g.stencil_cells(i) {
                if listed(j as usize, l) {
                    out.push((j, l as f32));
                }
            }
            for e in [g.start, g.goal] {
                let l = (g.nodes[e] - p).norm();
                if listed(e, l) {
                    out.push((e as u32, l as f32));
                }
            }
        } else {
            for j in 0..g.nodes.len() {
                let l = (g.nodes[j] - p).norm();
                if listed(j, l) {
                    out.push((j as u32, l as f32));
                }
            }
        }
        out
    }

    /// Every node's list, its grid part implied where it holds the whole stencil and stored
    /// otherwise, is the plain list, entry for entry; the implied ones are most of them (what
    /// they save), and nodes near an obstacle are among them too.
    #[test]
    fn the_lists_with_implied_grid_parts_are_the_plain_lists() {
        for world in ["paper", "factory", "shadow"] {
            let file = format!("{}/worlds/{world}.toml", env!("CARGO_MANIFEST_DIR"));
            let w = crate::world::World::from_file(&file).expect("world");
            let problem = Problem::from_world(&w);
            let mut g = TimeGraph::build(&problem).expect("graph");
            // ME's lazy passes build some lists first, then the rest are built: lists built in
            // several calls.
            g.min_energy(&problem).expect("ME");
            let lazy = g.rows.iter().filter(|r| r.1 != NONE).count();
            assert!(lazy < g.nodes.len(), "{world}: ME built every list");
            g.build_all_edges();
            let (mut implied, mut implied_near) = (0, 0);
            for v in 0..g.nodes.len() {
                let (adj, len) = g.full_list(v);
                let got: Vec<(u32, f32)> = adj.into_iter().zip(len).collect();
                assert_eq!(got, plain_list(&g, v), "{world}: node {v}");
                if g.grid_entries[v] != NONE {
                    implied += 1;
                    implied_near += usize::from(g.near[v] != 0);
                }
            }
            assert!(implied * 2 > g.n_grid, "{world}: {implied} of {}", g.n_grid);
            assert!(
                implied_near > 0,
                "{world}: no node near an obstacle holds the whole stencil"
            );
            let stored = g.stored_edge_count();
            assert!(
                stored * 4 < implied * g.stencil.len(),
                "{world}: {stored} entries stored for {implied} implied lists"
            );
            let whole: usize = (0..g.nodes.len()).map(|v| g.full_list(v).0.len()).sum();
            assert_eq!(g.edge_count(), whole, "{world}: the entries counted");
        }
    }
}

//! What the planner's time-expanded graph allocates, decided before anything is allocated: the
//! one rule `plan::graph` builds its graph by, and that the validator checks a world against.
//!
//! The graph's memory has three parts (docs/planner.md, "Long horizons"):
//! - the positions: one grid cell map (4 bytes a cell) and, per free cell, its position, its
//!   neighbour-list header and an obstacle mask (40 bytes);
//! - the neighbour lists: about cells·π(reach/h + 1)² entries of 8 bytes, capped at
//!   [`MAX_EDGE_ENTRIES`] by coarsening the grid. An upper bound: a list that holds a node's
//!   whole stencil stores only its tail (the start and the goal), its grid part being implied
//!   by the stencil (`plan::graph`, since issue 21 session 12; on the shipped worlds most
//!   lists), so the graph stores fewer. The bound, not what is stored, decides the coarsening,
//!   which so stays what it was;
//! - the dynamic programmes' layers: (K' + 1) values per position for the DP and as many for
//!   its energy lower bounds (8 bytes each), capped at [`MAX_DP_BYTES`] by coarsening in time.
//!
//! Coarsening in time: one graph step spans m slots, m = max(m_reach, m_layers) with m_reach
//! the least integer with m·D_max ≥ 2√2·h (a step can reach a diagonal neighbour's neighbour:
//! a graph with fewer steps, or m = 1, when D_max already does) and m_layers the least with
//! ⌊K/m⌋ + 1 layers inside [`MAX_DP_BYTES`]. The DP's work, K'·cells·π(m·D_max/h)², grows
//! linearly in m at a fixed grid (K' = ⌊K/m⌋ falls as 1/m, the stencil grows as m²), so the
//! least m that connects the grid is also the fastest; past m_reach the graph's work and
//! memory depend on K·D_max (the distance the deadline allows), not on K.

/// Largest number of neighbour entries the graph may hold (8 bytes each: 160 MB).
pub const MAX_EDGE_ENTRIES: f64 = 2.0e7;

/// Largest memory of the dynamic programmes' layers (bytes): 256 MiB, two tables of
/// (K' + 1)·positions values of 8 bytes.
pub const MAX_DP_BYTES: f64 = 268_435_456.0;

/// Bytes per position beside its neighbour list: the position (16), the list header (8), the
/// obstacle mask (8) and two distances of the DP's reachability test (8).
const BYTES_PER_POSITION: f64 = 40.0;

/// The graph the planner builds for K slots of at most D_max on a grid of spacing h in a room:
/// its steps, reach, grid and memory (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct GraphSize {
    /// m: slots per graph step (1 is the paper's graph).
    pub slots_per_step: usize,
    /// Slots spanned by each of the K' = ⌊K/m⌋ graph steps (Σ = K; each ⌊K/K'⌋ or ⌈K/K'⌉).
    pub step_slots: Vec<usize>,
    /// The reach of one graph step, m·D_max (m).
    pub reach_m: f64,
    /// The grid spacing used (m): the one asked for, or coarser when the neighbour lists
    /// would exceed [`MAX_EDGE_ENTRIES`].
    pub resolution_m: f64,
    /// Grid cells ⌊w/h⌋·⌊d/h⌋ at the spacing used (the positions are at most these + 2).
    pub grid_cells: f64,
    /// Estimated neighbour entries, cells·π(reach/h + 1)² (an upper bound up to the disc's
    /// lattice count).
    pub edge_entries: f64,
}

impl GraphSize {
    /// The graph's memory at most (bytes): positions, neighbour lists and the DP's layers.
    pub fn bytes(&self) -> f64 {
        let positions = self.grid_cells + 2.0;
        self.grid_cells * 4.0
            + positions * BYTES_PER_POSITION
            + self.edge_entries * 8.0
            + dp_bytes(self.step_slots.len(), positions)
    }
}

/// The DP's two tables of (K' + 1)·positions values of 8 bytes.
fn dp_bytes(k_graph: usize, positions: f64) -> f64 {
    16.0 * (k_graph as f64 + 1.0) * positions
}

/// The graph for `k_slots` slots of at most `d_max` (m) on a grid of spacing `h` (m) in a room
/// `room` = (w, d) (m): the module's rule.
pub fn graph_size(k_slots: usize, d_max: f64, h: f64, room: (f64, f64)) -> GraphSize {
    let (w, d) = room;
    let k = k_slots.max(1);
    let mut h = h;
    loop {
        let cells = (w / h).floor().max(0.0) * (d / h).floor().max(0.0);
        let want = 2.0 * std::f64::consts::SQRT_2 * h;
        let m_reach = if d_max >= want {
            1
        } else {
            (want / d_max).ceil() as usize
        };
        // The most layers the DP's tables may hold, K' + 1 ≤ layers; m ≥ K/(layers − 1).
        let layers = (MAX_DP_BYTES / dp_bytes(0, cells + 2.0)).floor();
        let m_layers = if layers >= 2.0 {
            (k as f64 / (layers - 1.0)).ceil() as usize
        } else {
            k
        };
        let m = m_reach.max(m_layers).clamp(1, k);
        // K' = ⌊K/m⌋ ≥ 1 graph steps share all K slots as evenly as possible: the first
        // K mod K' span ⌈K/K'⌉ slots, the others ⌊K/K'⌋ ≥ m (K'·m ≤ K), so every
        // sub-slot of an edge of length ≤ m·D_max moves at most D_max. With m = 1 every
        // step spans one slot: the paper's graph.
        let k_graph = (k / m).max(1);
        let (base, extra) = (k / k_graph, k % k_graph);
        let reach = m as f64 * d_max;
        let entries = (w / h) * (d / h) * std::f64::consts::PI * (reach / h + 1.0).powi(2);
        if entries > MAX_EDGE_ENTRIES {
            h *= (entries / MAX_EDGE_ENTRIES).powf(0.25).max(1.05);
            continue;
        }
        return GraphSize {
            slots_per_step: m,
            step_slots: (0..k_graph)
                .map(|j| base + usize::from(j < extra))
                .collect(),
            reach_m: reach,
            resolution_m: h,
            grid_cells: cells,
            edge_entries: entries,
        };
    }
}

/// The finest grid spacing (m, rounded up to the millimetre) whose grid over a `w` × `d` m room
/// has at most `max_positions` − 2 cells: what a refused resolution could be instead.
pub fn finest_resolution_m(w: f64, d: f64, max_positions: f64) -> f64 {
    // ⌊w/h⌋·⌊d/h⌋ ≤ w·d/h² ≤ max − 2 for h ≥ √(w·d/(max − 2)).
    let h = (w * d / (max_positions - 2.0).max(1.0)).sqrt();
    (h * 1000.0).ceil() / 1000.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's K = 30 world keeps the paper's graph; K = 300 and 3 000 over the same 30 s
    /// coarsen in time to the same distance per step, with memory that does not grow with K.
    #[test]
    fn the_paper_keeps_m_1_and_long_horizons_coarsen_in_time() {
        let room = (50.0, 30.0);
        let paper = graph_size(30, 3.0, 0.5, room);
        assert_eq!(paper.slots_per_step, 1);
        assert_eq!(paper.step_slots, vec![1; 30]);
        assert_eq!(paper.resolution_m, 0.5);
        let k300 = graph_size(300, 0.3, 0.25, room);
        let k3000 = graph_size(3000, 0.03, 0.25, room);
        // m·D_max ≥ 2√2·0.25 = 0.707 m: m = 3 at 0.3 m, m = 24 at 0.03 m.
        assert_eq!(k300.slots_per_step, 3);
        assert_eq!(k3000.slots_per_step, 24);
        for g in [&k300, &k3000] {
            assert!(g.reach_m >= 2.0 * std::f64::consts::SQRT_2 * 0.25);
            assert!(g.bytes() < 64.0e6, "{} bytes", g.bytes());
        }
        assert_eq!(k3000.step_slots.iter().sum::<usize>(), 3000);
        assert!(k3000.bytes() <= k300.bytes() * 1.3);
    }

    /// Many slots of a long slot length (m_reach = 1) are coarsened by the DP's memory cap.
    #[test]
    fn the_dp_layers_stay_inside_their_cap() {
        let g = graph_size(100_000, 3.0, 0.5, (50.0, 30.0));
        assert!(g.slots_per_step > 1);
        let positions = g.grid_cells + 2.0;
        assert!(dp_bytes(g.step_slots.len(), positions) <= MAX_DP_BYTES);
        assert_eq!(g.step_slots.iter().sum::<usize>(), 100_000);
        let lo = *g.step_slots.iter().min().expect("steps");
        let hi = *g.step_slots.iter().max().expect("steps");
        assert!(lo >= g.slots_per_step && hi <= lo + 1);
    }

    #[test]
    fn the_finest_resolution_fits() {
        for (w, d) in [(50.0, 30.0), (7.0, 3.0), (1000.0, 1.0)] {
            let h = finest_resolution_m(w, d, 2.0e5);
            assert!((w / h).floor() * (d / h).floor() + 2.0 <= 2.0e5);
        }
    }
}

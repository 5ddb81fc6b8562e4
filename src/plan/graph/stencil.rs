//! The DP's neighbour max read off the grid instead of the neighbour lists.
//!
//! A grid node's list holds, in the stencil's order, the stencil cells that are nodes and
//! whose segment is clear, then the start and the goal when in reach. Away from the obstacles'
//! shadows every stencil cell that is a node is clear: the list is then the whole stencil over
//! the grid, and its max is a max over fixed offsets of one array of the previous layer's
//! values laid out on a padded grid (−∞ where there is no node). For a run of such nodes at
//! consecutive cells of a grid row, each stencil entry's values are contiguous too, so the max
//! takes, per entry, one broadcast cost and one load of four nodes' values, instead of
//! gathering each node's values through its list's indices and lengths (8 bytes an edge, the
//! DP's memory traffic).
//!
//! Each candidate is the list's arithmetic, prev − (a·l + b)·l with l the length as the list
//! stores it (an f32), and the max of a set does not depend on the order it is taken in, so a
//! node's value is the list's bit for bit (no candidate is NaN or a negative zero: values
//! start at +0 and only subtract costs ≥ 0 and add rewards ≥ 0).

/// Nodes per block of the vectorised pass: four vectors of four, kept in registers across the
/// stencil.
const BLOCK: usize = 16;

/// The stencil laid out on a padded copy of the grid.
#[derive(Debug, Clone)]
pub(super) struct StencilGrid {
    /// Cells of the padded grid: the grid with `pad` cells round it (the stencil's reach).
    cells: usize,
    /// Per stencil entry, in the stencil's order: its offset in the padded grid.
    offsets: Vec<isize>,
    /// Per stencil entry, its length as the lists store it (an f32).
    lens: Vec<f32>,
    /// The smallest and largest offset.
    reach_cells: (isize, isize),
    /// Per grid node, its cell in the padded grid.
    pub cell_of: Vec<u32>,
}

impl StencilGrid {
    /// The layout of a grid `nx` × `ny`, its nodes' cells `cell_xy` (grid nodes only, in node
    /// order), and the stencil `stencil` ((dx, dy, length) within reach).
    pub fn new(
        nx: usize,
        ny: usize,
        cell_xy: impl Iterator<Item = (usize, usize)>,
        stencil: &[(i64, i64, f64)],
    ) -> StencilGrid {
        let pad = stencil
            .iter()
            .map(|&(dx, dy, _)| dx.abs().max(dy.abs()))
            .max()
            .unwrap_or(0) as usize;
        let width = nx + 2 * pad;
        let offsets: Vec<isize> = stencil
            .iter()
            .map(|&(dx, dy, _)| dy as isize * width as isize + dx as isize)
            .collect();
        let reach_cells = (
            offsets.iter().copied().min().unwrap_or(0),
            offsets.iter().copied().max().unwrap_or(0),
        );
        let lens = stencil.iter().map(|&(_, _, l)| l as f32).collect();
        let cell_of = cell_xy
            .map(|(ix, iy)| ((iy + pad) * width + ix + pad) as u32)
            .collect();
        StencilGrid {
            cells: width * (ny + 2 * pad),
            offsets,
            lens,
            reach_cells,
            cell_of,
        }
    }

    /// A padded grid of −∞, for [`StencilGrid::scatter`].
    pub fn empty_values(&self) -> Vec<f64> {
        vec![f64::NEG_INFINITY; self.cells]
    }

    /// Writes the grid nodes' values `prev` (node-indexed) into the padded grid `out`.
    pub fn scatter(&self, prev: &[f64], out: &mut [f64]) {
        for (&c, &x) in self.cell_of.iter().zip(prev) {
            out[c as usize] = x;
        }
    }

    /// The costs of one layer, (a·l + b)·l per stencil entry: the lists' arithmetic.
    pub fn costs(&self, a: f64, b: f64) -> Vec<f64> {
        self.lens
            .iter()
            .map(|&l| {
                let l = f64::from(l);
                (a * l + b) * l
            })
            .collect()
    }

    /// For the `out.len()` nodes at the consecutive cells from `cell0` (one run of a grid
    /// row), max over the stencil of grid[cell + offset] − cost: the list's max over its grid
    /// neighbours for nodes whose list is the whole stencil (module docs).
    #[inline(always)]
    pub fn max_run(&self, grid: &[f64], cell0: u32, costs: &[f64], out: &mut [f64]) {
        debug_assert_eq!(grid.len(), self.cells, "a padded grid of this layout");
        debug_assert_eq!(costs.len(), self.lens.len(), "costs of this layout");
        let mut done = 0;
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2, checked just above.
                done = unsafe { self.max_blocks_avx2(grid, cell0, costs, out) };
            }
        }
        self.max_tail(grid, cell0, costs, &mut out[done..], done);
    }

    /// The nodes `from..` of a run from `cell0` one by one (the baseline build, and the
    /// last nodes of a run past its whole blocks).
    fn max_tail(&self, grid: &[f64], cell0: u32, costs: &[f64], out: &mut [f64], from: usize) {
        for (i, o) in out.iter_mut().enumerate() {
            let c = (cell0 as usize + from + i) as isize;
            let mut acc = f64::NEG_INFINITY;
            for (&off, &cost) in self.offsets.iter().zip(costs) {
                let x = grid[(c + off) as usize] - cost;
                if x > acc {
                    acc = x;
                }
            }
            *o = acc;
        }
    }

    /// [`StencilGrid::max_run`] in AVX2 over the run's whole blocks of [`BLOCK`] nodes, then of
    /// four; returns how many nodes it did. Per block, registers of four nodes' maxima;
    /// `_mm256_max_pd(x, acc)` is `if x > acc { x } else { acc }` and a subtract is a
    /// subtract, so each value is the baseline's bit for bit.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn max_blocks_avx2(&self, grid: &[f64], cell0: u32, costs: &[f64], out: &mut [f64]) -> usize {
        use std::arch::x86_64::{
            _mm256_loadu_pd, _mm256_max_pd, _mm256_set1_pd, _mm256_storeu_pd, _mm256_sub_pd,
        };
        let blocks = out.len() / BLOCK;
        // Every read is in the padded grid: the run's cells are grid cells and each offset
        // stays within the stencil's reach, which the padding covers (checked, once a run).
        let (lo, hi) = (
            cell0 as isize + self.reach_cells.0,
            cell0 as isize + self.reach_cells.1 + out.len() as isize,
        );
        if lo < 0 || hi as usize > grid.len() {
            return 0;
        }
        for blk in 0..blocks {
            let c0 = cell0 as usize + blk * BLOCK;
            let ninf = _mm256_set1_pd(f64::NEG_INFINITY);
            let (mut a0, mut a1, mut a2, mut a3) = (ninf, ninf, ninf, ninf);
            for (&off, &cost) in self.offsets.iter().zip(costs) {
                let vc = _mm256_set1_pd(cost);
                // SAFETY: c0 + off ≥ lo ≥ 0 and c0 + off + BLOCK ≤ hi ≤ grid.len() (checked).
                unsafe {
                    let p = grid.as_ptr().offset(c0 as isize + off);
                    a0 = _mm256_max_pd(_mm256_sub_pd(_mm256_loadu_pd(p), vc), a0);
                    a1 = _mm256_max_pd(_mm256_sub_pd(_mm256_loadu_pd(p.add(4)), vc), a1);
                    a2 = _mm256_max_pd(_mm256_sub_pd(_mm256_loadu_pd(p.add(8)), vc), a2);
                    a3 = _mm256_max_pd(_mm256_sub_pd(_mm256_loadu_pd(p.add(12)), vc), a3);
                }
            }
            let o = &mut out[blk * BLOCK..(blk + 1) * BLOCK];
            // SAFETY: `o` holds BLOCK = 16 f64.
            unsafe {
                _mm256_storeu_pd(o.as_mut_ptr(), a0);
                _mm256_storeu_pd(o.as_mut_ptr().add(4), a1);
                _mm256_storeu_pd(o.as_mut_ptr().add(8), a2);
                _mm256_storeu_pd(o.as_mut_ptr().add(12), a3);
            }
        }
        // Then blocks of four nodes in one register.
        let quads = (out.len() - blocks * BLOCK) / 4;
        for q in 0..quads {
            let at = blocks * BLOCK + 4 * q;
            let c0 = cell0 as isize + at as isize;
            let mut acc = _mm256_set1_pd(f64::NEG_INFINITY);
            for (&off, &cost) in self.offsets.iter().zip(costs) {
                // SAFETY: at + 4 ≤ out.len(), so c0 + off..c0 + off + 4 lies in lo..hi.
                unsafe {
                    let p = grid.as_ptr().offset(c0 + off);
                    acc =
                        _mm256_max_pd(_mm256_sub_pd(_mm256_loadu_pd(p), _mm256_set1_pd(cost)), acc);
                }
            }
            // SAFETY: at + 4 ≤ out.len().
            unsafe { _mm256_storeu_pd(out.as_mut_ptr().add(at), acc) };
        }
        blocks * BLOCK + 4 * quads
    }
}

#[cfg(test)]
mod tests {
    use super::super::list_max::max_candidate;
    use super::super::{TimeGraph, NONE};
    use crate::plan::Problem;
    use rand::{RngExt, SeedableRng};

    /// On the shipped worlds (three grids and stencils), for values with −∞
    /// (unreached nodes) and costs of the DPs' ranges: over runs of every length from 1 to 256,
    /// the longest a DP task makes
    /// (whole blocks, blocks of four and single nodes) of consecutive nodes with whole
    /// stencils, the grid max of the machine's build and of the baseline build equals the
    /// list's max over its grid entries, bit for bit; and most nodes have a whole stencil.
    #[test]
    fn the_grid_max_is_the_list_max_bit_for_bit_in_every_build() {
        for world in ["paper", "factory", "paper-calibrated"] {
            let file = format!("{}/worlds/{world}.toml", env!("CARGO_MANIFEST_DIR"));
            let w = crate::world::World::from_file(&file).expect("world");
            let problem = Problem::from_world(&w);
            let mut g = TimeGraph::build(&problem).expect("graph");
            g.build_all_edges();
            let st = &g.stencil_grid;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
            let whole = (0..g.n_grid).filter(|&v| g.grid_entries[v] != NONE).count();
            assert!(
                whole * 2 > g.n_grid,
                "{world}: {whole} of {} nodes with a whole stencil",
                g.n_grid
            );
            let (mut runs, mut checked) = (0, 0);
            for _ in 0..3 {
                let prev: Vec<f64> = (0..g.nodes.len())
                    .map(|_| {
                        if rng.random_range(0..4u8) == 0 {
                            f64::NEG_INFINITY
                        } else {
                            rng.random_range(-1e4..1e4)
                        }
                    })
                    .collect();
                let (a, b) = (rng.random_range(0.0..50.0), rng.random_range(0.0..30.0));
                let mut grid = st.empty_values();
                st.scatter(&prev[..g.n_grid], &mut grid);
                let costs = st.costs(a, b);
                let mut v = 0;
                while v < g.n_grid {
                    let want_len = rng.random_range(1..=256usize);
                    let mut r = 0;
                    while r < want_len
                        && v + r < g.n_grid
                        && g.grid_entries[v + r] != NONE
                        && st.cell_of[v + r] == st.cell_of[v] + r as u32
                    {
                        r += 1;
                    }
                    if r == 0 {
                        v += 1;
                        continue;
                    }
                    let mut got = vec![0.0; r];
                    st.max_run(&grid, st.cell_of[v], &costs, &mut got);
                    let mut base = vec![0.0; r];
                    st.max_tail(&grid, st.cell_of[v], &costs, &mut base, 0);
                    for i in 0..r {
                        let (adj, len) = g.full_list(v + i);
                        let grid = g.grid_entries[v + i] as usize;
                        let want = max_candidate(&prev, &adj[..grid], &len[..grid], a, b);
                        assert_eq!(got[i].to_bits(), want.to_bits(), "{world}: node {}", v + i);
                        assert_eq!(base[i].to_bits(), want.to_bits(), "{world}: node {}", v + i);
                    }
                    runs += 1;
                    checked += r;
                    v += r;
                }
            }
            assert!(
                runs > 100 && checked >= 3 * whole,
                "{world}: {runs} runs, {checked} nodes"
            );
        }
    }
}

//! What every row builder of P4 shares: the variable layout, the linearisation point (the
//! previous iterate, its samples and their frozen LOS classes) and the rows under
//! construction.

use clarabel::solver::SupportedConeT;

use crate::geometry::Vec2;
use crate::plan::promise::Sample;
use crate::plan::{Problem, Promise};
use crate::radio::LosState;

/// The columns of x = [q_1..q_{K−1} (x, y interleaved), s_1..s_K, then the columns the
/// builders add (distance epigraphs t or the majorised rows' τ_b, the NLOS cones' λ)], q_0 and q_K
/// being constants.
pub(super) struct Columns {
    /// K.
    pub k_slots: usize,
    /// Columns so far.
    pub n: usize,
}

impl Columns {
    /// The layout of K = `k_slots` slots before any builder added a column.
    pub fn new(k_slots: usize) -> Columns {
        Columns {
            k_slots,
            n: 2 * (k_slots - 1) + k_slots,
        }
    }

    /// Interior waypoints q_1..q_{K−1}.
    pub fn interior(&self) -> usize {
        self.k_slots - 1
    }

    /// The column of x_k (k = 1..K−1); y_k is the next one.
    pub fn q(&self, k: usize) -> usize {
        2 * (k - 1)
    }

    /// True when q_k is a variable (not an end).
    pub fn is_var(&self, k: usize) -> bool {
        k >= 1 && k < self.k_slots
    }

    /// The column of s_k (k = 1..K), the epigraph of ‖q_k − q_{k−1}‖.
    pub fn s(&self, k: usize) -> usize {
        2 * self.interior() + (k - 1)
    }

    /// A new column.
    pub fn push(&mut self) -> usize {
        self.n += 1;
        self.n - 1
    }
}

/// The point P4 linearises around: the previous iterate q_0..q_K, its samples by the
/// promise and each sample's LOS class (both sites clear for a LOS-blind model).
pub(super) struct Around<'a> {
    pub problem: &'a Problem,
    pub promise: &'a Promise,
    pub prev: &'a [Vec2],
    pub samples: Vec<Sample>,
    pub classes: Vec<LosState>,
    /// The start velocity of the blended reference (zero without one).
    pub v0: Vec2,
}

impl<'a> Around<'a> {
    /// The linearisation point `prev` on `promise`.
    pub fn new(problem: &'a Problem, promise: &'a Promise, prev: &'a [Vec2]) -> Around<'a> {
        let samples = promise.samples(prev);
        let classes = samples
            .iter()
            .map(|smp| {
                if promise.is_los_aware() {
                    problem.env.los(smp.p)
                } else {
                    LosState {
                        ap: true,
                        irs: true,
                    }
                }
            })
            .collect();
        Around {
            problem,
            promise,
            prev,
            samples,
            classes,
            v0: promise.blend.map_or(Vec2::zeros(), |b| b.v0),
        }
    }

    /// True when sample `smp` depends on a variable waypoint (else it is a constant).
    pub fn sample_var(&self, cols: &Columns, smp: &Sample) -> bool {
        smp.weights()
            .iter()
            .any(|&(k, c)| c != 0.0 && cols.is_var(k))
    }

    /// The affine form of coordinate `dd` of sample `smp`: (entries −c·x on the variable
    /// waypoints, Σ c·q of the fixed ones and the start velocity's term), so that
    /// slack = b − A·x is the coordinate itself.
    pub fn sample_affine(
        &self,
        cols: &Columns,
        smp: &Sample,
        dd: usize,
    ) -> (Vec<(usize, f64)>, f64) {
        let mut ent: Vec<(usize, f64)> = Vec::new();
        let mut fixed = smp.v0_coefficient * self.v0[dd];
        for &(k, c) in smp.weights() {
            if c == 0.0 {
                continue;
            }
            if cols.is_var(k) {
                ent.push((cols.q(k) + dd, -c));
            } else {
                fixed += c * self.prev[k][dd];
            }
        }
        (ent, fixed)
    }

    /// The whole denominator of the average: max(n, 2) − 1 for n samples.
    pub fn denom(&self) -> f64 {
        (self.samples.len().max(2) - 1) as f64
    }
}

/// How far a waypoint of P4 may be from the previous iterate's, with room for the solver's
/// tolerance (m): T grown by 5% and 1 mm. The rows that only matter near their constraint
/// (obstacles, walls, shadows) are written for what lies within this reach.
pub(super) fn trust_reach_m(trust_m: f64) -> f64 {
    1.05 * trust_m + 1e-3
}

/// Non-negative rows longer than this may be split ([`Rows::split_long_rows`]).
pub(super) const SPLIT_ROW_ENTRIES: usize = 1024;

/// Entries per piece of a split row.
const SPLIT_PIECE_ENTRIES: usize = 32;

/// Sparse rows A x + s = b under construction, with their cones: first the non-negative
/// rows, then the second-order cones, in the order the builders append them.
#[derive(Default)]
pub(super) struct Rows {
    pub ri: Vec<usize>,
    pub ci: Vec<usize>,
    pub v: Vec<f64>,
    pub b: Vec<f64>,
    pub cones: Vec<SupportedConeT<f64>>,
}

impl Rows {
    /// Appends the row Σ v·x_c + s = b (zero entries dropped).
    pub fn row(&mut self, entries: &[(usize, f64)], b: f64) {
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

    /// Closes the non-negative section: every row so far is one non-negative cone.
    pub fn close_nonnegative(&mut self) {
        self.cones
            .push(SupportedConeT::NonnegativeConeT(self.b.len()));
    }

    /// Splits each non-negative row of more than [`SPLIT_ROW_ENTRIES`] entries that
    /// clarabel's AMD ordering would not treat as dense (at most 15·√n entries for its KKT
    /// system of dimension n = columns + rows: `amd_dense_scale` 1.5 times AMD's default 10)
    /// into pieces of [`SPLIT_PIECE_ENTRIES`]: the row Σ_j a_j x_j ≤ b becomes
    /// Σ_{j∈c} a_j x_j − u_c ≤ 0 per piece c (new columns u_c, appended after the other
    /// non-negative rows) and Σ_c u_c ≤ b in its place, which some u meets exactly when the
    /// row holds. Such a row (the rate and chance rows, one entry per distance epigraph) is
    /// a node of about a thousand neighbours that AMD's degree updates revisit at every
    /// elimination next to it: 14% of a K = 100 plan (perf) before the split, 0.2% after.
    /// Rows of the K ≤ 60 worlds (≤ 2·8·60 entries) stay whole, so their plans are unchanged;
    /// above 15·√n AMD orders the row last at little cost and it stays whole too. Call after
    /// the last row, before the objective is built over `cols`.
    pub fn split_long_rows(&mut self, cols: &mut Columns) {
        let Some(&SupportedConeT::NonnegativeConeT(n_nonneg)) = self.cones.first() else {
            return;
        };
        let dense = (15.0 * ((cols.n + self.b.len()) as f64).sqrt()).max(16.0);
        let mut count = vec![0usize; n_nonneg];
        for &r in &self.ri {
            if r < n_nonneg {
                count[r] += 1;
            }
        }
        let long: Vec<bool> = count
            .iter()
            .map(|&e| e > SPLIT_ROW_ENTRIES && e as f64 <= dense)
            .collect();
        if !long.contains(&true) {
            return;
        }
        let extra: usize = (0..n_nonneg)
            .filter(|&r| long[r])
            .map(|r| count[r].div_ceil(SPLIT_PIECE_ENTRIES))
            .sum();
        let mut split: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n_nonneg];
        let (mut ri, mut ci, mut v) = (Vec::new(), Vec::new(), Vec::new());
        for ((&r, &c), &x) in self.ri.iter().zip(&self.ci).zip(&self.v) {
            if r < n_nonneg && long[r] {
                split[r].push((c, x));
            } else {
                ri.push(if r < n_nonneg { r } else { r + extra });
                ci.push(c);
                v.push(x);
            }
        }
        let mut next_row = n_nonneg;
        for (r, entries) in split.iter().enumerate() {
            for piece in entries.chunks(SPLIT_PIECE_ENTRIES) {
                let u = cols.push();
                for &(c, x) in piece.iter().chain(&[(u, -1.0)]) {
                    ri.push(next_row);
                    ci.push(c);
                    v.push(x);
                }
                ri.push(r);
                ci.push(u);
                v.push(1.0);
                next_row += 1;
            }
        }
        self.b
            .splice(n_nonneg..n_nonneg, std::iter::repeat_n(0.0, extra));
        self.cones[0] = SupportedConeT::NonnegativeConeT(n_nonneg + extra);
        (self.ri, self.ci, self.v) = (ri, ci, v);
    }

    /// Declares the last `dim` rows one second-order cone.
    pub fn second_order_cone(&mut self, dim: usize) {
        self.cones.push(SupportedConeT::SecondOrderConeT(dim));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A·x per row over the triplets of `rows`.
    fn times(rows: &Rows, x: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; rows.b.len()];
        for ((&r, &c), &v) in rows.ri.iter().zip(&rows.ci).zip(&rows.v) {
            out[r] += v * x[c];
        }
        out
    }

    #[test]
    fn a_long_row_below_amds_dense_threshold_is_split_into_pieces_that_sum_to_it() {
        // 1100 entries: above SPLIT_ROW_ENTRIES, below 15·√(12 000 + 4) ≈ 1643.
        let n0 = 12_000;
        let mut cols = Columns { k_slots: 2, n: n0 };
        let mut rows = Rows::default();
        let long: Vec<(usize, f64)> = (0..1100)
            .map(|j| (j * 7 % n0, 1.0 + j as f64 * 1e-3))
            .collect();
        rows.row(&long, 5.0);
        rows.row(&[(3, 2.0)], 1.0);
        rows.close_nonnegative();
        rows.row(&[(4, -1.0)], 0.5);
        rows.row(&[(5, -1.0), (6, 3.0)], 0.25);
        rows.second_order_cone(2);
        let x0: Vec<f64> = (0..n0).map(|j| (j as f64).sin()).collect();
        let before = times(&rows, &x0);
        rows.split_long_rows(&mut cols);
        let pieces = 1100usize.div_ceil(SPLIT_PIECE_ENTRIES);
        assert_eq!(cols.n, n0 + pieces);
        assert_eq!(rows.b.len(), 4 + pieces);
        assert!(matches!(rows.cones[0], SupportedConeT::NonnegativeConeT(n) if n == 2 + pieces));
        assert!(matches!(rows.cones[1], SupportedConeT::SecondOrderConeT(2)));
        // u_c = the piece sums of x0 make every piece row zero and the row itself its old value.
        let mut x = x0.clone();
        x.extend(
            long.chunks(SPLIT_PIECE_ENTRIES)
                .map(|p| p.iter().map(|&(c, v)| v * x0[c]).sum::<f64>()),
        );
        let after = times(&rows, &x);
        let scale = long.iter().map(|&(c, v)| (v * x0[c]).abs()).sum::<f64>();
        assert!((after[0] - before[0]).abs() <= 1e-12 * scale);
        assert_eq!((rows.b[0], after[1], rows.b[1]), (5.0, before[1], 1.0));
        for r in 2..2 + pieces {
            assert!(
                after[r].abs() <= 1e-12 * scale,
                "piece row {r}: {}",
                after[r]
            );
            assert_eq!(rows.b[r], 0.0);
        }
        // The cone rows moved behind the pieces, unchanged.
        assert_eq!((after[2 + pieces], rows.b[2 + pieces]), (before[2], 0.5));
        assert_eq!((after[3 + pieces], rows.b[3 + pieces]), (before[3], 0.25));
    }

    #[test]
    fn rows_at_or_under_the_limit_or_above_amds_dense_threshold_stay_whole() {
        for (n0, len) in [(12_000, SPLIT_ROW_ENTRIES), (1_000, 1100)] {
            let mut cols = Columns { k_slots: 2, n: n0 };
            let mut rows = Rows::default();
            let long: Vec<(usize, f64)> = (0..len).map(|j| (j % n0, 1.0)).collect();
            rows.row(&long, 1.0);
            rows.close_nonnegative();
            let (ri, b) = (rows.ri.clone(), rows.b.clone());
            rows.split_long_rows(&mut cols);
            assert_eq!((cols.n, rows.ri.clone(), rows.b.clone()), (n0, ri, b));
        }
    }
}

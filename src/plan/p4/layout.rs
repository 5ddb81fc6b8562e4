//! What every row builder of P4 shares: the variable layout, the linearisation point (the
//! previous iterate, its samples and their frozen LOS classes) and the rows under
//! construction.

use clarabel::solver::SupportedConeT;

use crate::geometry::Vec2;
use crate::plan::promise::Sample;
use crate::plan::{Problem, Promise};
use crate::radio::LosState;

/// The columns of x = [q_1..q_{K−1} (x, y interleaved), s_1..s_K, then the columns the
/// builders add (distance epigraphs t, the NLOS cones' λ)], q_0 and q_K being constants.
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

    /// Declares the last `dim` rows one second-order cone.
    pub fn second_order_cone(&mut self, dim: usize) {
        self.cones.push(SupportedConeT::SecondOrderConeT(dim));
    }
}

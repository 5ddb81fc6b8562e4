//! The rows on the motion itself: Con_Dist4 s_k ≤ D_max, the step epigraphs
//! s_k ≥ ‖q_k − q_{k−1}‖ (SOC, k = 1..K) of the objective's c2·s_k, and Con_Trust
//! ‖q_k − q_{j−1,k}‖ ≤ T (SOC).

use super::layout::{Around, Columns, Rows};

/// Con_Dist4: s_k ≤ D_max, k = 1..K (non-negative rows).
pub(super) fn append_distance_limits(at: &Around, cols: &Columns, rows: &mut Rows) {
    let d_max = at.problem.d_max_m();
    for k in 1..=cols.k_slots {
        rows.row(&[(cols.s(k), 1.0)], d_max);
    }
}

/// s_k ≥ ‖q_k − q_{k−1}‖: the slack is (s_k, Δx, Δy) = b − A x.
pub(super) fn append_step_epigraphs(at: &Around, cols: &Columns, rows: &mut Rows) {
    let prev = at.prev;
    for k in 1..=cols.k_slots {
        rows.row(&[(cols.s(k), -1.0)], 0.0);
        for dd in 0..2 {
            let mut ent = Vec::new();
            let mut b = 0.0;
            if cols.is_var(k) {
                ent.push((cols.q(k) + dd, -1.0));
            } else {
                b += prev[k][dd];
            }
            if cols.is_var(k - 1) {
                ent.push((cols.q(k - 1) + dd, 1.0));
            } else {
                b -= prev[k - 1][dd];
            }
            rows.row(&ent, b);
        }
        rows.second_order_cone(3);
    }
}

/// Con_Trust: ‖q_k − q_{j−1,k}‖ ≤ `trust_m` on every variable waypoint.
pub(super) fn append_trust_region(at: &Around, cols: &Columns, trust_m: f64, rows: &mut Rows) {
    for k in 1..cols.k_slots {
        rows.row(&[], trust_m);
        rows.row(&[(cols.q(k), -1.0)], -at.prev[k].x);
        rows.row(&[(cols.q(k) + 1, -1.0)], -at.prev[k].y);
        rows.second_order_cone(3);
    }
}

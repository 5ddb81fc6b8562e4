//! P4's objective ½xᵀPx + cᵀx: eq. en_mot's Σ_k c1‖Δq_k‖²/Δt in P (upper triangle only) and
//! c2·s_k linear, plus the acceleration term of `--energy-model drive` ([`crate::plan::accel`]).

use clarabel::algebra::CscMatrix;

use super::layout::{Around, Columns};

/// P (upper triangle) and c over all `cols.n` columns.
pub(super) struct Objective {
    pub p: CscMatrix<f64>,
    pub c: Vec<f64>,
}

/// P's triplets under construction.
#[derive(Default)]
struct Triplets {
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
}

impl Triplets {
    fn push(&mut self, i: usize, j: usize, v: f64) {
        self.i.push(i);
        self.j.push(j);
        self.v.push(v);
    }
}

impl Objective {
    /// The objective around `at` (the fixed ends folded into c).
    pub fn build(at: &Around, cols: &Columns) -> Objective {
        let (prev, k_slots) = (at.prev, cols.k_slots);
        let dt = at.problem.mission.slot_s;
        let e = at.problem.robot.energy;
        // ½xᵀPx with P = (2c1/Δt)·LᵀL per coordinate (upper triangle), c.
        let a2 = 2.0 * e.c1 / dt;
        let mut p = Triplets::default();
        let mut c = vec![0.0; cols.n];
        for k in 1..k_slots {
            for d in 0..2 {
                p.push(cols.q(k) + d, cols.q(k) + d, 2.0 * a2);
                if k + 1 < k_slots {
                    p.push(cols.q(k) + d, cols.q(k + 1) + d, -a2);
                }
            }
        }
        if cols.interior() >= 1 {
            let (q0, qk) = (prev[0], prev[k_slots]);
            c[cols.q(1)] -= a2 * q0.x;
            c[cols.q(1) + 1] -= a2 * q0.y;
            c[cols.q(k_slots - 1)] -= a2 * qk.x;
            c[cols.q(k_slots - 1) + 1] -= a2 * qk.y;
        }
        for k in 1..=k_slots {
            c[cols.s(k)] = e.c2;
        }
        add_acceleration(at, cols, &mut p, &mut c);
        Objective {
            p: CscMatrix::new_from_triplets(cols.n, cols.n, p.i, p.j, p.v),
            c,
        }
    }
}

/// The acceleration term (plan::accel): β·‖Σ coef·q_k + const‖² per velocity change, i.e.
/// ½xᵀ(2β·a·aᵀ)x + 2β·b·aᵀx per coordinate, with a the coefficients on the variable
/// waypoints and b the constant with the fixed ones folded in.
fn add_acceleration(at: &Around, cols: &Columns, p: &mut Triplets, c: &mut [f64]) {
    let Some(ac) = &at.problem.acceleration else {
        return;
    };
    let (prev, dt) = (at.prev, at.problem.mission.slot_s);
    for jump in ac.jumps(cols.k_slots, dt) {
        for d in 0..2 {
            let mut b = jump.constant[d];
            let mut a: Vec<(usize, f64)> = Vec::new();
            for &(k, coef) in &jump.coefs {
                if cols.is_var(k) {
                    a.push((cols.q(k) + d, coef));
                } else {
                    b += coef * prev[k][d];
                }
            }
            for &(r, ar) in &a {
                c[r] += 2.0 * ac.beta * b * ar;
                for &(col, ac_) in &a {
                    if r <= col {
                        p.push(r, col, 2.0 * ac.beta * ar * ac_);
                    }
                }
            }
        }
    }
}

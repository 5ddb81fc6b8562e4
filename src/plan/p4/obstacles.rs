//! Con_Ob4, linearised with the gradient 2P⁻¹(q − q_c) (DESIGN §3.1): in
//! [`ObstacleMode::Segments`] at the point p* of each previous segment where f is smallest,
//! imposed on both ends of the new segment (DESIGN §3.2); in [`ObstacleMode::Waypoints`] at
//! each previous waypoint, on that waypoint (the paper's form). Only obstacles the segment
//! (or waypoint) could reach within the trust region get a row. And the room: T-near walls
//! keep waypoints the robot radius inside.

use super::layout::{Around, Columns, Rows};
use crate::geometry::{EllipticCylinder, Vec2};
use crate::plan::ObstacleMode;

/// A lower bound of the Euclidean distance (m) from any point where f ≥ `f_val` to the
/// inflated ellipse f ≤ d_s: (√f − √d_s)·b_min (the homothetic ellipses are b_min-balls apart
/// per unit of scale).
fn reach_bound(f_val: f64, safety: f64, semi_axes: [f64; 2]) -> f64 {
    (f_val.max(0.0).sqrt() - safety.sqrt()) * semi_axes[0].min(semi_axes[1])
}

/// The linearised obstacle constraint of eq. grad_obs / Con_Ob4 at the point `p`, with the
/// correct gradient ∇f(p) = 2P⁻¹(p − q_c) (DESIGN §3.1): f(p) + ∇f(p)ᵀ(q − p) ≥ d_s, returned
/// normalised as (ĝ, h) meaning ĝ·q ≥ h with ‖ĝ‖ = 1. f is convex, so every q of the
/// half-plane has f(q) ≥ d_s. `None` at the centre (no direction).
pub fn obstacle_half_plane(o: &EllipticCylinder, p: Vec2, safety: f64) -> Option<(Vec2, f64)> {
    let f = o.quad_form(p);
    let g = o.quad_form_gradient(p);
    let gn = g.norm();
    if gn.is_nan() || gn <= 0.0 {
        return None;
    }
    Some((g / gn, (safety - f + g.dot(&p)) / gn))
}

/// Appends the half-planes of every planning obstacle in reach (`reach`, m) of the previous
/// iterate, linearised by `mode` (module docs).
pub(super) fn append_obstacles(
    at: &Around,
    cols: &Columns,
    mode: ObstacleMode,
    reach: f64,
    rows: &mut Rows,
) {
    let (prev, ds, k_slots) = (at.prev, at.problem.planner.safety, cols.k_slots);
    // Half-plane g·q ≥ h (unit g) on variable waypoint k: −g·q_k ≤ −h.
    let half_plane = |rows: &mut Rows, k: usize, g: Vec2, h: f64| {
        if cols.is_var(k) {
            rows.row(&[(cols.q(k), -g.x), (cols.q(k) + 1, -g.y)], -h);
        }
    };
    for o in &at.problem.planning_obstacles {
        if mode == ObstacleMode::Reference {
            append_corners(at, cols, o, reach, rows);
        }
        match mode {
            ObstacleMode::Segments | ObstacleMode::Reference => {
                for k in 1..=k_slots {
                    let (p0, p1) = (prev[k - 1], prev[k]);
                    let (t, f) = o.segment_min_quad_form(p0, p1);
                    if reach_bound(f, ds, o.semi_axes) > reach {
                        continue;
                    }
                    let Some((gu, h)) = obstacle_half_plane(o, p0 + t * (p1 - p0), ds) else {
                        continue;
                    };
                    half_plane(rows, k - 1, gu, h);
                    half_plane(rows, k, gu, h);
                }
            }
            ObstacleMode::Waypoints => {
                for k in 1..k_slots {
                    let p = prev[k];
                    let f = o.quad_form(p);
                    if reach_bound(f, ds, o.semi_axes) > reach {
                        continue;
                    }
                    if let Some((gu, h)) = obstacle_half_plane(o, p, ds) {
                        half_plane(rows, k, gu, h);
                    }
                }
            }
        }
    }
}

/// The blended reference's corners ([`ObstacleMode::Reference`]): for each interior boundary
/// j, the half-plane of `o` at the point of the previous iterate's control triangle
/// ([`crate::trajectory::Blend::corner`]) where f is smallest, imposed on the triangle's three
/// vertices (affine forms of the waypoints), so the new triangle, and the reference inside
/// it, stays outside. None without a blend, for K < 2, or at the first boundary of a re-plan
/// from a moving robot (its start ramp is not covered: docs/planner.md).
fn append_corners(at: &Around, cols: &Columns, o: &EllipticCylinder, reach: f64, rows: &mut Rows) {
    let (prev, ds, k_slots) = (at.prev, at.problem.planner.safety, cols.k_slots);
    let Some(blend) = at.problem.reference_blend else {
        return;
    };
    if k_slots < 2 {
        return;
    }
    for j in 1..k_slots {
        let tri = blend.corner(k_slots, j);
        if tri.iter().any(|v| v.v0_coefficient() != 0.0) && blend.v0 != Vec2::zeros() {
            continue;
        }
        let pts = tri.map(|v| v.eval(prev, blend.v0));
        let (p_star, f) = o.triangle_min_quad_form(pts);
        if reach_bound(f, ds, o.semi_axes) > reach {
            continue;
        }
        let Some((g, h)) = obstacle_half_plane(o, p_star, ds) else {
            continue;
        };
        for v in &tri {
            // g·(Σ c_k q_k) ≥ h: the variable waypoints' terms on the left, the fixed ends'
            // on the right.
            let mut terms: Vec<(usize, f64)> = Vec::with_capacity(8);
            let mut rhs = -h;
            for &(k, c) in v.waypoint_terms() {
                if cols.is_var(k) {
                    terms.push((cols.q(k), -c * g.x));
                    terms.push((cols.q(k) + 1, -c * g.y));
                } else {
                    rhs += c * g.dot(&prev[k]);
                }
            }
            if !terms.is_empty() {
                rows.row(&terms, rhs);
            }
        }
    }
}

/// What P4 keeps between the robot's planning radius and a wall (m), beyond the obstacles'
/// tracking margin: room for a disturbed robot's overshoot where a re-solve parks it against a
/// wall. With the bare radius, a re-solve short of its bit budget put waypoints exactly 0.25 m
/// from the wall under the AP and the tracked robot touched it in 22 of 40 factory episodes
/// (`--replan shortfall`); no shipped world's plan comes near a wall.
pub const WALL_MARGIN_M: f64 = 0.1;

/// Appends the walls within `reach` (m) of a previous waypoint: the waypoint stays the robot's
/// planning radius (its radius plus the tracking margin, as for the obstacles) plus
/// [`WALL_MARGIN_M`] inside the room.
pub(super) fn append_room(at: &Around, cols: &Columns, reach: f64, rows: &mut Rows) {
    let problem = at.problem;
    let r = crate::world::planning_radius_m(problem.robot.radius_m) + WALL_MARGIN_M;
    let (w, d) = (problem.room_m[0], problem.room_m[1]);
    for k in 1..cols.k_slots {
        let p = at.prev[k];
        let xk = cols.q(k);
        if p.x - r <= reach {
            rows.row(&[(xk, -1.0)], -r);
        }
        if w - r - p.x <= reach {
            rows.row(&[(xk, 1.0)], w - r);
        }
        if p.y - r <= reach {
            rows.row(&[(xk + 1, -1.0)], -r);
        }
        if d - r - p.y <= reach {
            rows.row(&[(xk + 1, 1.0)], d - r);
        }
    }
}

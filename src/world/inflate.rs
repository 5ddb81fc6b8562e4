//! The rule that grows an obstacle for the robot's disc: what the planner keeps clear, and
//! what the validator checks the start and the goal against.

use crate::geometry::EllipticCylinder;

/// What the planner adds to the robot's radius when it grows the obstacles (m): room for the
/// tracker's error. A plan may touch its planning ellipse (an optimum of P4 often does), and
/// a tracker a few µm off would then touch the obstacle (docs/sim.md measures the tracking
/// error near obstacles). The paper's obstacles are large enough for √d_s to win over the
/// radius and are unchanged by it.
pub const TRACKING_MARGIN_M: f64 = 0.02;

/// The radius the planner keeps clear for a robot of radius `r` (m): r + [`TRACKING_MARGIN_M`].
pub fn planning_radius_m(r: f64) -> f64 {
    r + TRACKING_MARGIN_M
}

/// The obstacle the planner uses for `o`, for a robot of radius `r` and safety d_s.
///
/// The paper's constraint (q−q_c)ᵀP⁻¹(q−q_c) ≥ d_s keeps the robot's centre outside the
/// ellipse scaled by √d_s. For a disc robot that is enough only when the scaled ellipse contains
/// the obstacle grown by r (its Minkowski sum with the disc). A uniform scaling by s contains it
/// iff (s − 1)·h(u) ≥ r for every support value h(u) of the ellipse, whose least value is its
/// smaller semi-axis b; so s = 1 + r/b suffices. The planner therefore uses the factor
/// max(√d_s, 1 + r/b): this returns `o` scaled by max(1, (1 + r/b)/√d_s), so that the usual
/// constraint with d_s on it has the effective factor. Obstacles large enough for √d_s to win
/// (b ≥ r/(√d_s − 1)) are returned unchanged.
pub fn planning_obstacle(o: &EllipticCylinder, r: f64, safety: f64) -> EllipticCylinder {
    let b = o.semi_axes[0].min(o.semi_axes[1]);
    let need = 1.0 + r / b;
    let have = safety.sqrt();
    if need > have {
        o.scaled(need / have)
    } else {
        *o
    }
}

//! P3's constraints checked on a path: [`violations`] lists every one a path breaks,
//! [`meets_rate_min`] the rate constraint alone (the promise and the chance value).

use super::{chance, sco, ObstacleMode, PathAverage, Problem, Promise};
use crate::geometry::Vec2;

/// Relative tolerance of the post-solve checks: P4's solutions are accepted when they meet
/// P3 to this relative accuracy (far above clarabel's default tolerances).
pub const CHECK_REL_TOL: f64 = 1e-6;

/// True when `waypoints` meet `problem`'s r_min by `promise` and, with the chance constraint,
/// by its chance value E A − z·σ_A ("meets r_min": the promise first, the dearer chance value
/// only if the promise holds). An r_min ≤ 0 is met by any path.
pub fn meets_rate_min(
    problem: &Problem,
    promise: &Promise,
    chance: Option<&chance::Chance>,
    waypoints: &[Vec2],
) -> bool {
    let r_min = problem.mission.rate_min_bps;
    r_min <= 0.0
        || PathAverage::promised(problem, promise).bps(waypoints) >= r_min
            && chance
                .is_none_or(|ch| sco::chance_rate_bps(problem, promise, ch, waypoints) >= r_min)
}

/// The interior boundaries j whose blend control triangle ([`crate::trajectory::Blend::corner`],
/// which holds the blended reference over [t_j − τ, t_j + τ]) reaches f < `f_tol` of `o`:
/// none without a blend or for K < 2; the first boundary of a re-plan from a moving robot is
/// not checked (its start ramp is not covered, as in P4).
pub fn reference_corners_cut(
    problem: &Problem,
    o: &crate::geometry::EllipticCylinder,
    waypoints: &[Vec2],
    f_tol: f64,
) -> Vec<usize> {
    let Some(blend) = problem.reference_blend else {
        return Vec::new();
    };
    let k = waypoints.len().saturating_sub(1);
    if k < 2 {
        return Vec::new();
    }
    (1..k)
        .filter(|&j| {
            let tri = blend.corner(k, j);
            if blend.v0 != Vec2::zeros() && tri.iter().any(|v| v.v0_coefficient() != 0.0) {
                return false;
            }
            let pts = tri.map(|v| v.eval(waypoints, blend.v0));
            o.triangle_min_quad_form(pts).1 < f_tol
        })
        .collect()
}

/// Every way `waypoints` violates P3's constraints (empty when feasible), with the relative
/// tolerance [`CHECK_REL_TOL`]: K+1 points, the fixed ends (Con_Traj), D_max (Con_Dist),
/// r̄* ≥ r_min by the promise (con_Rate3), the room, and Con_Ob at every waypoint (and, in
/// [`ObstacleMode::Segments`], along every segment, exactly; in [`ObstacleMode::Reference`]
/// also over each blend's control triangle, [`reference_corners_cut`]).
pub fn violations(
    problem: &Problem,
    promise: impl Into<Promise>,
    waypoints: &[Vec2],
    mode: ObstacleMode,
) -> Vec<String> {
    let promise = promise.into();
    let mut out = Vec::new();
    let k = problem.mission.timeslots;
    if waypoints.len() != k + 1 {
        out.push(format!(
            "{} waypoints, expected K+1 = {}",
            waypoints.len(),
            k + 1
        ));
        return out;
    }
    let tol_m = 1e-6;
    if (waypoints[0] - problem.robot.start_m).norm() > tol_m {
        out.push("q_0 is not the start".into());
    }
    if (waypoints[k] - problem.robot.goal_m).norm() > tol_m {
        out.push("q_K is not the goal".into());
    }
    let d_max = problem.d_max_m();
    for (j, w) in waypoints.windows(2).enumerate() {
        let l = (w[1] - w[0]).norm();
        if l > d_max * (1.0 + CHECK_REL_TOL) + 1e-9 {
            out.push(format!(
                "slot {}: moves {l:.6} m > D_max = {d_max:.6} m",
                j + 1
            ));
        }
    }
    let r = problem.robot.radius_m;
    for (j, q) in waypoints.iter().enumerate() {
        if q.x < r - tol_m
            || q.y < r - tol_m
            || q.x > problem.room_m[0] - r + tol_m
            || q.y > problem.room_m[1] - r + tol_m
        {
            out.push(format!(
                "q_{j} = ({:.3}, {:.3}) is not the robot radius inside the room",
                q.x, q.y
            ));
        }
    }
    let ds = problem.planner.safety;
    let f_tol = ds * (1.0 - CHECK_REL_TOL);
    for (oi, o) in problem.planning_obstacles.iter().enumerate() {
        for (j, &q) in waypoints.iter().enumerate() {
            let f = o.quad_form(q);
            if f < f_tol {
                out.push(format!(
                    "q_{j} is inside inflated obstacle {} (f = {f:.6} < d_s = {ds})",
                    oi + 1
                ));
            }
        }
        if mode == ObstacleMode::Reference {
            for j in reference_corners_cut(problem, o, waypoints, f_tol) {
                out.push(format!(
                    "the blended reference's corner at q_{j} cuts inflated obstacle {}",
                    oi + 1
                ));
            }
        }
        if matches!(mode, ObstacleMode::Segments | ObstacleMode::Reference) {
            for (j, w) in waypoints.windows(2).enumerate() {
                let (_, f) = o.segment_min_quad_form(w[0], w[1]);
                if f < f_tol {
                    out.push(format!(
                        "segment {} cuts inflated obstacle {} (min f = {f:.6} < d_s = {ds})",
                        j + 1,
                        oi + 1
                    ));
                }
            }
        }
    }
    let rate = PathAverage::promised(problem, &promise).bps(waypoints);
    let r_min = problem.mission.rate_min_bps;
    if rate < r_min * (1.0 - CHECK_REL_TOL) {
        out.push(format!(
            "promised average rate {:.6} Gbit/s < r_min = {:.6} Gbit/s",
            rate / 1e9,
            r_min / 1e9
        ));
    }
    out
}

//! Collision regression (DESIGN §3.2): on `worlds/regression/corner_cut.toml` the paper's
//! waypoint-only obstacle constraint lets a straight segment between two waypoints cut the
//! inflated ellipse (every waypoint outside), and the default segment-safe form does not.
use crate::plan_common;

use irsbot::internals::plan::Problem;
use irsbot::internals::plan::{plan, violations, ObstacleMode, PlanOptions};

fn worst_segment(
    w: &irsbot::internals::world::World,
    p: &[irsbot::internals::geometry::Vec2],
) -> (f64, f64) {
    // (smallest f along any segment, smallest signed distance to the inflated ellipse)
    let s = w.planner.safety.sqrt();
    let mut f_min = f64::INFINITY;
    let mut d_min = f64::INFINITY;
    for o in &w.obstacles {
        let inflated = o.scaled(s);
        for seg in p.windows(2) {
            f_min = f_min.min(o.segment_min_quad_form(seg[0], seg[1]).1);
            d_min = d_min.min(inflated.segment_signed_distance(seg[0], seg[1]).1);
        }
    }
    (f_min, d_min)
}

#[test]
fn waypoint_only_form_cuts_the_post_and_segment_safe_form_does_not() {
    let w = plan_common::world("worlds/regression/corner_cut.toml");
    let m = plan_common::los_model(&w);
    let ds = w.planner.safety;

    let paper_form = plan(
        &Problem::from_world(&w),
        m,
        &PlanOptions {
            obstacles: ObstacleMode::Waypoints,
            ..PlanOptions::paper()
        },
    );
    assert!(paper_form.feasible(), "{}", paper_form.message);
    // Every waypoint is outside (what the paper's form guarantees) ...
    assert!(violations(
        &Problem::from_world(&w),
        m,
        &paper_form.waypoints,
        ObstacleMode::Waypoints
    )
    .is_empty());
    // ... but a segment goes through the inflated ellipse, deep enough to matter.
    let (f, d) = worst_segment(&w, &paper_form.waypoints);
    assert!(f < ds - 0.1, "waypoint-only plan: min f along segments {f}");
    assert!(d < -0.05, "waypoint-only plan: signed distance {d} m");
    assert!(!violations(
        &Problem::from_world(&w),
        m,
        &paper_form.waypoints,
        ObstacleMode::Segments
    )
    .is_empty());

    let safe = plan(&Problem::from_world(&w), m, &PlanOptions::paper());
    assert!(safe.feasible(), "{}", safe.message);
    for (j, it) in safe.iterations.iter().enumerate() {
        let (f, d) = worst_segment(&w, &it.waypoints);
        assert!(f >= ds * (1.0 - 1e-6), "iterate {j}: min f {f}");
        assert!(d >= -1e-6, "iterate {j}: signed distance {d}");
    }
    // Going around costs energy: the paper's form is cheaper only because it collides.
    assert!(safe.energy_j > paper_form.energy_j);
}

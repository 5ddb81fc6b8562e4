//! The driven path is obstacle-safe by construction (issue 19 item 7): with the default
//! `--obstacles reference`, P4 keeps each blend's control triangle outside the inflated
//! (planning) ellipses, and the blended reference lies inside those triangles and along the
//! straight segments, so the reference the robot tracks stays outside. Sampled at every
//! physics step on every shipped and regression world.
//!
//! Tolerance: the post-solve checks accept f ≥ d_s·(1 − 10⁻⁶) on the triangles and segments
//! ([`CHECK_REL_TOL`]); a point of the reference is a convex combination of the triangle's
//! vertices, so f ≥ d_s·(1 − 10⁻⁶) holds at it up to rounding (10⁻⁹ more asserted).

use irsbot::internals::geometry::Vec2;
use irsbot::internals::plan::{plan, ObstacleMode, PlanOptions, Problem, Promise, CHECK_REL_TOL};
use irsbot::internals::trajectory::Reference;
use irsbot::internals::world::World;

use super::plan_common::world;

const WORLDS: [&str; 7] = [
    "worlds/paper.toml",
    "worlds/paper-calibrated.toml",
    "worlds/shadow.toml",
    "worlds/regression/corner_cut.toml",
    "worlds/regression/corner_cut_disc.toml",
    "worlds/regression/narrow_passage.toml",
    "worlds/regression/through_obstacle.toml",
];

/// The smallest f/d_s of any planning obstacle over the blended reference of `wps`, sampled at
/// every physics step of `w` (∞ without obstacles).
fn min_reference_clearance(w: &World, problem: &Problem, wps: &[Vec2]) -> f64 {
    let reference = Reference::blended(wps, 0, Vec2::zeros(), w.mission.slot_s, w.sim.blend_s);
    let steps = (reference.duration_s() / w.sim.step_s).ceil() as usize;
    let ds = problem.planner.safety;
    (0..=steps)
        .map(|i| reference.at(i as f64 * w.sim.step_s).0)
        .flat_map(|p| {
            problem
                .planning_obstacles
                .iter()
                .map(move |o| o.quad_form(p) / ds)
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn the_blended_reference_stays_outside_every_inflated_obstacle() {
    let mut segments_worst = f64::INFINITY;
    for file in WORLDS {
        let w = world(file);
        assert!(
            w.sim.blend_s > 0.0,
            "{file}: the test needs a blended reference"
        );
        let problem = Problem::from_world(&w);
        let promise = Promise::los_aware_for(&problem);
        let p = plan(&problem, promise, &PlanOptions::default());
        assert!(p.feasible(), "{file}: {}", p.message);
        let f = min_reference_clearance(&w, &problem, &p.waypoints);
        eprintln!("{file}: reference min f/d_s = {f:.6}, {:.1} J", p.energy_j);
        assert!(f >= 1.0 - CHECK_REL_TOL - 1e-9, "{file}: f/d_s = {f}");
        // The segment-safe form alone, for contrast: its reference may cut a corner in.
        let opts = PlanOptions {
            obstacles: ObstacleMode::Segments,
            ..PlanOptions::default()
        };
        let q = plan(&problem, promise, &opts);
        if q.feasible() {
            segments_worst =
                segments_worst.min(min_reference_clearance(&w, &problem, &q.waypoints));
        }
    }
    eprintln!("segments only: worst reference f/d_s = {segments_worst:.6}");
    assert!(
        segments_worst < 1.0 - 1e-3,
        "the segment-safe form kept every reference outside too ({segments_worst}): the test \
         would not tell the forms apart"
    );
}

//! What Algorithm 1 measures on a path beside P4: the link distances, the fading block of a
//! sample and the chance value E A − z·σ_A of [`crate::plan::chance`]. P4 itself is built and
//! solved in [`super::p4`] (re-exported here).

use super::chance::Chance;
use super::promise::{Promise, Sample};
use super::Problem;
use crate::geometry::Vec2;

pub use super::p4::{
    obstacle_half_plane, solve_p4, solve_p4_with, P4Solution, SHADOW_MARGIN_CONE, SHADOW_MARGIN_M,
};

/// Distances (d_i, d_a) of a robot antenna at `q` to the IRS and the AP (3D, m).
pub fn link_distances(problem: &Problem, q: Vec2) -> (f64, f64) {
    let z = problem.robot.antenna_height_m;
    (
        problem.irs.site.distance_m(q, z),
        problem.access_point.site.distance_m(q, z),
    )
}

/// The fading block of a sample: the slot it lies in (the last waypoint, at t = K·Δt, opens
/// block K, as in the simulation).
pub fn sample_block(s: &Sample) -> usize {
    if s.tau < 1.0 {
        s.seg
    } else {
        s.seg + 1
    }
}

/// The chance constraint's per-sample data (block, ω, model, d_i, d_a).
pub(super) fn chance_args<'a>(
    problem: &Problem,
    promise: &'a Promise,
    samples: &[Sample],
    classes: &[crate::radio::LosState],
) -> Vec<(usize, f64, &'a crate::rate_model::SnrModel, f64, f64)> {
    let n = samples.len();
    samples
        .iter()
        .zip(classes)
        .enumerate()
        .map(|(i, (s, &los))| {
            let (di, da) = link_distances(problem, s.p);
            (
                sample_block(s),
                promise.average.raw_weight(i, n),
                promise.model_for(los),
                di,
                da,
            )
        })
        .collect()
}

/// The chance-constrained average of a path, (E A − z·σ_A) over the pool of `chance`
/// ([`crate::plan::chance`]; bit/s): the path meets `--qos-confidence` when it is ≥ r_min.
pub fn chance_rate_bps(
    problem: &Problem,
    promise: &Promise,
    chance: &Chance,
    waypoints: &[Vec2],
) -> f64 {
    let samples = promise.samples(waypoints);
    let classes: Vec<crate::radio::LosState> = samples
        .iter()
        .map(|s| {
            if promise.is_los_aware() {
                problem.env.los(s.p)
            } else {
                crate::radio::LosState {
                    ap: true,
                    irs: true,
                }
            }
        })
        .collect();
    let args = chance_args(problem, promise, &samples, &classes);
    let (mean, sigma) = chance.moments(&args);
    (mean - chance.z * sigma) / (samples.len().max(2) - 1) as f64
}

/// The mean and the standard deviation over fading of a path's episode average A by the
/// chance model of `chance`'s pool ([`crate::plan::chance`]; bit/s each), on the nodes of
/// [`super::promise::integration_nodes`] (each with its own class, block and weight): the
/// chance model of the time integral.
pub fn chance_moments_nodes_bps(
    problem: &Problem,
    promise: &Promise,
    chance: &Chance,
    nodes: &[super::promise::IntegrationNode],
) -> (f64, f64) {
    let args: Vec<(usize, f64, &crate::rate_model::SnrModel, f64, f64)> = nodes
        .iter()
        .map(|n| {
            let (di, da) = link_distances(problem, n.p);
            (n.block, n.weight, promise.model_for(n.los), di, da)
        })
        .collect();
    let d: f64 = nodes.iter().map(|n| n.weight).sum();
    let (mean, sigma) = chance.moments(&args);
    (mean / d, sigma / d)
}

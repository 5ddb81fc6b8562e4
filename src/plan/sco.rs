//! What Algorithm 1 measures on a path beside P4: the link distances, the fading block of a
//! sample and the chance value E A − z·σ_A of [`crate::plan::chance`]. P4 itself is built and
//! solved in `plan/p4/` (its entry points re-exported here: [`solve_p4`], [`solve_p4_step`]).

use super::chance::{Chance, ChanceAt};
use super::promise::{Promise, Sample};
use super::Problem;
use crate::geometry::Vec2;

pub use super::p4::{
    obstacle_half_plane, solve_p4, solve_p4_step, solve_p4_step_until, P4Solution, Step,
    SHADOW_MARGIN_CONE, SHADOW_MARGIN_M,
};

/// Distances (d_i, d_a) of a robot antenna at `q` to the IRS and the AP (3D, m).
pub fn link_distances(problem: &Problem, q: Vec2) -> (f64, f64) {
    let z = problem.robot.antenna_height_m;
    (
        problem.irs.site.distance_m(q, z),
        problem.access_point.site.distance_m(q, z),
    )
}

/// The fading block of a sample with one block per slot: the slot it lies in (the last
/// waypoint, at t = K·Δt, opens block K). The paper model's Monte Carlo estimate
/// (`qos::estimate`) still assigns its samples so; the chance rows use `chance_args`, which
/// assigns them to the simulation's blocks.
pub fn sample_block(s: &Sample) -> usize {
    if s.tau < 1.0 {
        s.seg
    } else {
        s.seg + 1
    }
}

/// One term of the chance constraint: (fading block, weight ω, model, d_i, d_a).
pub type ChanceTerm<'a> = (usize, f64, &'a crate::rate_model::SnrModel, f64, f64);

/// The chance constraint's per-sample data, in the fading blocks the simulation draws
/// ([`Problem::fading_blocks`]): one term (block, ω, model, d_i, d_a) per sample, or two for a
/// sample on a block boundary, its trapezoid weight halved between the blocks on its two
/// sides (the path's last sample wholly in the last sub-interval's block), as
/// [`super::promise::integration_nodes`] assigns its nodes. Returns the terms in time order
/// (so sorted by block) and, per term, the index of its sample.
pub(super) fn chance_args<'a>(
    problem: &Problem,
    promise: &'a Promise,
    samples: &[Sample],
    classes: &[crate::radio::LosState],
) -> (Vec<ChanceTerm<'a>>, Vec<usize>) {
    let n = samples.len();
    let sides = problem.fading_blocks().sides(samples);
    let mut terms = Vec::with_capacity(n + n / 2);
    let mut owners = Vec::with_capacity(n + n / 2);
    for (i, (s, &los)) in samples.iter().zip(classes).enumerate() {
        let (di, da) = link_distances(problem, s.p);
        let w = promise.average.raw_weight(i, n);
        let model = promise.model_for(los);
        let (lb, rb) = sides[i];
        if lb == rb {
            terms.push((rb, w, model, di, da));
            owners.push(i);
        } else {
            terms.push((lb, 0.5 * w, model, di, da));
            terms.push((rb, 0.5 * w, model, di, da));
            owners.extend([i, i]);
        }
    }
    (terms, owners)
}

/// The samples of `waypoints` by `promise` and each sample's LOS class (both sites clear for
/// a LOS-blind promise): what the chance terms of [`chance_args`] are built on.
fn classified_samples(
    problem: &Problem,
    promise: &Promise,
    waypoints: &[Vec2],
) -> (Vec<Sample>, Vec<crate::radio::LosState>) {
    let samples = promise.samples(waypoints);
    let classes = samples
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
    (samples, classes)
}

/// The chance-constrained average of a path, (E A − z·σ_A) over the pool of `chance`
/// ([`crate::plan::chance`]; bit/s): the path meets `--qos-confidence` when it is ≥ r_min.
pub fn chance_rate_bps(
    problem: &Problem,
    promise: &Promise,
    chance: &Chance,
    waypoints: &[Vec2],
) -> f64 {
    let (samples, classes) = classified_samples(problem, promise, waypoints);
    let (args, _) = chance_args(problem, promise, &samples, &classes);
    let (mean, sigma) = chance.moments(&args);
    (mean - chance.z * sigma) / (samples.len().max(2) - 1) as f64
}

/// [`chance_rate_bps`] with the gradient P4 linearises on ([`ChanceAt`]): the same value bit
/// for bit ([`Chance::moments`] and [`Chance::evaluate`] share their arithmetic), at the cost
/// of one evaluation with derivatives.
pub(super) fn chance_at(
    problem: &Problem,
    promise: &Promise,
    chance: &Chance,
    waypoints: &[Vec2],
) -> ChanceAt {
    let (samples, classes) = classified_samples(problem, promise, waypoints);
    let (args, _) = chance_args(problem, promise, &samples, &classes);
    let (g, grad) = chance.evaluate(&args);
    ChanceAt {
        waypoints: waypoints.to_vec(),
        g,
        grad,
        rate_bps: g / (samples.len().max(2) - 1) as f64,
    }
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
    let args = node_terms(problem, promise, nodes);
    let d: f64 = nodes.iter().map(|n| n.weight).sum();
    let (mean, sigma) = chance.moments(&args);
    (mean / d, sigma / d)
}

/// The chance terms (block, ω, model, d_i, d_a) of the nodes of
/// [`super::promise::integration_nodes`].
fn node_terms<'a>(
    problem: &Problem,
    promise: &'a Promise,
    nodes: &[super::promise::IntegrationNode],
) -> Vec<ChanceTerm<'a>> {
    nodes
        .iter()
        .map(|n| {
            let (di, da) = link_distances(problem, n.p);
            (n.block, n.weight, promise.model_for(n.los), di, da)
        })
        .collect()
}

/// The empirical tail of a path's time average on the nodes of
/// [`super::promise::integration_nodes`] ([`super::chance::ChanceTail::Empirical`]): of
/// `episodes` episodes, each fading block's draw picked uniformly from `chance`'s pool (seeded
/// with `seed`), how many average at least r_min.
pub fn chance_empirical_successes_nodes(
    problem: &Problem,
    promise: &Promise,
    chance: &Chance,
    nodes: &[super::promise::IntegrationNode],
    episodes: usize,
    seed: u64,
) -> usize {
    let args = node_terms(problem, promise, nodes);
    let d: f64 = nodes.iter().map(|n| n.weight).sum();
    chance.empirical_successes(&args, d * problem.mission.rate_min_bps, episodes, seed)
}

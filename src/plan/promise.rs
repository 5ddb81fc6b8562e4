//! What the planner promises: a rate model and the average its QoS constraint bounds.
//!
//! A [`Promise`] turns waypoints q_0..q_K into the number con_Rate compares with r_min:
//!
//! - the **samples**: each segment q_{k−1}→q_k is sampled at τ = 0, 1/S, …, (S−1)/S, plus q_K,
//!   so K·S + 1 points equally spaced in time along straight segments travelled at constant
//!   speed (S = `subsamples`; S = 1 gives the K+1 waypoints of the paper);
//! - the **model** of each sample: the fitted LOS-blind model ([`RateModel::Fitted`], the
//!   paper's), or the model of the sample's own LOS class, decided by the exact 3D LOS test
//!   ([`RateModel::Classes`]; with the exact coefficients this *is* the exact map rate);
//! - the **average** ([`Averaging`]): the paper's Σ/K over K+1 samples, or the trapezoid rule
//!   of the time average.
//!
//! The paper is `Promise::paper(fitted)`: fitted model, paper average, S = 1. The LOS-aware
//! default is `Promise::los_aware(env)`: exact class models, trapezoid, S = 8; a problem's
//! (`Promise::los_aware_for`) has S = 8 per second of slot, rounded up, at most 8
//! ([`los_aware_subsamples`]).
//!
//! **The path sampled.** With a [`Blend`] ([`Promise::on_reference`]) the samples lie on the
//! path the simulated robot is told to drive, the velocity-blended reference of
//! [`crate::trajectory::Reference::blended`], at the same instants: near each slot boundary it cuts
//! the corner, and the first and last segments are driven faster to ramp from the start
//! velocity and down to rest. Each sample is still an affine function of at most four
//! waypoints (and the start velocity), so P4's rows keep their form. Without one they lie on
//! the straight segments at constant speed (the paper's path).

use serde::Serialize;

use super::Problem;
use crate::geometry::Vec2;
use crate::radio::{LosState, RadioEnv};
use crate::rate_model::SnrModel;
use crate::rate_model::{exact_class_models, Averaging, ClassModels, RateModelKind};
pub use crate::trajectory::Blend;

/// Sub-intervals per segment of the LOS-aware promise (DESIGN §7: the promise tracks the time
/// integral the simulation measures; how far it falls below it with 4, 6 and 8 is measured in
/// docs/planner.md §5). P4's size, and the SCO's time, grow linearly with it.
pub const LOS_AWARE_SUBSAMPLES: usize = 8;

/// Sub-intervals per segment used to estimate the time integral of the exact-map rate along a
/// path (reports only).
pub const INTEGRAL_SUBSAMPLES: usize = 64;

/// The rate model of a promise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RateModel {
    /// One LOS-blind eq. snr_max_est (the paper's fit).
    Fitted(SnrModel),
    /// One eq. snr_max_est per LOS class.
    Classes(ClassModels),
}

/// A rate model, an average and a sampling of the segments (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Promise {
    /// The model.
    pub model: RateModel,
    /// The average.
    pub average: Averaging,
    /// Sub-intervals per segment S (≥ 1).
    pub subsamples: usize,
    /// The reference's velocity blend, when the samples follow it (module docs).
    #[serde(skip)]
    pub blend: Option<Blend>,
}

/// One sample of a path: the point Σ c·q_k + c_v·v₀ at time (seg + τ)·Δt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The slot the sample's time lies in (its segment, for straight segments).
    pub seg: usize,
    /// The fraction τ ∈ [0, 1] of the slot (along the segment, for straight segments).
    pub tau: f64,
    /// The point (m).
    pub p: Vec2,
    /// (k, c): the point's coefficients on the waypoints (the first `terms_used` of them;
    /// [`Sample::weights`]).
    pub waypoint_terms: [(usize, f64); 4],
    /// Entries used in `waypoint_terms`.
    pub terms_used: usize,
    /// The coefficient c_v of the start velocity.
    pub v0_coefficient: f64,
}

impl Sample {
    /// The used (k, c) pairs.
    pub fn weights(&self) -> &[(usize, f64)] {
        &self.waypoint_terms[..self.terms_used]
    }
}

impl Promise {
    /// The paper's promise: `fitted`, eq. avg_rate as written, the waypoints only.
    pub fn paper(fitted: SnrModel) -> Promise {
        Promise {
            model: RateModel::Fitted(fitted),
            average: Averaging::Paper,
            subsamples: 1,
            blend: None,
        }
    }

    /// The LOS-aware promise: the exact model of each LOS class of `env` (DESIGN §6.1), the
    /// trapezoid average, [`LOS_AWARE_SUBSAMPLES`] sub-intervals per segment.
    pub fn los_aware(env: &RadioEnv) -> Promise {
        Promise {
            model: RateModel::Classes(exact_class_models(env)),
            average: Averaging::Trapezoid,
            subsamples: LOS_AWARE_SUBSAMPLES,
            blend: None,
        }
    }

    /// The LOS-aware promise of `problem`, its samples on the reference the robot tracks
    /// (the blended one unless `sim.blend_s` is 0), [`los_aware_subsamples`] of its slot
    /// length per segment.
    pub fn los_aware_for(problem: &Problem) -> Promise {
        Promise {
            subsamples: los_aware_subsamples(problem.mission.slot_s),
            ..Promise::los_aware(&problem.env)
        }
        .on_reference(problem.reference_blend)
    }

    /// The same promise with its samples on the blended reference of `blend` (module docs);
    /// `None` keeps the straight segments.
    pub fn on_reference(self, blend: Option<Blend>) -> Promise {
        Promise { blend, ..self }
    }

    /// The same promise from start velocity `v0` (a replan from a moving robot).
    pub fn with_start_velocity(self, v0: Vec2) -> Promise {
        Promise {
            blend: self.blend.map(|b| Blend { v0, ..b }),
            ..self
        }
    }

    /// The kind of model.
    pub fn kind(&self) -> RateModelKind {
        match self.model {
            RateModel::Fitted(_) => RateModelKind::Paper,
            RateModel::Classes(_) => RateModelKind::LosAware,
        }
    }

    /// True when the model depends on the LOS class.
    pub fn is_los_aware(&self) -> bool {
        matches!(self.model, RateModel::Classes(_))
    }

    /// The samples of `waypoints` (module docs): K·S + 1 points, in time order.
    pub fn samples(&self, waypoints: &[Vec2]) -> Vec<Sample> {
        sample_path(waypoints, self.subsamples, self.blend.as_ref())
    }

    /// The model in force at `q` with LOS state `los` (ignored by a fitted model).
    pub fn model_for(&self, los: LosState) -> &SnrModel {
        match &self.model {
            RateModel::Fitted(m) => m,
            RateModel::Classes(c) => c.of(los),
        }
    }

    /// The model in force at `q` (the exact LOS test decides the class of a LOS-aware model).
    pub fn model_at(&self, problem: &Problem, q: Vec2) -> &SnrModel {
        match &self.model {
            RateModel::Fitted(m) => m,
            RateModel::Classes(c) => c.of(problem.env.los(q)),
        }
    }

    /// The promised rate at `q` (bit/s).
    pub fn rate_bps(&self, problem: &Problem, q: Vec2) -> f64 {
        let (di, da) = super::sco::link_distances(problem, q);
        self.model_at(problem, q).rate_bps(di, da)
    }

    /// The rate of each graph node by this promise's model (the initial paths' node rates).
    pub fn node_rates(&self, problem: &Problem, nodes: &[Vec2]) -> Vec<f64> {
        match &self.model {
            RateModel::Fitted(m) => nodes
                .iter()
                .map(|&q| {
                    let (di, da) = super::sco::link_distances(problem, q);
                    m.rate_bps(di, da)
                })
                .collect(),
            RateModel::Classes(_) => super::node_map_rates(problem, nodes),
        }
    }

    /// A short description for reports: `paper (fitted, paper average)`, …
    pub fn describe(&self) -> String {
        format!(
            "{} ({} average, {} sample(s) per segment{})",
            self.kind().name(),
            self.average.name(),
            self.subsamples,
            if self.blend.is_some() {
                ", on the blended reference"
            } else {
                ""
            }
        )
    }
}

/// The samples of `waypoints` with `s` sub-intervals per segment on straight segments (K·s + 1
/// points; one point for one waypoint, none for none).
pub fn samples_of(waypoints: &[Vec2], s: usize) -> Vec<Sample> {
    sample_path(waypoints, s, None)
}

/// The samples of `waypoints` with `s` sub-intervals per slot, on the blended reference of
/// `blend` or on straight segments.
pub fn sample_path(waypoints: &[Vec2], s: usize, blend: Option<&Blend>) -> Vec<Sample> {
    let s = s.max(1);
    if waypoints.len() < 2 {
        return waypoints
            .iter()
            .map(|&p| Sample {
                seg: 0,
                tau: 0.0,
                p,
                waypoint_terms: [(0, 1.0); 4],
                terms_used: 1,
                v0_coefficient: 0.0,
            })
            .collect();
    }
    let k = waypoints.len() - 1;
    (0..=k * s)
        .map(|i| {
            let seg = (i / s).min(k - 1);
            let j = i - seg * s;
            sample_at(waypoints, seg, j as f64 / s as f64, blend)
        })
        .collect()
}

/// The sample of the path at fraction `tau` ∈ [0, 1] of slot `seg` (at least two waypoints):
/// on the segment q_seg → q_seg+1, or on the blended reference at t = (seg + τ)·Δt.
pub fn sample_at(waypoints: &[Vec2], seg: usize, tau: f64, blend: Option<&Blend>) -> Sample {
    let k = waypoints.len() - 1;
    match blend {
        None => {
            let (a, b) = (waypoints[seg], waypoints[seg + 1]);
            let mut w = [(0, 0.0); 4];
            let mut n = 0;
            for (kk, c) in [(seg, 1.0 - tau), (seg + 1, tau)] {
                if c != 0.0 {
                    w[n] = (kk, c);
                    n += 1;
                }
            }
            Sample {
                seg,
                tau,
                p: a * (1.0 - tau) + b * tau,
                waypoint_terms: w,
                terms_used: n,
                v0_coefficient: 0.0,
            }
        }
        Some(bl) => {
            let t = (seg as f64 + tau) * bl.slot_s;
            let l = bl.point_at(k, t);
            let p = l
                .waypoint_terms()
                .iter()
                .fold(bl.v0 * l.v0_coefficient(), |acc, &(kk, c)| {
                    acc + waypoints[kk] * c
                });
            Sample {
                seg,
                tau,
                p,
                waypoint_terms: l.terms_array(),
                terms_used: l.waypoint_terms().len(),
                v0_coefficient: l.v0_coefficient(),
            }
        }
    }
}

/// The fading blocks of a problem's slots (DESIGN §10): blocks of `coherence_s` from the
/// episode's start, the problem's slot 0 at `origin_s`, with the rule the simulation draws by
/// ([`crate::radio::fading_block`]). A sub-interval of a path's samples lies in the block its
/// start time is in (one that straddles a block boundary, when the coherence is not a whole
/// number of sub-intervals, counts wholly in the earlier block).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FadingBlocks {
    /// The episode time of slot 0's start (s).
    pub origin_s: f64,
    /// Δt (s).
    pub slot_s: f64,
    /// `radio.coherence_s` (s).
    pub coherence_s: f64,
}

impl FadingBlocks {
    /// The block of the time at fraction `tau` of slot `seg`.
    pub fn at(&self, seg: usize, tau: f64) -> usize {
        crate::radio::fading_block(
            self.origin_s + (seg as f64 + tau) * self.slot_s,
            self.coherence_s,
        )
    }

    /// The block of the sub-interval that starts at sample `s`.
    pub fn of_interval_from(&self, s: &Sample) -> usize {
        self.at(s.seg, s.tau)
    }

    /// Per sample of a path (in time order), the blocks of the sub-intervals on its left and
    /// on its right (the first sample has none on its left and takes its right one's, the last
    /// none on its right and takes its left one's): a sample whose two differ sits on a block
    /// boundary, and half of its trapezoid weight belongs to each.
    pub fn sides(&self, samples: &[Sample]) -> Vec<(usize, usize)> {
        let n = samples.len();
        let starts: Vec<usize> = samples.iter().map(|s| self.of_interval_from(s)).collect();
        (0..n)
            .map(|i| {
                let right = if i + 1 < n {
                    starts[i]
                } else {
                    starts[i.saturating_sub(1)]
                };
                let left = if i > 0 { starts[i - 1] } else { right };
                (left, right)
            })
            .collect()
    }
}

/// A node of [`integration_nodes`]: a point of the path, its LOS class, its fading block (the
/// slot its time lies in) and its weight in the time average.
#[derive(Debug, Clone, Copy)]
pub struct IntegrationNode {
    /// The point (m).
    pub p: Vec2,
    /// The LOS class the rate is taken in (at a class change, each side's).
    pub los: LosState,
    /// The fading block of the sub-interval its weight comes from ([`FadingBlocks`]; a point
    /// on a block boundary is two nodes, one per side).
    pub block: usize,
    /// Weight (in units of one sub-interval; the weights sum to K·s).
    pub weight: f64,
}

/// Nodes of the time average (1/(K·Δt))·∫ r dt along the path the promise samples, `s`
/// sub-intervals per slot, that see every LOS class change: the trapezoid rule on each
/// sub-interval whose two ends share a class, and where they do not, the change located by
/// bisection (to 2⁻³⁰ of the sub-interval) and each side's trapezoid closed at it with that
/// side's class. A plan optimised at a few samples per slot grazes shadows between them, which
/// a plain trapezoid misses (docs/planner.md compares the two). Σ weight·r / (K·s) is the
/// average. Each node's block is that of the sub-interval its weight comes from, in the
/// fading blocks `blocks` the simulation draws. (Two class changes inside one sub-interval
/// count as none, or as one.)
pub fn integration_nodes(
    env: &RadioEnv,
    waypoints: &[Vec2],
    s: usize,
    blend: Option<&Blend>,
    blocks: FadingBlocks,
) -> Vec<IntegrationNode> {
    let s = s.max(1);
    let samples = sample_path(waypoints, s, blend);
    let classes: Vec<LosState> = samples.iter().map(|x| env.los(x.p)).collect();
    let n = samples.len();
    // Sub-interval (i, i + 1) lies in slot samples[i].seg (every sample but the last has
    // τ < 1), and its fading block is the block of its start time: the weight a sample gets
    // from the interval on its left and from the one on its right are kept apart, so that a
    // sample on a block boundary counts each half in its own side's block (as the simulation
    // integrates), and the path's last point in the last sub-interval's.
    let sides = blocks.sides(&samples);
    let mut left = vec![0.5; n];
    let mut right = vec![0.5; n];
    if n > 0 {
        left[0] = 0.0;
        right[n - 1] = 0.0;
    }
    // Per sub-interval (i, i + 1) with a class change: the two nodes at the change.
    let mut changes: Vec<(usize, [IntegrationNode; 2])> = Vec::new();
    for i in 0..n.saturating_sub(1) {
        if classes[i + 1] == classes[i] {
            continue;
        }
        let (x, next) = (&samples[i], &samples[i + 1]);
        let (seg, t0) = (x.seg, x.tau);
        let t1 = if next.seg == seg { next.tau } else { 1.0 };
        let (mut lo, mut hi) = (t0, t1);
        for _ in 0..30 {
            let mid = 0.5 * (lo + hi);
            if env.los(sample_at(waypoints, seg, mid, blend).p) == classes[i] {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let tc = 0.5 * (lo + hi);
        let pc = sample_at(waypoints, seg, tc, blend).p;
        // The trapezoid ½(r_i + r_i+1) of the sub-interval becomes, with the change at
        // fraction f of it, ½f(r_i + r_c,i) + ½(1 − f)(r_c,i+1 + r_i+1).
        let f = ((tc - t0) / (t1 - t0)).clamp(0.0, 1.0);
        right[i] = 0.5 * f;
        left[i + 1] = 0.5 * (1.0 - f);
        let at = |los: LosState, w: f64| IntegrationNode {
            p: pc,
            los,
            block: sides[i].1,
            weight: w,
        };
        changes.push((
            i,
            [at(classes[i], 0.5 * f), at(classes[i + 1], 0.5 * (1.0 - f))],
        ));
    }
    let mut out = Vec::with_capacity(2 * n + 2 * changes.len());
    let mut next_change = changes.iter().peekable();
    for (i, x) in samples.iter().enumerate() {
        let node = |block: usize, weight: f64| IntegrationNode {
            p: x.p,
            los: classes[i],
            block,
            weight,
        };
        let (lb, rb) = sides[i];
        if lb == rb {
            out.push(node(rb, left[i] + right[i]));
        } else {
            out.push(node(lb, left[i]));
            out.push(node(rb, right[i]));
        }
        while let Some((_, nodes)) = next_change.next_if(|(k, _)| *k == i) {
            out.extend_from_slice(nodes);
        }
    }
    out.retain(|nd| nd.weight != 0.0);
    out
}

/// Sub-intervals per slot of the LOS-aware promise for slots of `slot_s` seconds:
/// [`LOS_AWARE_SUBSAMPLES`] per second of slot, rounded up, between 1 and
/// [`LOS_AWARE_SUBSAMPLES`]: 8 for the 1 s slots of the shipped worlds, 3 at 0.3 s, 1 at 0.1 s.
pub fn los_aware_subsamples(slot_s: f64) -> usize {
    let per_second = LOS_AWARE_SUBSAMPLES as f64;
    ((per_second * slot_s).ceil() as usize).clamp(1, LOS_AWARE_SUBSAMPLES)
}

#[cfg(test)]
mod tests {
    use super::los_aware_subsamples;

    #[test]
    fn sub_samples_are_eight_per_second_of_slot_rounded_up_between_one_and_eight() {
        for (slot_s, s) in [(1.0, 8), (2.0, 8), (0.5, 4), (0.3, 3), (0.1, 1), (0.01, 1)] {
            assert_eq!(los_aware_subsamples(slot_s), s, "slot {slot_s} s");
        }
    }
}

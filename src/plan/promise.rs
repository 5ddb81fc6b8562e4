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
//! default is `Promise::los_aware(env)`: exact class models, trapezoid, S = 8.

use serde::Serialize;

use super::Problem;
use crate::fit::SnrModel;
use crate::geometry::Vec2;
use crate::radio::{LosState, RadioEnv};
use crate::rate_model::{exact_class_models, Averaging, ClassModels, RateModelKind};

/// Sub-intervals per segment of the LOS-aware promise (DESIGN §7: the promise tracks the time
/// integral the simulation measures). Measured on both paper worlds (M ∈ {0, 64}, r_min ∈
/// {1.5, 2.0, 2.3}): the 64-point time integral of the plan is 1.3–2.0% below the promise with
/// 4, 0.5–1.3% with 6 and 0.2–0.9% with 8 sub-intervals; SCO time grows about linearly.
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
}

/// One sample of a path: the point (1 − τ)·q_seg + τ·q_{seg+1}.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The segment's first waypoint index.
    pub seg: usize,
    /// The fraction τ ∈ [0, 1] along the segment.
    pub tau: f64,
    /// The point (m).
    pub p: Vec2,
}

impl Promise {
    /// The paper's promise: `fitted`, eq. avg_rate as written, the waypoints only.
    pub fn paper(fitted: SnrModel) -> Promise {
        Promise {
            model: RateModel::Fitted(fitted),
            average: Averaging::Paper,
            subsamples: 1,
        }
    }

    /// The LOS-aware promise: the exact model of each LOS class of `env` (DESIGN §6.1), the
    /// trapezoid average, [`LOS_AWARE_SUBSAMPLES`] sub-intervals per segment.
    pub fn los_aware(env: &RadioEnv) -> Promise {
        Promise {
            model: RateModel::Classes(exact_class_models(env)),
            average: Averaging::Trapezoid,
            subsamples: LOS_AWARE_SUBSAMPLES,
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
        samples_of(waypoints, self.subsamples)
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

    /// The promised average rate of a path (bit/s): the average of the sample rates.
    pub fn average_rate_bps(&self, problem: &Problem, waypoints: &[Vec2]) -> f64 {
        let r: Vec<f64> = self
            .samples(waypoints)
            .iter()
            .map(|s| self.rate_bps(problem, s.p))
            .collect();
        self.average.average(&r)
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
            "{} ({} average, {} sample(s) per segment)",
            self.kind().name(),
            self.average.name(),
            self.subsamples
        )
    }
}

/// The samples of `waypoints` with `s` sub-intervals per segment (K·s + 1 points; one point
/// for one waypoint, none for none).
pub fn samples_of(waypoints: &[Vec2], s: usize) -> Vec<Sample> {
    let s = s.max(1);
    if waypoints.len() < 2 {
        return waypoints
            .iter()
            .map(|&p| Sample {
                seg: 0,
                tau: 0.0,
                p,
            })
            .collect();
    }
    let k = waypoints.len() - 1;
    (0..=k * s)
        .map(|i| {
            let seg = (i / s).min(k - 1);
            let j = i - seg * s;
            let tau = j as f64 / s as f64;
            let (a, b) = (waypoints[seg], waypoints[seg + 1]);
            Sample {
                seg,
                tau,
                p: a * (1.0 - tau) + b * tau,
            }
        })
        .collect()
}

/// The trapezoid time average of the exact mean-map rate along a path travelled at constant
/// speed per segment, with `s` sub-intervals per segment (bit/s). With
/// [`INTEGRAL_SUBSAMPLES`] it estimates (1/(KΔt))·∫ r dt along the planned path.
pub fn map_time_average_bps(env: &RadioEnv, waypoints: &[Vec2], s: usize) -> f64 {
    let r: Vec<f64> = samples_of(waypoints, s)
        .iter()
        .map(|x| env.mean_map_rate_bps(x.p))
        .collect();
    Averaging::Trapezoid.average(&r)
}

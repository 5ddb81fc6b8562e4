//! QoS that holds in realised episodes: what the final plan must keep beyond the
//! planner's own promise, and how [`plan_with_qos`] makes it keep it.
//!
//! The planner promises r̄* ≥ r_min by its promise's rate model ([`crate::plan::Promise`]: by
//! default the exact model of each LOS class, DESIGN §6.1; the paper's one LOS-blind fitted
//! model with `--rate-model paper`). A model's rate is a rate of the *mean* SNR,
//! B·log2(1 + E\[SNR*\]), while a realised episode averages B·log2(1 + SNR*) over fresh fading
//! each slot, whose mean is smaller (Jensen). Beside the paper's behaviour ([`QosMode::Model`]
//! without a confidence, the default: exactly [`crate::plan::plan`]) there are two targets:
//!
//! - [`QosMode::Map`]: r_min on the exact map of the mean *rate*,
//!   (1/K)·Σ_k E[B·log2(1 + SNR*(q_k))] (the time average along the planned segments of the
//!   per-point mean rate; exact LOS per point).
//! - [`QosOptions::confidence`] = P: r_min met in at least a fraction P of episodes.
//!   With the LOS-aware promise the plan carries a chance constraint (`chance`); with the
//!   paper's promise the margin bisection tunes the plan on a Monte Carlo estimate over the
//!   search's pool along the planned segments. Either plan is then verified on independent
//!   draws along the path the robot drives (`verify`), and the QoS holds only when the
//!   one-sided 95% Clopper–Pearson bound of the verification reaches P.
//!
//! Where no chance constraint is used, [`crate::plan::plan`] is wrapped without change: the
//! planner's internal target is raised to r_min + δ, and the margin δ is found by bisection
//! (`margin`).
//!
//! The expectation over fading uses a fixed, seeded pool of
//! [`FadingStats`](crate::radio::FadingStats) draws (common random numbers: the estimate is a
//! deterministic, smooth function of the path). SNR* depends on the fading only through
//! ‖h̃_r‖₁, |b̃ᵀh̃_d| and ‖h̃_d‖², so one pool serves every waypoint; the standard error of the
//! mean rate at one point is σ_r/√draws ([`RadioEnv::pool_mean_rate_bps`](crate::radio::RadioEnv::pool_mean_rate_bps) reports it).
//!
//! - `estimate`: the estimators over a pool (mean rate, success fraction, time average);
//! - `margin`: [`plan_with_qos`] and the margin bisection;
//! - `verify`: the calibration ([`planning_confidence`], [`verified_confidence`]) and the
//!   verification ([`verify_chance`]) of a chance-constrained plan;
//! - `chance`: the chance-constrained plan and its re-solves for the time integral.

mod ahead;
mod chance;
mod estimate;
mod margin;
mod raise;
mod verify;

use serde::Serialize;

use crate::plan::{Plan, PlanStatus};
use crate::stats::Confidence;

pub use ahead::{verification_blocks, DrawsAhead, MAX_DRAWS_AHEAD};
pub use chance::INTEGRAL_ROUNDS;
pub use estimate::{mean_rate_like_promise_bps, success_fraction, ESTIMATE_SUBSAMPLES};
pub use margin::plan_with_qos;
pub use raise::{raise_for_time_integral, tail_resolution_z, RaiseRounds, Raised};
pub use verify::{
    check_certifiable, planning_confidence, verified_confidence, verify_chance,
    verify_chance_ahead, verify_subsamples, ChanceVerification, Uncertifiable, BOUND_LEVEL,
    VERIFY_POWER, VERIFY_SEED, VERIFY_SUBSAMPLES, VERIFY_TRIALS,
};

/// Which promise the final plan must keep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QosMode {
    /// The paper's: r_min by the planner's own promise (its rate model, `--rate-model`).
    #[default]
    Model,
    /// r_min on the exact map of the mean rate E[B·log2(1 + SNR*)].
    Map,
}

/// QoS options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QosOptions {
    /// The promise of the final plan.
    pub mode: QosMode,
    /// If set: also require that a fraction ≥ P of episodes meets r_min.
    pub confidence: Option<Confidence>,
    /// Size of the fading pool (default 4096).
    pub draws: usize,
    /// Monte Carlo episodes for the confidence estimate (default 4000).
    pub episodes: usize,
    /// Trials of the verification that judges a confidence's plan on independent draws
    /// (`--qos-trials`, default [`VERIFY_TRIALS`]); a P they cannot certify is refused
    /// ([`QosOptions::check`]).
    pub trials: usize,
    /// Seed of the pool and of the Monte Carlo episodes (independent of the episode seeds).
    pub seed: u64,
    /// Bisection stops when the bracket on δ is narrower than this (bit/s; default 5 Mbit/s).
    pub tolerance_bps: f64,
}

impl Default for QosOptions {
    fn default() -> Self {
        QosOptions {
            mode: QosMode::Model,
            confidence: None,
            draws: 4096,
            episodes: 4000,
            trials: VERIFY_TRIALS,
            seed: 0x9e37_79b9,
            tolerance_bps: 5e6,
        }
    }
}

impl QosOptions {
    /// True for the paper's behaviour (no margin search).
    pub fn is_model(&self) -> bool {
        self.mode == QosMode::Model && self.confidence.is_none()
    }

    /// Ok unless the confidence asked is one that [`QosOptions::trials`] verification trials
    /// cannot certify by a one-sided 95% Clopper–Pearson bound ([`check_certifiable`]).
    pub fn check(&self) -> Result<(), Uncertifiable> {
        match self.confidence {
            Some(p) => check_certifiable(p.get(), self.trials),
            None => Ok(()),
        }
    }

    /// A short name (`model`, `map`, `model+p0.9`, `map+p0.95`).
    pub fn name(&self) -> String {
        let m = match self.mode {
            QosMode::Model => "model",
            QosMode::Map => "map",
        };
        match self.confidence {
            Some(p) => format!("{m}+p{p}"),
            None => m.to_string(),
        }
    }
}

/// A plan with its QoS margin.
#[derive(Debug, Clone, Serialize)]
pub struct QosPlan {
    /// The plan (planned with target r_min + margin). When no margin meets the QoS it is
    /// marked infeasible (status `infeasible`), with the closest plan's waypoints kept.
    pub plan: Plan,
    /// The QoS options' name.
    pub qos: String,
    /// δ (bit/s).
    pub margin_bps: f64,
    /// The planner's internal target r_min + δ (bit/s).
    pub target_bps: f64,
    /// (1/K)·Σ E[B·log2(1 + SNR*)] at the final waypoints (bit/s).
    pub mean_rate_bps: f64,
    /// [`mean_rate_like_promise_bps`](estimate::mean_rate_like_promise_bps) of the final
    /// waypoints, where the QoS computed it (the chance-constrained plan reports it as its mean
    /// rate): the caller's figure, not computed twice.
    #[serde(skip)]
    pub mean_rate_like_promise_bps: Option<f64>,
    /// Estimated fraction of episodes meeting r_min (Monte Carlo, when computed).
    pub success_estimate: Option<f64>,
    /// The verification of a `--qos-confidence` plan on fading draws independent of the
    /// planner's pool, along the path the robot drives ([`verify_chance`]; both rate models).
    pub verification: Option<ChanceVerification>,
    /// Plans computed.
    pub plans_computed: usize,
    /// The confidence P asked ([`QosOptions::confidence`]).
    pub confidence: Option<Confidence>,
}

impl QosPlan {
    /// Whether the QoS holds for the returned plan: the plan is feasible (the margin search
    /// marks its plan infeasible when no margin meets the QoS) and, where a confidence P was
    /// asked, its [`verification`](QosPlan::verification)'s Clopper–Pearson lower bound is at
    /// least P (a confidence's plan without a verification does not hold).
    pub fn qos_held(&self) -> bool {
        self.plan.feasible()
            && match (&self.verification, self.confidence) {
                (Some(v), Some(p)) => v.lower_bound >= p.get(),
                (None, Some(_)) => false,
                (_, None) => true,
            }
    }

    /// What the plan promises, and with what certainty, in one sentence: the probability
    /// asked and what the verification proved of it, or that only the mean was planned on.
    pub fn promise(&self, rate_min_bps: f64) -> String {
        let r = rate_min_bps / 1e9;
        if !self.plan.feasible() {
            let why = if self.plan.status == PlanStatus::Infeasible {
                "no path can meet it (certified by the rate bound)"
            } else {
                "no path meeting it was found (not proven infeasible)"
            };
            return format!("nothing: r_min = {r:.3} Gbit/s, {why} ({})", self.qos);
        }
        match (self.confidence, &self.verification) {
            (None, _) => format!(
                "r_min = {r:.3} Gbit/s on the mean rate ({}); no probability is promised \
                 (--qos-confidence P asks for one)",
                self.qos
            ),
            (Some(p), None) => format!(
                "r_min = {r:.3} Gbit/s in {:.1}% of episodes asked, NOT CERTIFIED: no verification ran",
                100.0 * p.get()
            ),
            (Some(p), Some(v)) => format!(
                "r_min = {r:.3} Gbit/s in ≥ {:.1}% of episodes: {} — {} of {} independent \
                 verification episodes along the driven path met it, one-sided 95% \
                 Clopper–Pearson lower bound {:.4} {} {}",
                100.0 * p.get(),
                if self.qos_held() { "certified" } else { "NOT CERTIFIED" },
                v.successes,
                v.trials,
                v.lower_bound,
                if v.lower_bound >= p.get() { "≥" } else { "<" },
                p.get()
            ),
        }
    }
}

//! The planner's options beyond the world file: the obstacle linearisation, the energy
//! minimised, the initial paths, the rate model, the chance constraint and solver overrides.

use serde::{Deserialize, Serialize};

use crate::rate_model::RateModelKind;

/// How the obstacle constraint Con_Ob is linearised in P4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleMode {
    /// [`ObstacleMode::Segments`] plus the blended reference the robot drives: each blend's
    /// control triangle ([`crate::trajectory::Blend::corner`]) stays outside, so the driven
    /// reference does (docs/planner.md, "The driven path"). Without a blend (`sim.blend_s` = 0)
    /// the same as `Segments`.
    #[default]
    Reference,
    /// Segment-safe half-planes (DESIGN §3.2): every straight segment stays outside (the
    /// blended reference may cut a corner into the inflated obstacle by up to |Δv|·blend_s/8).
    Segments,
    /// The paper's waypoint-only form (with the corrected gradient).
    Waypoints,
}

/// The energy the planner minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EnergyModelKind {
    /// Eq. en_mot plus the copper loss of the reference's velocity changes ([`super::accel`]): what
    /// the simulated drive spends.
    #[default]
    Drive,
    /// Eq. en_mot alone, the paper's.
    Paper,
}

impl EnergyModelKind {
    /// `drive` or `paper`.
    pub fn name(self) -> &'static str {
        match self {
            EnergyModelKind::Drive => "drive",
            EnergyModelKind::Paper => "paper",
        }
    }
}

/// Which initial paths Algorithm 1 starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Starts {
    /// ME, the Lagrangian DP and MR on the node rates of the model in force; SCO from each
    /// feasible one, the cheapest result wins.
    #[default]
    Multi,
    /// The paper's rule: ME if it meets r_min by the model, else MR (on the exact map's node
    /// rates), else infeasible.
    Paper,
}

/// How P4 writes the link distances of its rate and chance rows (with a LOS-aware promise;
/// the paper's fitted promise always keeps [`P4Distances::Cones`], its P4 as written).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum P4Distances {
    /// Each distance replaced by a quadratic upper bound valid over the trust region
    /// (docs/planner.md, "Majorised distances"): each row one convex quadratic in the
    /// waypoints, written as rotated second-order cones of at most 34 rows. Either form is
    /// solved without iterative refinement first, and the time-integral raise re-solves to
    /// ε/10 either way, so `Cones` is the exact form, not the planner before the change.
    #[default]
    Majorised,
    /// Each distance its own epigraph column and second-order cone of dimension 4 (exact).
    Cones,
}

/// Planner options beyond the world file.
#[derive(Debug, Clone, Default)]
pub struct PlanOptions {
    /// Obstacle linearisation.
    pub obstacles: ObstacleMode,
    /// The rate model promised on (`--rate-model`).
    pub rate_model: RateModelKind,
    /// The initial paths (`--starts`).
    pub starts: Starts,
    /// The energy minimised (`--energy-model`).
    pub energy_model: EnergyModelKind,
    /// The chance constraint P(episode average ≥ r_min) ≥ P ([`super::chance`]), when set.
    pub chance_confidence: Option<crate::stats::Confidence>,
    /// How the chance-constrained plan's tail is judged on the time integral before it is
    /// verified (`--chance-tail`; [`super::chance::ChanceTail`]).
    pub chance_tail: super::chance::ChanceTail,
    /// How P4 writes the distances of its rate and chance rows (`--p4-distances`).
    pub p4_distances: P4Distances,
    /// Solver limits and fault injection, for diagnostics and tests (defaults: none).
    pub solver: SolverOverrides,
    /// Progress reports and cancellation (default: none, never cancelled). A raised token
    /// ends the plan at its next check with [`super::PlanStatus::Cancelled`].
    pub watch: crate::cancel::Watch,
}

impl PlanOptions {
    /// The paper's planner: its fitted rate model, its ME-else-MR starts, eq. en_mot, and
    /// the segment-safe obstacle rows on the straight segments it plans
    /// ([`ObstacleMode::Segments`]).
    pub fn paper() -> PlanOptions {
        PlanOptions {
            obstacles: ObstacleMode::Segments,
            rate_model: RateModelKind::Paper,
            starts: Starts::Paper,
            energy_model: EnergyModelKind::Paper,
            p4_distances: P4Distances::Cones,
            ..PlanOptions::default()
        }
    }
}

/// Overrides of the P4 solve and of Algorithm 1's check of its solution, to reproduce solver
/// trouble on purpose: the planner must then keep the last feasible iterate and say why
/// (status [`super::PlanStatus::SolverFailed`], or [`super::PlanStatus::Stalled`] for a chance
/// value that overshoots at every trust region).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SolverOverrides {
    /// clarabel's iteration limit (its default is 200).
    pub max_iter: Option<u32>,
    /// Replaces the world's trust region T (m) in P4, bypassing its validation: a negative
    /// value makes every P4 primal infeasible.
    pub trust_region_m: Option<f64>,
    /// Taken off the exact chance value of every P4 solution when Algorithm 1 checks it for
    /// an overshoot (bit/s; with the chance constraint only): a shortfall of this size at
    /// every trust region, whatever point the solver returns, to exercise the halvings. For
    /// tests: a negative value would accept overshoots.
    pub chance_shortfall_bps: Option<f64>,
    /// With [`SolverOverrides::chance_shortfall_bps`]: the shortfall applies only to solutions
    /// of a trust region larger than this (m), so that a halving below it is accepted; to
    /// every trust region when `None`.
    pub chance_shortfall_above_m: Option<f64>,
}

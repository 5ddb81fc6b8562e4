//! The QoS-constrained trajectory planner (paper §III.B–IV): initial paths on a time-expanded
//! graph (ME, MR), then Algorithm 1 (SCO), each convex subproblem P4 solved by clarabel.

use serde::Serialize;

use crate::fit::SnrModel;
use crate::geometry::Vec2;
use crate::world::World;

/// How the obstacle constraint Con_Ob is linearised in P4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleMode {
    /// Segment-safe half-planes (DESIGN §3.2): every straight segment stays outside.
    #[default]
    Segments,
    /// The paper's waypoint-only form (with the corrected gradient).
    Waypoints,
}

/// Planner options beyond the world file.
#[derive(Debug, Clone, Default)]
pub struct PlanOptions {
    /// Obstacle linearisation.
    pub obstacles: ObstacleMode,
}

/// Which initial path Algorithm 1 started from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Initial {
    /// Minimum energy.
    #[serde(rename = "ME")]
    Me,
    /// Maximum rate.
    #[serde(rename = "MR")]
    Mr,
}

/// How planning ended.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    /// The relative energy change fell to the tolerance.
    Converged,
    /// The iteration limit was reached.
    MaxIterations,
    /// No initial path meets r_min by the fitted model.
    Infeasible,
    /// A P4 solve did not succeed; the last feasible iterate is kept.
    SolverFailed,
}

/// One iterate of Algorithm 1 (iterate 0 is the initial path).
#[derive(Debug, Clone, Serialize)]
pub struct Iterate {
    /// Energy of the iterate, eq. en_mot (J).
    pub energy_j: f64,
    /// Average rate by the fitted model, eq. avg_rate2 (bit/s).
    pub avg_rate_bps: f64,
    /// Wall-clock time of the P4 solve (ms; 0 for the initial path).
    pub solve_ms: f64,
    /// Waypoints q_0..q_K.
    #[serde(skip)]
    pub waypoints: Vec<Vec2>,
}

/// The planner's result. Infeasibility and solver trouble are data here, not errors.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    /// True when a path meeting r_min by the model was found.
    pub feasible: bool,
    /// The initial path used.
    pub initial: Option<Initial>,
    /// How it ended.
    pub status: PlanStatus,
    /// Why it ended that way, for a person.
    pub message: String,
    /// The iterates, the initial path first.
    pub iterations: Vec<Iterate>,
    /// Final waypoints q_0..q_K (the last feasible iterate; the best initial path when
    /// infeasible).
    #[serde(skip)]
    pub waypoints: Vec<Vec2>,
    /// ME initial path, if one exists.
    #[serde(skip)]
    pub me_path: Option<Vec<Vec2>>,
    /// MR initial path, if one exists.
    #[serde(skip)]
    pub mr_path: Option<Vec<Vec2>>,
    /// Energy of the final waypoints (J).
    pub energy_j: f64,
    /// Average rate of the final waypoints by the fitted model (bit/s).
    pub avg_rate_bps_model: f64,
    /// Average rate of the final waypoints on the exact mean map (bit/s).
    pub avg_rate_bps_map: f64,
}

/// Plans a trajectory for `world` with the fitted model `model`.
pub fn plan(world: &World, model: &SnrModel, opts: &PlanOptions) -> Plan {
    let _ = (world, model, opts);
    todo!("plan::plan")
}

//! The QoS-constrained trajectory planner (paper §III.B–IV): initial paths on a time-expanded
//! graph (ME, MR), then Algorithm 1 (SCO), each convex subproblem P4 solved by clarabel.

use crate::rate_model::SnrModel;

pub mod accel;
mod algorithm1;
pub mod average;
pub mod certificate;
pub mod chance;
pub mod graph;
mod options;
mod outcome;
mod p4;
pub mod phase_one;
mod planner;
pub mod problem;
pub mod promise;
pub mod sco;
pub mod spare;
mod starts;
mod violations;

pub use average::{PathAverage, PathRate, Sampling};
pub use certificate::{rate_certificate, Certificate};
pub use options::{
    EnergyModelKind, ObstacleMode, P4Distances, PlanOptions, SolverOverrides, Starts,
};
pub use outcome::{Initial, Iterate, Plan, PlanStatus, StartReport};
pub use p4::WALL_MARGIN_M;
pub use planner::{plan, plan_with_spare, replan, replan_to};
pub use problem::Problem;
pub use promise::{Promise, RateModel};
pub use spare::{Spare, SpareCall, SpareItem};
pub use starts::{node_map_rates, LAGRANGIAN_BISECTIONS};
pub use violations::{meets_rate_min, reference_corners_cut, violations, CHECK_REL_TOL};

impl From<&SnrModel> for Promise {
    fn from(m: &SnrModel) -> Promise {
        Promise::paper(*m)
    }
}

impl From<SnrModel> for Promise {
    fn from(m: SnrModel) -> Promise {
        Promise::paper(m)
    }
}

impl From<&Promise> for Promise {
    fn from(p: &Promise) -> Promise {
        *p
    }
}

/// Milliseconds since `t`.
fn ms(t: std::time::Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

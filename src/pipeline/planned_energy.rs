//! The planner's energy model as the episode's planned energy: the simulator plans eq. en_mot
//! per slot itself and takes what the planner adds for the blended reference's velocity changes
//! through [`RampCost`], so that `sim` knows nothing of the planner's cost model.

use std::sync::Arc;

use crate::geometry::Vec2;
use crate::plan::accel::AccelerationCost;
use crate::sim::RampCost;

/// The acceleration term of `--energy-model drive` ([`crate::plan::accel`]) as an episode's
/// [`RampCost`]: each velocity change costs β‖u_j − u_{j−1}‖², from the robot's velocity at
/// the start of the plan in force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedAcceleration(pub AccelerationCost);

impl PlannedAcceleration {
    /// `cost` as the shared ramp cost of [`crate::sim::EpisodeOptions::ramp_cost`].
    pub fn shared(cost: AccelerationCost) -> Arc<dyn RampCost> {
        Arc::new(PlannedAcceleration(cost))
    }
}

impl RampCost for PlannedAcceleration {
    fn ramp_energies_j(&self, tail: &[Vec2], v0: Vec2, slot_s: f64) -> Vec<f64> {
        AccelerationCost { v0, ..self.0 }.jump_energies_j(tail, slot_s)
    }
}

//! One evaluation of the falsifier: the episode of a scenario on the shared plan, and its
//! robustness ρ (DESIGN §11), negative when the episode fails.
use serde::{Deserialize, Serialize};

use super::space::Scenario;
use super::Objective;
use crate::experiments::ExperimentError;
use crate::pipeline::{self, EpisodeConfig, PlanStage, RadioStage, ReplanRecord};
use crate::sim::Episode;
use crate::world::{World, WorldFile};

/// What an evaluation found: ρ and the episode's keys (a journal line carries them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// Robustness: < 0 is a failure of the objective.
    pub rho: f64,
    /// The episode seed.
    pub seed: u64,
    /// Collisions of the robot (obstacles, walls and blockers; not the passive contacts).
    pub collisions: usize,
    /// Of which with blockers.
    pub blocker_collisions: usize,
    /// Time of the first contact (s).
    pub first_collision_s: Option<f64>,
    /// Least clearance to obstacles, walls (at the slot instants) and blockers (m).
    pub min_clearance_m: f64,
    /// Realised throughput ≥ r_min.
    pub qos_met: bool,
    /// (bits delivered − bits owed)/bits owed.
    pub qos_shortfall: f64,
    /// Realised energy (J).
    pub energy_realised_j: f64,
    /// The initial plan's energy (J).
    pub energy_planned_j: f64,
    /// The scenario had the added person (`--added-person`, when the validator accepted it).
    pub added_person: bool,
}

/// What every evaluation shares: the base world, its stages and how episodes run.
pub struct Evaluator<'a> {
    /// The world the variants are made from.
    pub world: &'a World,
    /// Its radio stage.
    pub radio: &'a RadioStage,
    /// Its plan (the planner knows neither blockers nor disturbances: one serves all).
    pub plan: &'a PlanStage,
    /// How episodes run (its seed is each scenario's).
    pub config: &'a EpisodeConfig,
    /// What a failure is.
    pub objective: Objective,
    /// The energy budget is the plan's energy × (1 + this).
    pub energy_tolerance: f64,
}

/// The validated world of a variant file (its text is the file as `toml` writes it).
pub fn world_of(base: &World, file: &WorldFile) -> Result<World, ExperimentError> {
    let text = toml::to_string(file).map_err(|e| ExperimentError::Input {
        path: base.source.clone(),
        problem: format!("a variant world does not serialise: {e}"),
    })?;
    World::from_parts(file.clone(), text, base.source.clone()).map_err(ExperimentError::World)
}

/// True when the variant file validates.
pub fn valid(base: &World, file: &WorldFile) -> bool {
    world_of(base, file).is_ok()
}

impl Evaluator<'_> {
    /// Runs the episode of `sc` and measures it.
    pub fn evaluate(&self, sc: &Scenario) -> Result<Outcome, ExperimentError> {
        let w = world_of(self.world, &sc.file)?;
        let report = pipeline::simulate(
            &w,
            self.radio,
            self.plan,
            &EpisodeConfig {
                seed: Some(sc.seed()),
                recording: None,
                ..self.config.clone()
            },
        )?;
        let ep = report.episode.ok_or_else(|| ExperimentError::Input {
            path: self.world.source.clone(),
            problem: "the plan is infeasible: no episode to falsify".into(),
        })?;
        Ok(Outcome {
            added_person: sc.added_person.is_some(),
            ..self.outcome(&w, &ep, sc.seed())
        })
    }

    fn outcome(&self, w: &World, ep: &Episode<ReplanRecord>, seed: u64) -> Outcome {
        let [width, depth] = w.room_m;
        let r = w.robot.radius_m;
        let wall = ep
            .slots
            .iter()
            .map(|s| {
                let [x, y] = s.position;
                x.min(width - x).min(y).min(depth - y) - r
            })
            .fold(f64::INFINITY, f64::min);
        let clear = [ep.min_clearance_m, ep.min_clearance_blockers_m, Some(wall)]
            .into_iter()
            .flatten()
            .fold(f64::INFINITY, f64::min);
        let collisions = ep.collision_count();
        let m = &w.mission;
        let owed = m.rate_min_bps * m.timeslots as f64 * m.slot_s;
        let qos_shortfall = (ep.bits_delivered - owed) / owed;
        let planned = ep.energy_planned_initial_j;
        let budget = planned * (1.0 + self.energy_tolerance);
        let rho = match self.objective {
            Objective::Collision => collision_rho(collisions, ep.deepest_penetration_m, clear),
            Objective::Qos => qos_shortfall,
            Objective::Energy => (budget - ep.energy_realised_j) / budget,
        };
        Outcome {
            rho,
            seed,
            collisions,
            blocker_collisions: ep.blocker_collisions,
            first_collision_s: ep.first_collision_s,
            min_clearance_m: clear,
            qos_met: ep.qos_met,
            qos_shortfall,
            energy_realised_j: ep.energy_realised_j,
            energy_planned_j: planned,
            added_person: false,
        }
    }
}

/// ρ of the collision objective: the least clearance without a collision (at least 0: a
/// blocker walking into the stopped robot is not the robot's collision), else minus the
/// deepest penetration, or −1 when a collision has no measured depth.
pub fn collision_rho(collisions: usize, penetration_m: f64, clearance_m: f64) -> f64 {
    if collisions == 0 {
        return clearance_m.max(0.0);
    }
    let depth = penetration_m.max(-clearance_m.min(0.0));
    if depth > 0.0 {
        -depth
    } else {
        -1.0
    }
}

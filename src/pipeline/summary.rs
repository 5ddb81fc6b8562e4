//! [`EpisodeSummary`]: the one record of an episode. It is the `irsbot run --json` object and
//! the line a sweep writes, and the sweep statistics and figures read it back with the same
//! type: one schema, written and read by the same code.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{PlanStage, RadioStage, ReplanMode};
use crate::plan::{Initial, ObstacleMode, PlanStatus, Starts};
use crate::rate_model::RateModelKind;
use crate::sim::Episode;
use crate::world::World;

/// The summary of one closed-loop episode. Rates in bit/s, energies in J, lengths in m,
/// times in s, wall-clock timings in ms (the keys ending in `_ms`, the only fields that are
/// not deterministic). The episode's fields are `None` when the plan was infeasible and
/// nothing was simulated (`episode_skipped`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSummary {
    /// What was run: the world, its overrides, the seed and the planner's and replanner's settings.
    #[serde(flatten)]
    pub setup: SummarySetup,
    /// How planning went.
    #[serde(flatten)]
    pub plan: PlanSummary,
    /// No episode was simulated (infeasible plan).
    pub episode_skipped: bool,
    /// Planned energy of the initial plan (J): eq. en_mot, plus the acceleration term with
    /// `energy_model` = `drive`.
    pub energy_planned_j: f64,
    /// Planned energy of the slots as executed: each slot's by the plan in force when it began
    /// (J; the initial plan's without replans).
    #[serde(default)]
    pub energy_planned_executed_j: Option<f64>,
    /// The replans of the episode (`None` when it was skipped).
    #[serde(flatten)]
    pub replanning: ReplanSummary,
    /// The realised energy and its gap to the plan (`None` when the episode was skipped).
    #[serde(flatten)]
    pub energy: EnergySummary,
    /// The plan's average rates, by its promise and on the exact map.
    #[serde(flatten)]
    pub planned_rates: PlannedRates,
    /// The realised radio along the driven path (`None` when the episode was skipped).
    #[serde(flatten)]
    pub radio: RealisedRadio,
    /// Contacts, clearance and tracking of the driven path (`None` when the episode was skipped).
    #[serde(flatten)]
    pub motion: MotionSummary,
    /// The blockers, the safety layer and the disturbance (DESIGN §11).
    #[serde(flatten)]
    pub scenario: ScenarioSummary,
    /// The recording, if one was written.
    pub recording: Option<String>,
    /// Wall-clock timings (ms; the only fields that are not deterministic).
    #[serde(flatten)]
    pub timings: Timings,
}

/// What was run: the world, its overrides, the seed and the planner's and replanner's settings. A flattened part of [`EpisodeSummary`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummarySetup {
    /// World name.
    pub world: String,
    /// M.
    pub irs_elements: usize,
    /// r_min as written in the world or on the command line (Gbit/s).
    pub rate_min_gbps: f64,
    /// r_min (bit/s).
    pub rate_min_bps: f64,
    /// Fading seed.
    pub seed: u64,
    /// Obstacle linearisation of P4.
    pub obstacles: ObstacleMode,
    /// The rate model planned on (`paper` or `los-aware`; rows written before it existed were
    /// planned on the paper's).
    #[serde(default = "paper_rate_model")]
    pub rate_model: RateModelKind,
    /// The initial paths (`multi` or `paper`; `paper` for rows written before it existed).
    #[serde(default = "paper_starts")]
    pub starts: Starts,
    /// The energy planned on (`drive` or `paper`; `paper` for rows written before it
    /// existed).
    #[serde(default = "paper_energy_model")]
    pub energy_model: crate::plan::EnergyModelKind,
    /// QoS options' name (`model`, `map`, `model+p0.95`, …).
    pub qos: String,
    /// Receding-horizon replanning (`off`, `slot`, `shortfall`; `off` for rows written before
    /// it existed).
    #[serde(default)]
    pub replan: ReplanMode,
    /// `--replan-confidence`: the probability the re-solves keep, when not the plan's own.
    #[serde(default)]
    pub replan_confidence: Option<f64>,
}

/// How planning went. A flattened part of [`EpisodeSummary`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanSummary {
    /// True when the plan meets r_min by the promise in force.
    pub feasible: bool,
    /// Initial path of Algorithm 1.
    pub initial: Option<Initial>,
    /// How planning ended.
    pub plan_status: PlanStatus,
    /// Why, for a person.
    pub plan_message: String,
    /// Iterates of Algorithm 1, the initial path included.
    pub plan_iterations: usize,
    /// QoS margin δ above r_min that the planner targeted (Gbit/s).
    pub qos_margin_gbps: f64,
    /// Plans the QoS search computed.
    pub qos_plans_computed: usize,
    /// RMS error of the fitted model against the exact map (dB; `None` when the plan did not
    /// use a fitted model).
    pub fit_rms_db: Option<f64>,
    /// What the plan promised and with what certainty, for a person
    /// ([`QosPlan::promise`](crate::internals::qos::QosPlan::promise)).
    #[serde(default)]
    pub qos_promise: String,
    /// True when the QoS asked holds for the plan: feasible and, with a confidence P, its
    /// verification's Clopper–Pearson lower bound ≥ P
    /// ([`QosPlan::qos_held`](crate::internals::qos::QosPlan::qos_held)).
    #[serde(default)]
    pub qos_held: bool,
    /// Verification episodes of a confidence plan that met r_min (`None` without one).
    #[serde(default)]
    pub qos_verified_successes: Option<usize>,
    /// Verification episodes run (`None` without a confidence).
    #[serde(default)]
    pub qos_verified_trials: Option<usize>,
    /// Their one-sided 95% Clopper–Pearson lower bound of the success probability.
    #[serde(default)]
    pub qos_verified_lower_bound: Option<f64>,
}

/// The replans of the episode (`None` when it was skipped). A flattened part of [`EpisodeSummary`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplanSummary {
    /// Replans made during the episode.
    #[serde(default)]
    pub replans: Option<usize>,
    /// Replans whose new plan missed the remaining budget by its promise (the best found was
    /// tracked).
    #[serde(default)]
    pub replans_short: Option<usize>,
    /// The slowest replan's re-solve (ms).
    #[serde(default)]
    pub replan_max_ms: Option<f64>,
    /// The mean re-solve time of the replans (ms).
    #[serde(default)]
    pub replan_mean_ms: Option<f64>,
}

/// The realised energy and its gap to the plan (`None` when the episode was skipped). A flattened part of [`EpisodeSummary`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnergySummary {
    /// Realised energy ∫(V·i + P0) dt (J).
    pub energy_realised_j: Option<f64>,
    /// Realised minus planned energy of the slots as executed (J).
    pub energy_gap_j: Option<f64>,
    /// Waiting slots of the plan.
    pub waiting_slots: Option<usize>,
    /// The part of the energy gap from the waiting slots (J).
    pub energy_gap_waiting_j: Option<f64>,
    /// Realised − eq. en_mot, the part from the speed profile driven vs the plan's constant
    /// speeds (J; [`crate::sim::EnergyBreakdown`]; the five parts sum to realised − en_mot).
    #[serde(default)]
    pub energy_gap_speed_profile_j: Option<f64>,
    /// Realised − en_mot, the part from copper loss beyond steady motion (J).
    #[serde(default)]
    pub energy_gap_copper_j: Option<f64>,
    /// Realised − en_mot, the part from mechanical work beyond friction (J).
    #[serde(default)]
    pub energy_gap_work_j: Option<f64>,
    /// Realised − en_mot, the part from braking energy not credited back (J).
    #[serde(default)]
    pub energy_gap_braking_j: Option<f64>,
    /// Energy fed back while braking (J, ≤ 0).
    pub energy_regenerated_j: Option<f64>,
}

/// The plan's average rates, by its promise and on the exact map. A flattened part of [`EpisodeSummary`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannedRates {
    /// Average rate of the plan by the promise in force (its rate model and average; bit/s).
    pub avg_rate_bps_model: f64,
    /// Average rate of the plan on the exact mean-SNR map, with the promise's samples and
    /// average (bit/s).
    pub avg_rate_bps_map_planned: f64,
    /// Time average of the exact-map rate along the planned segments (bit/s).
    #[serde(default)]
    pub avg_rate_bps_map_integral_planned: f64,
    /// Average over the plan's waypoints of the mean rate over fading (bit/s).
    pub avg_rate_bps_mean_planned: f64,
}

/// The realised radio along the driven path (`None` when the episode was skipped). A flattened part of [`EpisodeSummary`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RealisedRadio {
    /// Time average of the exact-map rate along the realised path, (1/(KΔt))·∫ r_map dt over
    /// the physics steps (bit/s).
    pub avg_rate_bps_map: Option<f64>,
    /// Realised throughput, bits delivered over K·Δt: the time integral of the realised rate
    /// over the physics steps, with the fading of each coherence block (DESIGN §7; bit/s).
    pub avg_rate_bps_realised: Option<f64>,
    /// Bits delivered, ∫ r dt (bit).
    #[serde(default)]
    pub bits_delivered: Option<f64>,
    /// The realised rates at the K+1 slot instants, with the plan's averaging (bit/s).
    #[serde(default)]
    pub avg_rate_bps_realised_waypoints: Option<f64>,
    /// The exact-map rates at the slot instants of the realised path, with the plan's
    /// averaging (bit/s).
    #[serde(default)]
    pub avg_rate_bps_map_waypoints: Option<f64>,
    /// Realised throughput ≥ r_min.
    pub qos_met: Option<bool>,
}

/// Contacts, clearance and tracking of the driven path (`None` when the episode was skipped). A flattened part of [`EpisodeSummary`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionSummary {
    /// Contacts, obstacles and walls.
    pub collisions: Option<usize>,
    /// Contacts with obstacles.
    pub obstacle_collisions: Option<usize>,
    /// Contacts with walls.
    pub wall_collisions: Option<usize>,
    /// Time of the first contact (s).
    pub first_collision_s: Option<f64>,
    /// Deepest penetration (m).
    pub deepest_penetration_m: Option<f64>,
    /// Smallest clearance to the true ellipses (m; `None` without obstacles).
    pub min_clearance_m: Option<f64>,
    /// RMS distance to the reference (m).
    pub rms_tracking_error_m: Option<f64>,
    /// Largest distance to the reference (m).
    pub max_tracking_error_m: Option<f64>,
    /// Largest distance to q_k at the slot times (m).
    pub max_waypoint_error_m: Option<f64>,
    /// Physics steps.
    pub sim_steps: Option<usize>,
}

/// What a row that does not say ran with: no safety layer (it did not exist).
fn no_safety_layer() -> crate::sim::SafetyMode {
    crate::sim::SafetyMode::Off
}

/// What the scenario did: the blockers, the safety layer and the robot's disturbance (`None`
/// when the episode was skipped). A flattened part of [`EpisodeSummary`].
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ScenarioSummary {
    /// The safety layer (`--safety`); a row written before it existed ran without one.
    #[serde(default = "no_safety_layer")]
    pub safety: crate::sim::SafetyMode,
    /// Number of moving blockers in the world.
    #[serde(default)]
    pub blockers: usize,
    /// Collisions with blockers while the robot moved.
    #[serde(default)]
    pub blocker_collisions: Option<usize>,
    /// Blockers that touched the robot while it stood (not collisions).
    #[serde(default)]
    pub passive_contacts: Option<usize>,
    /// Least clearance to a blocker (m; `None` without blockers).
    #[serde(default)]
    pub min_clearance_blockers_m: Option<f64>,
    /// Time the robot→AP ray was blocked by a blocker (s).
    #[serde(default)]
    pub blockage_s: Option<f64>,
    /// Time the safety layer held the robot stopped while the plan moved (s).
    #[serde(default)]
    pub stopped_s: Option<f64>,
    /// Times the safety layer began to brake.
    #[serde(default)]
    pub safety_interventions: Option<usize>,
    /// How far the reference was behind the plan at the end (s).
    #[serde(default)]
    pub reference_delay_s: Option<f64>,
    /// Distance from the robot's final position to the goal at the deadline K·Δt (m): a
    /// robot the safety layer held up may not have arrived.
    #[serde(default)]
    pub final_error_m: Option<f64>,
    /// This episode's robot, as drawn (`None` without a `[disturbance]`).
    #[serde(default)]
    pub disturbance: Option<crate::sim::disturbance::DrawnDisturbance>,
}

/// Wall-clock timings (ms; the only fields that are not deterministic). A flattened part of [`EpisodeSummary`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    /// Building the radio map (ms).
    pub map_ms: f64,
    /// Fitting the model (ms; 0 when no fit was needed).
    pub fit_ms: f64,
    /// Building the rate model: the fit, or the exact class coefficients (ms).
    #[serde(default)]
    pub model_ms: f64,
    /// The time-expanded graph and the initial paths (ms, the last plan of a QoS search).
    #[serde(default)]
    pub graph_ms: f64,
    /// The SCO runs (ms, the last plan of a QoS search).
    #[serde(default)]
    pub sco_ms: f64,
    /// Planning, the QoS search included (ms).
    pub plan_ms: f64,
    /// Simulating and recording the episode (ms).
    pub episode_ms: f64,
    /// The whole run (ms; in a sweep, this episode's share: the shared map and plan are in
    /// `map_ms`, `fit_ms` and `plan_ms`).
    pub elapsed_ms: f64,
}

fn paper_rate_model() -> RateModelKind {
    RateModelKind::Paper
}

fn paper_energy_model() -> crate::plan::EnergyModelKind {
    crate::plan::EnergyModelKind::Paper
}

fn paper_starts() -> Starts {
    Starts::Paper
}

impl EpisodeSummary {
    /// The summary of a plan before its episode runs.
    pub(super) fn new(
        world: &World,
        seed: u64,
        radio: &RadioStage,
        plan: &PlanStage,
    ) -> EpisodeSummary {
        let qp = &plan.qos_plan;
        let p = &qp.plan;
        EpisodeSummary {
            setup: SummarySetup {
                world: world.name.clone(),
                irs_elements: world.irs.elements,
                rate_min_gbps: world.mission.rate_min_gbps(),
                rate_min_bps: world.mission.rate_min_bps,
                seed,
                obstacles: plan.options.obstacles,
                rate_model: plan.options.rate_model,
                starts: plan.options.starts,
                energy_model: plan.options.energy_model,
                qos: qp.qos.clone(),
                replan: ReplanMode::Off,
                replan_confidence: None,
            },
            plan: PlanSummary {
                feasible: p.feasible(),
                initial: p.initial,
                plan_status: p.status.clone(),
                plan_message: p.message.clone(),
                plan_iterations: p.iterations.len(),
                qos_margin_gbps: qp.margin_bps / 1e9,
                qos_plans_computed: qp.plans_computed,
                fit_rms_db: match plan.options.rate_model {
                    RateModelKind::Paper => radio.fit.as_ref().map(|f| f.rms_db),
                    RateModelKind::LosAware => None,
                },
                qos_promise: qp.promise(world.mission.rate_min_bps),
                qos_held: qp.qos_held(),
                qos_verified_successes: qp.verification.map(|v| v.successes),
                qos_verified_trials: qp.verification.map(|v| v.trials),
                qos_verified_lower_bound: qp.verification.map(|v| v.lower_bound),
            },
            episode_skipped: true,
            energy_planned_j: p.energy_j,
            energy_planned_executed_j: None,
            replanning: ReplanSummary {
                replans: None,
                replans_short: None,
                replan_max_ms: None,
                replan_mean_ms: None,
            },
            energy: EnergySummary {
                energy_realised_j: None,
                energy_gap_j: None,
                waiting_slots: None,
                energy_gap_waiting_j: None,
                energy_gap_speed_profile_j: None,
                energy_gap_copper_j: None,
                energy_gap_work_j: None,
                energy_gap_braking_j: None,
                energy_regenerated_j: None,
            },
            planned_rates: PlannedRates {
                avg_rate_bps_model: p.avg_rate_bps_model,
                avg_rate_bps_map_planned: p.avg_rate_bps_map,
                avg_rate_bps_map_integral_planned: p.avg_rate_bps_map_integral,
                avg_rate_bps_mean_planned: plan.mean_rate_bps,
            },
            radio: RealisedRadio {
                avg_rate_bps_map: None,
                avg_rate_bps_realised: None,
                bits_delivered: None,
                avg_rate_bps_realised_waypoints: None,
                avg_rate_bps_map_waypoints: None,
                qos_met: None,
            },
            motion: MotionSummary {
                collisions: None,
                obstacle_collisions: None,
                wall_collisions: None,
                first_collision_s: None,
                deepest_penetration_m: None,
                min_clearance_m: None,
                rms_tracking_error_m: None,
                max_tracking_error_m: None,
                max_waypoint_error_m: None,
                sim_steps: None,
            },
            scenario: ScenarioSummary {
                blockers: world.blockers.len(),
                ..ScenarioSummary::default()
            },
            recording: None,
            timings: Timings {
                map_ms: radio.map_ms,
                fit_ms: radio.fit_ms,
                model_ms: plan.model_ms,
                graph_ms: p.graph_ms,
                sco_ms: p.sco_ms,
                plan_ms: plan.plan_ms,
                episode_ms: 0.0,
                elapsed_ms: 0.0,
            },
        }
    }

    /// Fills in what the episode measured.
    pub(super) fn add_episode(
        &mut self,
        e: &Episode<super::ReplanRecord>,
        recording: Option<&Path>,
        episode_ms: f64,
    ) {
        self.episode_skipped = false;
        self.energy.energy_realised_j = Some(e.energy_realised_j);
        self.energy.energy_gap_j = Some(e.energy_gap_j());
        self.energy_planned_executed_j = Some(e.energy_planned_j);
        self.replanning.replans = Some(e.replans.len());
        self.replanning.replans_short = Some(e.replans.iter().filter(|r| !r.feasible).count());
        let times: Vec<f64> = e.replans.iter().map(|r| r.solve_ms).collect();
        self.replanning.replan_max_ms = times.iter().copied().reduce(f64::max);
        self.replanning.replan_mean_ms =
            (!times.is_empty()).then(|| times.iter().sum::<f64>() / times.len() as f64);
        self.energy.waiting_slots = Some(e.waiting_slots);
        self.energy.energy_gap_waiting_j = Some(e.energy_gap_waiting_j());
        let b = &e.energy_breakdown;
        self.energy.energy_gap_speed_profile_j = Some(b.speed_profile_j);
        self.energy.energy_gap_copper_j = Some(b.copper_j);
        self.energy.energy_gap_work_j = Some(b.work_j);
        self.energy.energy_gap_braking_j = Some(b.braking_j);
        self.energy.energy_regenerated_j = Some(e.energy_regenerated_j);
        self.radio.avg_rate_bps_map = Some(e.avg_rate_bps_map);
        self.radio.avg_rate_bps_realised = Some(e.avg_rate_bps_realised);
        self.radio.bits_delivered = Some(e.bits_delivered);
        self.radio.avg_rate_bps_realised_waypoints = Some(e.avg_rate_bps_realised_waypoints);
        self.radio.avg_rate_bps_map_waypoints = Some(e.avg_rate_bps_map_waypoints);
        self.radio.qos_met = Some(e.qos_met);
        self.motion.collisions = Some(e.collision_count());
        self.motion.obstacle_collisions = Some(e.obstacle_collisions);
        self.motion.wall_collisions = Some(e.wall_collisions);
        self.motion.first_collision_s = e.first_collision_s;
        self.motion.deepest_penetration_m = Some(e.deepest_penetration_m);
        self.motion.min_clearance_m = e.min_clearance_m;
        self.motion.rms_tracking_error_m = Some(e.rms_tracking_error_m);
        self.motion.max_tracking_error_m = Some(e.max_tracking_error_m);
        self.motion.max_waypoint_error_m = Some(e.max_waypoint_error_m);
        self.motion.sim_steps = Some(e.sim_steps);
        let sc = &mut self.scenario;
        sc.blocker_collisions = Some(e.blocker_collisions);
        sc.passive_contacts = Some(e.passive_contacts);
        sc.min_clearance_blockers_m = e.min_clearance_blockers_m;
        sc.blockage_s = Some(e.blockage_s);
        sc.stopped_s = Some(e.stopped_s);
        sc.safety_interventions = Some(e.safety_interventions);
        sc.reference_delay_s = Some(e.reference_delay_s);
        sc.final_error_m = Some(e.final_error_m);
        sc.disturbance = e.disturbance;
        self.recording = recording.map(|p| p.display().to_string());
        self.timings.episode_ms = episode_ms;
        self.timings.elapsed_ms = episode_ms;
    }

    /// One line of JSON (no newline). Refuses a summary with a NaN or infinite number, which
    /// JSON cannot hold (serde_json would write `null` and the line would not read back): the
    /// check walks the serialisation itself ([`super::finite`]), so it sees every field.
    pub fn to_json_line(&self) -> Result<String, NonFinite> {
        super::finite::check(self).map_err(|e| NonFinite { key: e.path })?;
        Ok(serde_json::to_string(self).expect("a summary serialises"))
    }
}

/// A summary field that is not a finite number.
#[derive(Debug, thiserror::Error)]
#[error("internal error: the summary's {key} is not a finite number")]
pub struct NonFinite {
    /// The field's JSON key.
    pub key: String,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::PlanOptions;
    use crate::qos::QosOptions;

    /// A NaN or infinite number anywhere in the summary is refused, naming its key.
    #[test]
    fn a_non_finite_number_is_refused_by_name() {
        let w = World::from_file("worlds/paper.toml").expect("world");
        let opts = PlanOptions::paper();
        let radio = RadioStage::build_for(&w, opts.rate_model, false);
        let plan = PlanStage::build(&w, &radio, &opts, &QosOptions::default());
        let good = EpisodeSummary::new(&w, 0, &radio, &plan);
        assert!(good.to_json_line().is_ok());
        let mut s = good.clone();
        s.energy_planned_j = f64::NAN;
        assert_eq!(s.to_json_line().unwrap_err().key, "energy_planned_j");
        let mut s = good;
        s.motion.min_clearance_m = Some(f64::NEG_INFINITY);
        assert_eq!(s.to_json_line().unwrap_err().key, "min_clearance_m");
    }
}

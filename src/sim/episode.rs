//! One closed-loop episode: the robot starts at rest at q_0 and tracks the waypoints for K
//! slots in rapier2d; the drive's energy, the realised radio and the collisions are measured
//! every physics step, and emitted to an observer (telemetry, slots, collisions). The loop
//! itself is the episode runner's (`sim/runner.rs`).

use std::sync::Arc;

use serde::Serialize;

use super::contacts::CollisionRecord;
use super::energy::{EnergyBreakdown, RampCost};
use super::motor::{DcDrive, DriveError};
use super::observer::{EpisodeObserver, SlotSample};
use super::replanning::Replanner;
use super::runner::EpisodeRunner;
use super::tracker::TrackerGains;
use crate::cancel::CancelToken;
use crate::geometry::Vec2;
use crate::world::World;

/// A slot whose plan moves less than this is a waiting slot (m).
pub const WAITING_SLOT_M: f64 = 1e-3;

/// Below this speed the robot counts as at rest for the drive's stiction deadband (m/s).
pub const STICTION_SPEED_MPS: f64 = 1e-3;

/// Whether the safety layer acts (`--safety`).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize, Hash,
)]
#[serde(rename_all = "lowercase")]
pub enum SafetyMode {
    /// The reactive layer slows and stops the robot for the bodies it senses (the default).
    #[default]
    On,
    /// The plan is tracked whatever is in the way.
    Off,
}

impl SafetyMode {
    /// True for [`SafetyMode::On`].
    pub fn is_on(self) -> bool {
        self == SafetyMode::On
    }

    /// `on` or `off`.
    pub fn name(self) -> &'static str {
        match self {
            SafetyMode::On => "on",
            SafetyMode::Off => "off",
        }
    }
}

/// Options of an episode beyond the world file.
#[derive(Debug, Clone, Default)]
pub struct EpisodeOptions {
    /// Seed of the fading draws (fading block b, one per `radio.coherence_s`, by default one
    /// per slot, uses ChaCha8 stream b of this seed).
    pub seed: u64,
    /// Tracking-controller gains.
    pub gains: TrackerGains,
    /// Checked every step: once cancelled, the episode stops with [`SimError::Interrupted`].
    pub cancel: CancelToken,
    /// How the slot-instant rates are averaged into the `_waypoints` figures (the plan's own
    /// averaging; the paper's by default).
    pub averaging: Option<crate::rate_model::Averaging>,
    /// What the plan charges for the velocity changes of the blended reference, when it
    /// charges for them: the planned energy is then eq. en_mot plus these ramp energies of the
    /// waypoints as executed, each spread over its ramp window.
    pub ramp_cost: Option<Arc<dyn RampCost>>,
    /// The safety layer.
    pub safety: SafetyMode,
}

/// Why an episode could not run.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// No drive reproduces the world's energy model.
    #[error(transparent)]
    Drive(#[from] DriveError),
    /// The waypoints are unusable.
    #[error("waypoints: {0}")]
    Waypoints(String),
    /// The interrupt flag was raised.
    #[error("the episode was interrupted at t = {t_s:.3} s")]
    Interrupted {
        /// Simulation time reached (s).
        t_s: f64,
    },
}

/// What happened in an episode. Collisions and a missed QoS are results, not errors. `R` is the
/// replanner's record of a replan (`()` without replanning).
#[derive(Debug, Clone, Serialize)]
pub struct Episode<R = ()> {
    /// Physics step (s).
    pub step_s: f64,
    /// Physics steps taken.
    pub sim_steps: usize,
    /// Slot length (s).
    pub slot_s: f64,
    /// Realised energy ∫(V·i + P0) dt (J).
    pub energy_realised_j: f64,
    /// Planned energy of the slots as executed (J): eq. en_mot of each slot by the plan in
    /// force when it began (the initial plan's unless the episode replanned), plus the
    /// acceleration term when the plan has one: each ramp's energy by the plan in force while
    /// it ran (a replan's start ramp from the true velocity replaces the rest of the old one).
    pub energy_planned_j: f64,
    /// Planned energy of the initial waypoints (J).
    pub energy_planned_initial_j: f64,
    /// The acceleration term in `energy_planned_j` (J; 0 when the plan has none).
    pub energy_planned_acceleration_j: f64,
    /// Every replan, in time order (none with `--replan off`).
    pub replans: Vec<R>,
    /// Realised − planned energy by cause.
    pub energy_breakdown: EnergyBreakdown,
    /// Energy credited back while braking, η·∫min(V·i, 0) dt with η =
    /// `robot.drive.regen_efficiency` (J, ≤ 0; included above).
    pub energy_regenerated_j: f64,
    /// Number of waiting slots in the plan.
    pub waiting_slots: usize,
    /// Realised energy of the waiting slots (J).
    pub energy_waiting_realised_j: f64,
    /// Planned energy of the waiting slots, c3·slot_s each (J).
    pub energy_waiting_planned_j: f64,
    /// The drive's electronics power P0 (W).
    pub electronics_power_w: f64,
    /// Realised throughput: bits delivered over K·Δt, (1/(KΔt))·∫ r dt over the physics
    /// steps, r from the true position and the fading of the current coherence block (DESIGN §7; bit/s).
    pub avg_rate_bps_realised: f64,
    /// The same time integral of the exact-mean-map rate along the realised path (bit/s).
    pub avg_rate_bps_map: f64,
    /// ∫ r dt of the realised rate (bit): the numerator of `avg_rate_bps_realised`.
    pub bits_delivered: f64,
    /// The realised rates at the K+1 slot instants, averaged as the plan averages them (the
    /// paper's eq. avg_rate unless told otherwise; bit/s).
    pub avg_rate_bps_realised_waypoints: f64,
    /// The exact-map rates at the slot instants along the realised path, averaged likewise
    /// (bit/s).
    pub avg_rate_bps_map_waypoints: f64,
    /// r_min (bit/s).
    pub rate_min_bps: f64,
    /// Realised throughput (the time integral) ≥ r_min.
    pub qos_met: bool,
    /// Every contact, in time order.
    pub collisions: Vec<CollisionRecord>,
    /// Contacts with obstacles.
    pub obstacle_collisions: usize,
    /// Contacts with walls.
    pub wall_collisions: usize,
    /// Collisions with blockers (the robot moving; DESIGN §11).
    pub blocker_collisions: usize,
    /// Blockers that touched the robot while it stood (not collisions).
    pub passive_contacts: usize,
    /// The least clearance to a blocker, signed distance minus the radius (m); None without
    /// blockers.
    pub min_clearance_blockers_m: Option<f64>,
    /// Time the robot→AP ray was blocked by a blocker (s).
    pub blockage_s: f64,
    /// Time the safety layer held the robot stopped while the plan moved (s).
    pub stopped_s: f64,
    /// Times the safety layer began to brake.
    pub safety_interventions: usize,
    /// How far the reference was behind the plan's clock at the end (s).
    pub reference_delay_s: f64,
    /// This episode's robot (present when the world has a `[disturbance]`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub disturbance: Option<super::disturbance::DrawnDisturbance>,
    /// Time of the first contact (s).
    pub first_collision_s: Option<f64>,
    /// Deepest penetration over the episode (m; 0 without contact).
    pub deepest_penetration_m: f64,
    /// Minimum over the steps of (signed distance to the nearest true ellipse − radius) (m);
    /// None without obstacles.
    pub min_clearance_m: Option<f64>,
    /// When the minimum clearance was reached (s).
    pub min_clearance_s: Option<f64>,
    /// RMS over the steps of the distance to the reference position (m).
    pub rms_tracking_error_m: f64,
    /// Maximum of that distance (m).
    pub max_tracking_error_m: f64,
    /// Maximum distance to q_k at the slot times k·slot_s (m).
    pub max_waypoint_error_m: f64,
    /// Distance from the final position to the last waypoint (m).
    pub final_error_m: f64,
    /// Steps in which the drive limits cut the force.
    pub saturated_steps: usize,
    /// The slot samples k = 0..K.
    pub slots: Vec<SlotSample>,
    /// The drive used.
    #[serde(skip)]
    pub drive: DcDrive,
}

impl<R> Episode<R> {
    /// Number of collisions (every contact but the passive ones).
    pub fn collision_count(&self) -> usize {
        self.collisions.iter().filter(|c| c.is_collision()).count()
    }

    /// Realised minus planned energy (J).
    pub fn energy_gap_j(&self) -> f64 {
        self.energy_realised_j - self.energy_planned_j
    }

    /// The part of the gap from the waiting slots (J): realised minus planned energy there.
    pub fn energy_gap_waiting_j(&self) -> f64 {
        self.energy_waiting_realised_j - self.energy_waiting_planned_j
    }
}

/// Runs one episode of `world` tracking `waypoints` (q_0..q_K at times k·`world.mission.slot_s`)
/// and reports to `observer`. The robot starts at rest at q_0.
pub fn run_episode(
    world: &World,
    waypoints: &[Vec2],
    opts: &EpisodeOptions,
    observer: &mut dyn EpisodeObserver,
) -> Result<Episode, SimError> {
    run_episode_replanning(world, waypoints, opts, observer, &mut ())
}

/// [`run_episode`] with a receding horizon: at every slot boundary 1 ≤ k < K, `replanner` may
/// replace q_k..q_K by a new plan from the robot's true state (q_k becomes the true position,
/// so the reference jumps to where the robot is and the tracking error restarts from 0).
pub fn run_episode_replanning<P: Replanner + ?Sized>(
    world: &World,
    waypoints: &[Vec2],
    opts: &EpisodeOptions,
    observer: &mut dyn EpisodeObserver<P::Record>,
    replanner: &mut P,
) -> Result<Episode<P::Record>, SimError> {
    if waypoints.len() < 2 {
        return Err(SimError::Waypoints(format!(
            "need at least 2 waypoints, got {}",
            waypoints.len()
        )));
    }
    if waypoints
        .iter()
        .any(|q| !(q.x.is_finite() && q.y.is_finite()))
    {
        return Err(SimError::Waypoints("a waypoint is not finite".into()));
    }
    EpisodeRunner::new(world, waypoints, opts)?.run(waypoints, observer, replanner)
}

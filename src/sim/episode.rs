//! One closed-loop episode: the robot starts at rest at q_0 and tracks the waypoints for K
//! slots in rapier2d; the drive's energy, the realised radio and the collisions are measured
//! every physics step, and emitted to an observer (telemetry, slots, collisions).

use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::motor::{DcDrive, DriveError, DriveOutput};
use super::physics::{Contact, PhysicsScene};
use super::tracker::{Tracker, TrackerGains};
use crate::cancel::CancelToken;
use crate::geometry::Vec2;
use crate::radio::{paper_average_rate_bps, FadingStats, LosState, RadioEnv};
use crate::trajectory::{ramp_window_s, Reference};
use crate::world::World;

/// A slot whose plan moves less than this is a waiting slot (m).
pub const WAITING_SLOT_M: f64 = 1e-3;

/// Below this speed the robot counts as at rest for the drive's stiction deadband (m/s).
pub const STICTION_SPEED_MPS: f64 = 1e-3;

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
}

/// The energy a plan charges for the velocity changes of the blended reference
/// ([`crate::trajectory::Reference::blended`]), beyond eq. en_mot. The simulator spreads each
/// change's energy evenly over its ramp window ([`crate::trajectory::ramp_window_s`]) to plan
/// energy over time; it knows nothing else of how the energy is modelled.
pub trait RampCost: std::fmt::Debug + Send + Sync {
    /// The energy of each of the K′ + 1 velocity changes of the reference through `tail` =
    /// q_k..q_K (K′ = K − k slots of `slot_s`) from start velocity `v0`, in time order (J;
    /// empty for fewer than two waypoints).
    fn ramp_energies_j(&self, tail: &[Vec2], v0: Vec2, slot_s: f64) -> Vec<f64>;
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

/// What an observer learns before the first step.
#[derive(Debug, Clone, Copy)]
pub struct EpisodeStart<'a> {
    /// The world.
    pub world: &'a World,
    /// The waypoints being tracked.
    pub waypoints: &'a [Vec2],
    /// The drive derived from the energy model.
    pub drive: &'a DcDrive,
    /// The obstacle polygons the physics uses.
    pub polygons: &'a [Vec<Vec2>],
    /// Physics steps of the episode.
    pub steps: usize,
}

/// A telemetry sample (at `sim.telemetry_hz`, and at every slot time).
#[derive(Debug, Clone, Copy, Serialize, schemars::JsonSchema)]
pub struct Telemetry {
    /// Simulation time (s).
    pub t_s: f64,
    /// Current slot k.
    pub slot: usize,
    /// Current fading block b = ⌊t/`radio.coherence_s`⌋ (the slot, by default).
    pub fading_block: usize,
    /// Robot position x (m).
    pub x_m: f64,
    /// Robot position y (m).
    pub y_m: f64,
    /// Reference position x (m).
    pub ref_x_m: f64,
    /// Reference position y (m).
    pub ref_y_m: f64,
    /// Speed (m/s).
    pub speed_mps: f64,
    /// Reference speed (m/s).
    pub ref_speed_mps: f64,
    /// Heading of the velocity, held while the robot is at rest (rad).
    pub heading_rad: f64,
    /// Heading of the reference velocity, held while the reference is at rest (rad).
    pub ref_heading_rad: f64,
    /// Motor voltage (V).
    pub voltage_v: f64,
    /// Motor current (A).
    pub current_a: f64,
    /// Electrical input power V·i + P0 (W).
    pub power_w: f64,
    /// The planned power (W): eq. en_mot of the current slot, plus the planned acceleration
    /// term spread over its ramps (`--energy-model drive`).
    pub power_planned_w: f64,
    /// Realised energy so far (J).
    pub energy_j: f64,
    /// Planned energy so far (J): eq. en_mot linear within a slot, plus the acceleration term
    /// linear over each ramp.
    pub energy_planned_j: f64,
    /// Realised SNR* with the fading draw of the current block (dB).
    pub snr_db: f64,
    /// Realised rate (bit/s).
    pub rate_bps: f64,
    /// Running paper average of the slot rates so far (bit/s).
    pub avg_rate_bps: f64,
    /// Running time average of the realised rate, bits delivered so far over the time so far
    /// (bit/s; the verdict is this at t = K·Δt).
    pub throughput_bps: f64,
    /// r_min (bit/s).
    pub rate_min_bps: f64,
    /// LOS robot→AP.
    pub los_ap: bool,
    /// LOS robot→IRS.
    pub los_irs: bool,
    /// Clearance to the nearest true ellipse minus the robot radius (m; NaN-free: the room
    /// diagonal when there are no obstacles).
    pub clearance_m: f64,
    /// Distance to the reference position (m).
    pub tracking_error_m: f64,
    /// True when the drive limits cut the commanded force.
    pub saturated: bool,
}

/// The realised radio at a slot time k·slot_s.
#[derive(Debug, Clone, Copy, Serialize, schemars::JsonSchema)]
pub struct SlotSample {
    /// k.
    pub k: usize,
    /// k·slot_s (s).
    pub t_s: f64,
    /// Robot position (m).
    pub position: [f64; 2],
    /// Waypoint q_k (m).
    pub waypoint: [f64; 2],
    /// LOS state from the simulated position.
    pub los_ap: bool,
    /// LOS robot→IRS.
    pub los_irs: bool,
    /// SNR* of the fading draw in force at the slot time, linear.
    pub snr: f64,
    /// Rate of this slot's draw (bit/s).
    pub rate_bps: f64,
    /// Rate of the exact mean map at the position (bit/s).
    pub map_rate_bps: f64,
    /// Realised energy of slot k−1→k (J; 0 for k = 0).
    pub energy_j: f64,
    /// Planned energy of slot k−1→k (J; 0 for k = 0): eq. en_mot, plus the part of the
    /// acceleration term whose ramps fall in it.
    pub energy_planned_j: f64,
    /// True when the plan does not move in slot k−1→k.
    pub waiting: bool,
}

/// One contact of the robot with an obstacle polygon or a wall (from first to last step of
/// true contact).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CollisionRecord {
    /// What was touched.
    pub contact: Contact,
    /// Time of the first step in contact (s).
    pub start_s: f64,
    /// Time of the first step out of contact again (s), if it ended.
    pub end_s: Option<f64>,
    /// Deepest penetration during the contact (m).
    pub max_depth_m: f64,
}

/// Where the realised energy departs from eq. en_mot, step by step (J; the five parts sum to
/// realised − en_mot of the slots as executed, exactly up to rounding; with
/// `--energy-model drive` the planned acceleration term predicts copper + work + braking). In a moving slot the step's power is
/// P0 + α·F² + F·v∥ (+ the braking power not credited), and the plan's is P_plan = eq. en_mot
/// of the slot per second; with F_ss(v) = f_c + b·v the force that holds speed v (0 at rest)
/// and P_ss(v) = P0 + α·F_ss² + F_ss·v the steady power at v (= c1v² + c2v + c3 for v > 0):
///
/// P − P_plan = [P_ss(|v|) − P_plan] + α(F² − F_ss²) + (F·v∥ − F_ss·|v|) + braking.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct EnergyBreakdown {
    /// ∫ P_ss(|v|) − P_plan over the moving slots: the speed profile actually driven against
    /// the plan's constant speeds (a varying speed costs more than its mean: c1·v² is convex;
    /// a longer path costs more).
    pub speed_profile_j: f64,
    /// ∫ α(F² − F_ss²): copper loss of the forces beyond steady motion (accelerating,
    /// correcting tracking errors).
    pub copper_j: f64,
    /// ∫ F·v∥ − F_ss·|v|: mechanical work beyond friction, the kinetic energy the drive puts
    /// in (negative where friction alone would brake harder than the drive does).
    pub work_j: f64,
    /// ∫ (1 − η)·|V·i| over braking steps: braking energy not credited back.
    pub braking_j: f64,
    /// Realised minus planned energy of the waiting slots (the drive draws P0 at rest, the
    /// plan charges c3).
    pub waiting_j: f64,
}

impl EnergyBreakdown {
    /// The sum of the parts: realised energy − eq. en_mot of the plan (J); with the drive
    /// energy model, the planned acceleration term is part of it.
    pub fn total_j(&self) -> f64 {
        self.speed_profile_j + self.copper_j + self.work_j + self.braking_j + self.waiting_j
    }
}

/// The robot's state at a slot boundary t = k·Δt, as a [`Replanner`] sees it.
#[derive(Debug, Clone, Copy)]
pub struct SlotState<'a> {
    /// The slot boundary k (1 ≤ k < K).
    pub k: usize,
    /// k·Δt (s).
    pub t_s: f64,
    /// True position (m).
    pub position: Vec2,
    /// True velocity (m/s).
    pub velocity: Vec2,
    /// Bits delivered so far, ∫₀^t r dt of the realised rate (bit).
    pub bits_delivered: f64,
    /// The plan in force, q_0..q_K (q_0..q_{k−1} as executed).
    pub waypoints: &'a [Vec2],
}

/// A new plan for the remaining slots, and the replanner's record of it.
#[derive(Debug, Clone)]
pub struct Replanned<R> {
    /// q_k..q_K (K − k + 1 points): the first is the robot's true position, the last the goal.
    pub waypoints: Vec<Vec2>,
    /// The replanner's record of the replan (kept in [`Episode::replans`]).
    pub record: R,
}

/// Decides at each slot boundary whether to change the remaining plan (receding horizon).
pub trait Replanner {
    /// What the replanner records of each replan (the episode keeps them in order).
    type Record;
    /// Called at every slot boundary 1 ≤ k < K, after the slot sample k. `None` keeps the plan.
    fn replan(&mut self, state: &SlotState<'_>) -> Option<Replanned<Self::Record>>;
}

/// Never replans.
impl Replanner for () {
    type Record = ();
    fn replan(&mut self, _state: &SlotState<'_>) -> Option<Replanned<()>> {
        None
    }
}

/// Receives what an episode does, as it happens. All methods default to doing nothing. `R` is
/// the replanner's record ([`Replanner::Record`]; `()` without replanning).
pub trait EpisodeObserver<R = ()> {
    /// Before the first step.
    fn start(&mut self, _start: &EpisodeStart<'_>) {}
    /// A telemetry sample.
    fn telemetry(&mut self, _t: &Telemetry) {}
    /// A slot sample (after the telemetry sample of the same time).
    fn slot(&mut self, _s: &SlotSample) {}
    /// A contact began (`end_s` is None) or ended.
    fn collision(&mut self, _c: &CollisionRecord, _t_s: f64) {}
    /// The remaining plan was replaced: `waypoints` is q_0..q_K now in force.
    fn replan(&mut self, _r: &R, _waypoints: &[Vec2]) {}
    /// After the last step.
    fn finish(&mut self, _e: &Episode<R>) {}
}

/// An observer that ignores everything.
impl<R> EpisodeObserver<R> for () {}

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
    /// Total number of contacts.
    pub fn collision_count(&self) -> usize {
        self.collisions.len()
    }

    /// Realised minus planned energy (J).
    pub fn energy_gap_j(&self) -> f64 {
        self.energy_realised_j - self.energy_planned_j
    }

    /// The part of the gap from the waiting slots (J): realised minus planned energy there.
    pub fn energy_gap_waiting_j(&self) -> f64 {
        self.energy_waiting_realised_j - self.energy_waiting_planned_j
    }

    /// The same episode with each replan record mapped by `f` (to hold the episodes of
    /// different replanners, or of none, as one type).
    pub fn map_replans<S>(self, f: impl FnMut(R) -> S) -> Episode<S> {
        Episode {
            step_s: self.step_s,
            sim_steps: self.sim_steps,
            slot_s: self.slot_s,
            energy_realised_j: self.energy_realised_j,
            energy_planned_j: self.energy_planned_j,
            energy_planned_initial_j: self.energy_planned_initial_j,
            energy_planned_acceleration_j: self.energy_planned_acceleration_j,
            replans: self.replans.into_iter().map(f).collect(),
            energy_breakdown: self.energy_breakdown,
            energy_regenerated_j: self.energy_regenerated_j,
            waiting_slots: self.waiting_slots,
            energy_waiting_realised_j: self.energy_waiting_realised_j,
            energy_waiting_planned_j: self.energy_waiting_planned_j,
            electronics_power_w: self.electronics_power_w,
            avg_rate_bps_realised: self.avg_rate_bps_realised,
            avg_rate_bps_map: self.avg_rate_bps_map,
            bits_delivered: self.bits_delivered,
            avg_rate_bps_realised_waypoints: self.avg_rate_bps_realised_waypoints,
            avg_rate_bps_map_waypoints: self.avg_rate_bps_map_waypoints,
            rate_min_bps: self.rate_min_bps,
            qos_met: self.qos_met,
            collisions: self.collisions,
            obstacle_collisions: self.obstacle_collisions,
            wall_collisions: self.wall_collisions,
            first_collision_s: self.first_collision_s,
            deepest_penetration_m: self.deepest_penetration_m,
            min_clearance_m: self.min_clearance_m,
            min_clearance_s: self.min_clearance_s,
            rms_tracking_error_m: self.rms_tracking_error_m,
            max_tracking_error_m: self.max_tracking_error_m,
            max_waypoint_error_m: self.max_waypoint_error_m,
            final_error_m: self.final_error_m,
            saturated_steps: self.saturated_steps,
            slots: self.slots,
            drive: self.drive,
        }
    }
}

/// The planned ramp energy over an episode's time (`EpisodeOptions::ramp_cost`):
/// each velocity change's β‖Δu‖² spread evenly over its ramp window, on top of `base` (what
/// was planned before the last replan).
#[derive(Debug, Clone, Default)]
struct PlannedRamps {
    base: f64,
    /// (start, end, energy) of each ramp.
    windows: Vec<(f64, f64, f64)>,
    total: f64,
}

impl PlannedRamps {
    /// The ramps of `tail` (q_k..q_K from time `t0_s`, starting at velocity `v0`; blends of
    /// 2·`tau_s`).
    fn of(
        cost: Option<&dyn RampCost>,
        tail: &[Vec2],
        t0_s: f64,
        v0: Vec2,
        (slot_s, tau_s): (f64, f64),
        base: f64,
    ) -> PlannedRamps {
        let Some(cost) = cost else {
            return PlannedRamps {
                base,
                windows: Vec::new(),
                total: base,
            };
        };
        let e = cost.ramp_energies_j(tail, v0, slot_s);
        let k = tail.len().saturating_sub(1);
        let windows: Vec<(f64, f64, f64)> = e
            .iter()
            .enumerate()
            .map(|(j, &ej)| {
                let (s, t) = ramp_window_s(j, k, t0_s, slot_s, tau_s);
                (s, t, ej)
            })
            .collect();
        PlannedRamps {
            base,
            total: base + e.iter().sum::<f64>(),
            windows,
        }
    }

    /// Planned acceleration energy up to time `t` (J).
    fn cum(&self, t: f64) -> f64 {
        self.windows.iter().fold(self.base, |acc, &(s, e, ej)| {
            acc + ej * ((t - s) / (e - s)).clamp(0.0, 1.0)
        })
    }

    /// Planned acceleration power at time `t` (W).
    fn power(&self, t: f64) -> f64 {
        self.windows
            .iter()
            .filter(|&&(s, e, _)| t >= s && t < e)
            .map(|&(s, e, ej)| ej / (e - s))
            .sum()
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
    let slot_s = world.mission.slot_s;
    let coherence_s = world.radio.coherence_s;
    let dt = world.sim.step_s;
    let drive = DcDrive::from_energy_model(&world.robot.energy, &world.robot.drive)?;
    let mut wps: Vec<Vec2> = waypoints.to_vec();
    let blend_s = world.sim.blend_s;
    // The reference from slot `first` on, from velocity v0 (sim.blend_s; module docs).
    let make_reference = |wps: &[Vec2], first: usize, v0: Vec2| {
        if blend_s > 0.0 {
            Reference::blended(wps, first, v0, slot_s, blend_s)
        } else {
            Reference::new(wps, slot_s)
        }
    };
    let mut reference = make_reference(&wps, 0, Vec2::zeros());
    let k_slots = reference.slots();
    let steps = (reference.duration_s() / dt).round() as usize;
    let slot_step = |k: usize| ((k as f64 * slot_s) / dt).round() as usize;
    let tel_every = ((1.0 / (world.sim.telemetry_hz * dt)).round() as usize).max(1);

    let mut scene = PhysicsScene::new(world, wps[0]);
    // Headings are held while the robot (or its reference) is at rest: it starts facing its
    // first move, and a stop does not snap it to 0.
    let first_move = waypoints
        .windows(2)
        .map(|w| w[1] - w[0])
        .find(|d| d.norm() > WAITING_SLOT_M);
    let mut heading_rad = first_move.map_or(0.0, |d| d.y.atan2(d.x));
    let mut ref_heading_rad = heading_rad;
    let mass = scene.mass_kg();
    let tracker = Tracker::new(
        opts.gains,
        mass,
        drive.coulomb_friction_n,
        drive.viscous_friction_nspm,
    );
    let env = RadioEnv::new(world);
    let energy_model = world.robot.energy;
    let slot_energies = |w: &[Vec2]| -> Vec<f64> {
        w.windows(2)
            .map(|w| energy_model.slot_energy_j((w[1] - w[0]).norm(), slot_s))
            .collect()
    };
    let mut planned_slot = slot_energies(&wps);
    let ramp_cost = opts.ramp_cost.as_deref();
    let ramp_times = (slot_s, 0.5 * blend_s);
    let mut ramps = PlannedRamps::of(ramp_cost, &wps, 0.0, Vec2::zeros(), ramp_times, 0.0);
    let energy_planned_initial_j: f64 = planned_slot.iter().sum::<f64>() + ramps.total;
    let mut ramps_at_slot = 0.0;
    let mut replans: Vec<P::Record> = Vec::new();
    let mut breakdown = EnergyBreakdown::default();
    let alpha = drive.alpha();
    let radius = world.robot.radius_m;
    let eta = world.robot.drive.regen_efficiency;
    let room_diag = (world.room_m[0].powi(2) + world.room_m[1].powi(2)).sqrt();

    observer.start(&EpisodeStart {
        world,
        waypoints,
        drive: &drive,
        polygons: scene.polygons(),
        steps,
    });

    let draw = |k: usize| {
        let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
        rng.set_stream(k as u64);
        FadingStats::draw(&mut rng, env.m, env.n)
    };
    let mut fading = draw(0);
    let mut fading_slot = 0usize;

    let mut energy = 0.0;
    let mut bits = 0.0;
    let mut map_bits = 0.0;
    let mut regen = 0.0;
    let mut energy_at_slot = 0.0;
    let mut slots: Vec<SlotSample> = Vec::with_capacity(k_slots + 1);
    let mut slot_rates: Vec<f64> = Vec::with_capacity(k_slots + 1);
    let mut map_rates: Vec<f64> = Vec::with_capacity(k_slots + 1);
    let mut collisions: Vec<CollisionRecord> = Vec::new();
    let mut active: Vec<(Contact, usize)> = Vec::new();
    let mut min_clear: Option<(f64, f64)> = None;
    let mut err_sq = 0.0;
    let mut err_max: f64 = 0.0;
    let mut wp_err_max: f64 = 0.0;
    let mut saturated_steps = 0usize;
    let mut last_out = DriveOutput {
        power_w: drive.electronics_power_w,
        ..DriveOutput::default()
    };
    let mut next_slot = 0usize;

    for n in 0..=steps {
        let t = n as f64 * dt;
        let q = scene.position();
        let v = scene.velocity();
        let (mut q_ref, mut v_ref) = reference.at(t);

        // Measurements of the state after n steps.
        let err = (q - q_ref).norm();
        err_sq += err * err;
        err_max = err_max.max(err);
        let is_slot = next_slot <= k_slots && n == slot_step(next_slot);
        let sampled = is_slot || n % tel_every == 0 || n == steps;
        // The exact clearance where it is reported (the samples) or could be a new minimum
        // (its lower bound is below the minimum so far); elsewhere it cannot matter.
        let clearance = if sampled
            || min_clear.is_none_or(|(m, _)| {
                crate::geometry::signed_distance_lower_bound(&world.obstacles, q)
                    .is_some_and(|lb| lb - radius < m)
            }) {
            crate::geometry::nearest_signed_distance(&world.obstacles, q).map(|d| d - radius)
        } else {
            None
        };
        if let Some(c) = clearance {
            if min_clear.is_none_or(|(m, _)| c < m) {
                min_clear = Some((c, t));
            }
        }

        let slot_now = ((t / slot_s + 1e-9).floor() as usize).min(k_slots);
        let block = (t / coherence_s + 1e-9).floor() as usize;
        if block != fading_slot {
            fading = draw(block);
            fading_slot = block;
        }
        // The links at the state after n steps: for the throughput integral (every step but
        // the last) and the samples below.
        let link = env.link(q);
        if sampled {
            let snr = env.snr(&link, &fading);
            let rate = env.rate_bps(snr);
            if is_slot {
                let k = next_slot;
                let map_rate = env.rate_bps(env.mean_snr(&link));
                slot_rates.push(rate);
                map_rates.push(map_rate);
                let (e_slot, e_plan, waiting) = if k == 0 {
                    (0.0, 0.0, false)
                } else {
                    (
                        energy - energy_at_slot,
                        planned_slot[k - 1] + (ramps.cum(t) - ramps_at_slot),
                        (wps[k] - wps[k - 1]).norm() < WAITING_SLOT_M,
                    )
                };
                energy_at_slot = energy;
                ramps_at_slot = ramps.cum(t);
                wp_err_max = wp_err_max.max((q - wps[k]).norm());
                slots.push(SlotSample {
                    k,
                    t_s: t,
                    position: [q.x, q.y],
                    waypoint: [wps[k].x, wps[k].y],
                    los_ap: link.los.ap,
                    los_irs: link.los.irs,
                    snr,
                    rate_bps: rate,
                    map_rate_bps: map_rate,
                    energy_j: e_slot,
                    energy_planned_j: e_plan,
                    waiting,
                });
            }
            let cur = (t / slot_s).floor() as usize;
            let full: f64 = planned_slot[..cur.min(k_slots)].iter().sum();
            let (partial, p_plan) = if cur < k_slots {
                let u = t / slot_s - cur as f64;
                (planned_slot[cur] * u, planned_slot[cur] / slot_s)
            } else {
                (0.0, 0.0)
            };
            if v.norm() > STICTION_SPEED_MPS {
                heading_rad = v.y.atan2(v.x);
            }
            if v_ref.norm() > STICTION_SPEED_MPS {
                ref_heading_rad = v_ref.y.atan2(v_ref.x);
            }
            let tel = Telemetry {
                t_s: t,
                slot: slot_now,
                fading_block: block,
                x_m: q.x,
                y_m: q.y,
                ref_x_m: q_ref.x,
                ref_y_m: q_ref.y,
                speed_mps: v.norm(),
                ref_speed_mps: v_ref.norm(),
                heading_rad,
                ref_heading_rad,
                voltage_v: last_out.voltage_v,
                current_a: last_out.current_a,
                power_w: last_out.power_w,
                power_planned_w: p_plan + ramps.power(t),
                energy_j: energy,
                energy_planned_j: full + partial + ramps.cum(t),
                snr_db: 10.0 * snr.max(1e-30).log10(),
                rate_bps: rate,
                avg_rate_bps: paper_average_rate_bps(&slot_rates),
                throughput_bps: if t > 0.0 { bits / t } else { rate },
                rate_min_bps: world.mission.rate_min_bps,
                los_ap: link.los.ap,
                los_irs: link.los.irs,
                clearance_m: clearance.unwrap_or(room_diag),
                tracking_error_m: err,
                saturated: last_out.saturated,
            };
            observer.telemetry(&tel);
            if is_slot {
                if let Some(s) = slots.last() {
                    observer.slot(s);
                }
            }
        }
        if is_slot {
            let k = next_slot;
            next_slot += 1;
            if k >= 1 && k < k_slots {
                let state = SlotState {
                    k,
                    t_s: t,
                    position: q,
                    velocity: v,
                    bits_delivered: bits,
                    waypoints: &wps,
                };
                if let Some(new) = replanner.replan(&state) {
                    if new.waypoints.len() != k_slots - k + 1
                        || new
                            .waypoints
                            .iter()
                            .any(|p| !(p.x.is_finite() && p.y.is_finite()))
                    {
                        return Err(SimError::Waypoints(format!(
                            "the replan at slot {k} gave {} waypoints (want {}, all finite)",
                            new.waypoints.len(),
                            k_slots - k + 1
                        )));
                    }
                    wps.truncate(k);
                    wps.extend_from_slice(&new.waypoints);
                    reference = make_reference(&wps, k, v);
                    (q_ref, v_ref) = reference.at(t);
                    ramps = PlannedRamps::of(ramp_cost, &wps[k..], t, v, ramp_times, ramps.cum(t));
                    let tail = slot_energies(&wps[k..]);
                    planned_slot.truncate(k);
                    planned_slot.extend(tail);
                    observer.replan(&new.record, &wps);
                    replans.push(new.record);
                }
            }
        }
        if n == steps {
            break;
        }
        // Throughput over [t_n, t_n + dt): the rate at the state after n steps with the
        // fading of the coherence block containing t_n (rectangle rule; the position moves < 2 cm per
        // 5 ms step at 3 m/s).
        bits += env.rate_bps(env.snr(&link, &fading)) * dt;
        map_bits += env.rate_bps(env.mean_snr(&link)) * dt;
        if opts.cancel.is_cancelled() {
            return Err(SimError::Interrupted { t_s: t });
        }

        // Control: the tracker's force, through the drive, along its direction.
        let f_cmd = if blend_s > 0.0 {
            tracker.force_with_acceleration(q_ref, v_ref, reference.acceleration(t), q, v)
        } else {
            tracker.force(q_ref, v_ref, q, v)
        };
        let mut f_mag = f_cmd.norm();
        // Nearly at rest, a force near or below the Coulomb friction moves the robot only by a
        // creep toward the breakaway point; the drive does not spend current on it (a 10%
        // margin keeps the PD loop from hovering at f_c), so a settled robot draws only P0.
        if v.norm() < STICTION_SPEED_MPS && f_mag <= 1.1 * drive.coulomb_friction_n {
            f_mag = 0.0;
        }
        let dir = if f_cmd.norm() > 1e-12 {
            f_cmd / f_cmd.norm()
        } else {
            Vec2::zeros()
        };
        let out = drive.command(f_mag, v.dot(&dir));
        if out.saturated {
            saturated_steps += 1;
        }
        let f_drive = dir * out.force_n;
        // Friction (Coulomb + viscous) opposes the motion; discretised so that it can stop the
        // robot but never push it backwards (stiction at rest, exact at constant speed).
        let v_pred = v + f_drive * (dt / mass);
        let sp = v_pred.norm();
        let f_fric = if sp > 1e-12 {
            let mag = drive.friction_n(v.norm()).min(mass * sp / dt);
            -v_pred * (mag / sp)
        } else {
            Vec2::zeros()
        };
        // ∫(V·i + P0) dt with the drive's output held over the step (the current follows the
        // voltage at once, the force is constant over the step); braking power V·i < 0 is
        // credited at robot.drive.regen_efficiency.
        let p_motor = out.power_w - drive.electronics_power_w;
        let credited = if p_motor < 0.0 {
            eta * p_motor
        } else {
            p_motor
        };
        energy += (drive.electronics_power_w + credited) * dt;
        regen += credited.min(0.0) * dt;
        // The step's part of realised − planned energy, by cause (EnergyBreakdown).
        let cur = ((t / slot_s + 1e-9).floor() as usize).min(k_slots - 1);
        let p_plan = planned_slot[cur] / slot_s;
        if (wps[cur + 1] - wps[cur]).norm() < WAITING_SLOT_M {
            breakdown.waiting_j += (drive.electronics_power_w + credited - p_plan) * dt;
        } else {
            let speed = v.norm();
            let f_ss = if speed > STICTION_SPEED_MPS {
                drive.friction_n(speed)
            } else {
                0.0
            };
            let p_ss = drive.electronics_power_w + alpha * f_ss * f_ss + f_ss * speed;
            breakdown.speed_profile_j += (p_ss - p_plan) * dt;
            breakdown.copper_j += alpha * (out.force_n * out.force_n - f_ss * f_ss) * dt;
            breakdown.work_j += (out.force_n * v.dot(&dir) - f_ss * speed) * dt;
            breakdown.braking_j += (credited - p_motor) * dt;
        }
        last_out = out;

        let touching = scene.step(f_drive + f_fric);
        let t1 = (n + 1) as f64 * dt;
        // Contacts that ended.
        let mut i = 0;
        while i < active.len() {
            let (c, idx) = active[i];
            if touching.iter().any(|(w, _)| *w == c) {
                i += 1;
            } else {
                collisions[idx].end_s = Some(t1);
                observer.collision(&collisions[idx], t1);
                active.swap_remove(i);
            }
        }
        for (c, depth) in touching {
            match active.iter().find(|(w, _)| *w == c) {
                Some(&(_, idx)) => {
                    let r = &mut collisions[idx];
                    r.max_depth_m = r.max_depth_m.max(depth);
                }
                None => {
                    collisions.push(CollisionRecord {
                        contact: c,
                        start_s: t1,
                        end_s: None,
                        max_depth_m: depth,
                    });
                    active.push((c, collisions.len() - 1));
                    if let Some(r) = collisions.last() {
                        observer.collision(r, t1);
                    }
                }
            }
        }
        active.sort_by_key(|(c, _)| *c);
    }

    let duration_s = steps as f64 * dt;
    let avg_real = bits / duration_s;
    let avg = opts
        .averaging
        .unwrap_or(crate::rate_model::Averaging::Paper);
    let waiting: Vec<&SlotSample> = slots.iter().filter(|s| s.waiting).collect();
    let final_pos = scene.position();
    let episode = Episode {
        step_s: dt,
        sim_steps: steps,
        slot_s,
        energy_realised_j: energy,
        energy_planned_j: planned_slot.iter().sum::<f64>() + ramps.total,
        energy_planned_acceleration_j: ramps.total,
        energy_planned_initial_j,
        replans,
        energy_breakdown: breakdown,
        energy_regenerated_j: regen,
        waiting_slots: waiting.len(),
        energy_waiting_realised_j: waiting.iter().map(|s| s.energy_j).sum(),
        energy_waiting_planned_j: waiting.iter().map(|s| s.energy_planned_j).sum(),
        electronics_power_w: drive.electronics_power_w,
        avg_rate_bps_realised: avg_real,
        avg_rate_bps_map: map_bits / duration_s,
        bits_delivered: bits,
        avg_rate_bps_realised_waypoints: avg.average(&slot_rates),
        avg_rate_bps_map_waypoints: avg.average(&map_rates),
        rate_min_bps: world.mission.rate_min_bps,
        qos_met: avg_real >= world.mission.rate_min_bps,
        obstacle_collisions: collisions
            .iter()
            .filter(|c| matches!(c.contact, Contact::Obstacle(_)))
            .count(),
        wall_collisions: collisions
            .iter()
            .filter(|c| matches!(c.contact, Contact::Wall(_)))
            .count(),
        first_collision_s: collisions.first().map(|c| c.start_s),
        deepest_penetration_m: collisions.iter().map(|c| c.max_depth_m).fold(0.0, f64::max),
        collisions,
        min_clearance_m: min_clear.map(|(c, _)| c),
        min_clearance_s: min_clear.map(|(_, t)| t),
        rms_tracking_error_m: (err_sq / (steps + 1) as f64).sqrt(),
        max_tracking_error_m: err_max,
        max_waypoint_error_m: wp_err_max,
        final_error_m: (final_pos - wps[k_slots]).norm(),
        saturated_steps,
        slots,
        drive,
    };
    observer.finish(&episode);
    Ok(episode)
}

/// The LOS state of a slot sample.
pub fn slot_los(s: &SlotSample) -> LosState {
    LosState {
        ap: s.los_ap,
        irs: s.los_irs,
    }
}

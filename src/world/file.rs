//! The world file format (serde), exactly as a person writes it: units of the file (dB, dBm,
//! degrees, Gbit/s), strict (unknown keys are errors). [`super::World`] is its validated SI form.
use serde::{Deserialize, Serialize};

/// The world file as written (dB, dBm, degrees and Gbps where a person writes them).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldFile {
    /// Scenario name, used in recording file names and figure titles.
    pub name: String,
    /// The room.
    pub room: RoomFile,
    /// The robot.
    pub robot: RobotFile,
    /// The access point.
    pub access_point: AccessPointFile,
    /// The intelligent reflecting surface.
    pub irs: IrsFile,
    /// Radio parameters.
    pub radio: RadioFile,
    /// Radio-map settings.
    pub radio_map: RadioMapFile,
    /// The mission: deadline and QoS.
    pub mission: MissionFile,
    /// Planner settings.
    pub planner: PlannerFile,
    /// Simulation settings (optional; defaults documented in `worlds/README.md`).
    #[serde(default)]
    pub sim: SimFile,
    /// Elliptic-cylinder obstacles (one `[[obstacle]]` table each; none is allowed).
    #[serde(default, rename = "obstacle")]
    pub obstacles: Vec<ObstacleFile>,
    /// Moving blockers: people and vehicles the planner does not know (one `[[blocker]]` table
    /// each; none by default).
    #[serde(default, rename = "blocker", skip_serializing_if = "Vec::is_empty")]
    pub blockers: Vec<BlockerFile>,
    /// How the simulated robot differs from its model, drawn per episode (absent: not at all).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disturbance: Option<DisturbanceFile>,
}

/// `[room]`
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoomFile {
    /// Width (x) and depth (y) in metres; the origin is a corner.
    pub size_m: [f64; 2],
}

/// `[robot]`
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotFile {
    /// Start position q_s (m).
    pub start_m: [f64; 2],
    /// Goal position q_d (m).
    pub goal_m: [f64; 2],
    /// Antenna height z_r (m).
    pub antenna_height_m: f64,
    /// Footprint radius (m).
    pub radius_m: f64,
    /// Mass (kg).
    pub mass_kg: f64,
    /// Maximum speed v_max (m/s).
    pub v_max_mps: f64,
    /// Motion power model P(v) = c1 v² + c2 v + c3 (W).
    pub energy: EnergyFile,
    /// DC-motor drive (optional; derived from c1..c3 by default).
    #[serde(default)]
    pub drive: DriveFile,
    /// The range sensor the safety layer uses (optional; defaults in `worlds/README.md`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<SensorFile>,
    /// The safety layer's reaction time, margin and braking (optional; defaults in
    /// `worlds/README.md`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub safety: Option<SafetyFile>,
}

/// `[robot.energy]`
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnergyFile {
    /// W·s²/m².
    pub c1: f64,
    /// W·s/m.
    pub c2: f64,
    /// W.
    pub c3: f64,
}

/// `[robot.drive]`: the one free choice of the DC-motor model and its limits.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriveFile {
    /// Viscous friction coefficient b (N·s/m), the free parameter of the DC-motor fit.
    pub viscous_friction_nspm: f64,
    /// Motor voltage limit (V).
    pub voltage_max_v: f64,
    /// Motor current limit (A).
    pub current_max_a: f64,
    /// Fraction of the braking power (V·i < 0) fed back and credited, in [0, 1].
    pub regen_efficiency: f64,
}

impl Default for DriveFile {
    fn default() -> Self {
        DriveFile {
            viscous_friction_nspm: 4.0,
            voltage_max_v: 48.0,
            current_max_a: 20.0,
            regen_efficiency: 0.0,
        }
    }
}

/// `[access_point]`
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccessPointFile {
    /// Position q_a on the floor plan (m).
    pub position_m: [f64; 2],
    /// Height z_a (m).
    pub height_m: f64,
    /// Number of antennas N.
    pub antennas: i64,
}

/// `[irs]`
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IrsFile {
    /// Position q_i on the floor plan (m).
    pub position_m: [f64; 2],
    /// Height z_i (m).
    pub height_m: f64,
    /// Number of reflecting elements M (0: no IRS).
    pub elements: i64,
}

/// `[radio]`
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RadioFile {
    /// System bandwidth B_w (Hz).
    pub bandwidth_hz: f64,
    /// Uplink transmit power p_t (dBm).
    pub tx_power_dbm: f64,
    /// Noise power σ² (dBm).
    pub noise_power_dbm: f64,
    /// Path loss at 1 m of the robot→AP and robot→IRS links (dB); ρ = 10^(−loss/10).
    pub reference_loss_db: f64,
    /// Path-loss exponent of a link whose 3D ray is clear.
    pub exponent_los: f64,
    /// Path-loss exponent of a link whose 3D ray an obstacle blocks.
    pub exponent_nlos: f64,
    /// Path-loss exponent of the IRS→AP link (always LOS).
    pub irs_ap_exponent: f64,
    /// Path loss at 1 m of the IRS→AP link (dB): γ² = 10^(−loss/10) d_ia^−exponent.
    pub irs_ap_reference_loss_db: f64,
    /// Coherence time of the small-scale fading (s): the simulation draws a new fading
    /// realisation every `coherence_s` (DESIGN §7). Absent: one block per slot (`slot_s`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coherence_s: Option<f64>,
}

/// `[radio_map]`
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RadioMapFile {
    /// Cell size of the radio map (m).
    pub resolution_m: f64,
    /// Fading realisations per cell of the Monte Carlo map.
    pub realizations: i64,
    /// Domain of the least-squares fit: "db" or "linear".
    #[serde(default)]
    pub fit_domain: FitDomain,
    /// Seed of the Monte Carlo map.
    #[serde(default)]
    pub seed: u64,
}

/// Domain in which the radio-map fit measures its residuals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum FitDomain {
    /// Residuals 10·log10(model) − 10·log10(map).
    #[default]
    Db,
    /// Relative residuals (model − map)/map in linear SNR.
    Linear,
}

/// `[mission]`
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MissionFile {
    /// Number of timeslots K (the deadline is K·slot_s).
    pub timeslots: i64,
    /// Timeslot length Δt (s).
    pub slot_s: f64,
    /// Minimum average uplink rate r_min (Gbit/s).
    pub rate_min_gbps: f64,
}

/// `[planner]`
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerFile {
    /// Safety factor d_s ≥ 1 of the inflated ellipse (q−q_c)ᵀP⁻¹(q−q_c) ≥ d_s.
    pub safety: f64,
    /// Trust-region radius T (m).
    pub trust_region_m: f64,
    /// Iteration limit N_it of Algorithm 1.
    pub max_iterations: i64,
    /// Relative energy tolerance ε of the stopping rule.
    pub tolerance: f64,
    /// Grid spacing of the time-expanded graph (m).
    pub graph_resolution_m: f64,
}

/// `[sim]`: closed-loop simulation settings.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimFile {
    /// Physics step (s); 0.01 (100 Hz) or finer.
    pub step_s: f64,
    /// Telemetry rate of the recording (Hz), at least 10.
    pub telemetry_hz: f64,
    /// Seed of the fading draws of an episode (overridden by `--seed`).
    pub seed: u64,
    /// Width of the velocity blend at each slot boundary of the reference trajectory (s):
    /// 0 tracks the plan's straight segments with their velocity jumps; absent: half a slot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub blend_s: Option<f64>,
}

impl Default for SimFile {
    fn default() -> Self {
        SimFile {
            step_s: 0.005,
            telemetry_hz: 20.0,
            seed: 0,
            blend_s: None,
        }
    }
}

/// `[[obstacle]]`
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleFile {
    /// Centre q_c (m).
    pub center_m: [f64; 2],
    /// Semi-axes (a, b) (m); a lies along the yaw direction.
    pub semi_axes_m: [f64; 2],
    /// Yaw of the first semi-axis from +x (degrees, counter-clockwise).
    #[serde(default)]
    pub yaw_deg: f64,
    /// Height (m).
    pub height_m: f64,
}

/// `[robot.sensor]`: a planar range sensor (a lidar) centred on the robot.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorFile {
    /// Range (m).
    pub range_m: f64,
    /// Field of view, centred on the direction of motion (degrees, at most 360).
    pub fov_deg: f64,
    /// True: a blocker is seen only where the static obstacles do not hide it (a line from the
    /// robot to its centre or to one of the ends of its widest chord clears every obstacle).
    pub occlusion: bool,
}

impl Default for SensorFile {
    fn default() -> Self {
        SensorFile {
            range_m: 8.0,
            fov_deg: 270.0,
            occlusion: true,
        }
    }
}

/// `[robot.safety]`: the reactive layer's stopping rule v·t_r + v²/(2·a) + margin ≤ gap.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyFile {
    /// Reaction time t_r: the tracker's lag and the sensor's latency (s).
    pub reaction_s: f64,
    /// Clearance kept from every body when stopped (m).
    pub margin_m: f64,
    /// Braking deceleration a the layer counts on (m/s²).
    pub decel_mps2: f64,
}

impl Default for SafetyFile {
    fn default() -> Self {
        SafetyFile {
            reaction_s: 0.3,
            margin_m: 0.15,
            decel_mps2: 2.0,
        }
    }
}

/// `[[blocker]]`: an elliptic cylinder that moves (a person, a forklift), with either a `path`
/// or a `walk`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockerFile {
    /// What it is: `person`, `forklift` or any label (recordings and metrics group by it).
    pub kind: String,
    /// Semi-axes (a, b) (m); a lies along the direction of motion.
    pub semi_axes_m: [f64; 2],
    /// Height (m).
    pub height_m: f64,
    /// A scripted path.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<BlockerPathFile>,
    /// A seeded random walk.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub walk: Option<BlockerWalkFile>,
}

/// `[blocker.path]`: waypoints followed at a constant speed.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockerPathFile {
    /// Waypoints of the centre (m), at least two.
    pub waypoints_m: Vec<[f64; 2]>,
    /// Speed along the path (m/s).
    pub speed_mps: f64,
    /// True: back to the first waypoint and round again; false: stop at the last.
    #[serde(default, rename = "loop")]
    pub looped: bool,
    /// Time it waits at the first waypoint before it sets off (s).
    #[serde(default)]
    pub start_s: f64,
}

/// `[blocker.walk]`: a random walk inside a rectangle, seeded per episode.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockerWalkFile {
    /// Opposite corners of the region the centre stays in (m).
    pub region_m: [[f64; 2]; 2],
    /// Where the centre starts (m).
    pub start_m: [f64; 2],
    /// Speed range (m/s): a new speed is drawn from it at every turn.
    pub speed_mps: [f64; 2],
    /// Largest heading change per second (degrees/s).
    pub turn_rate_dps: f64,
    /// Stream of this walk's draws (combined with the episode seed).
    #[serde(default)]
    pub seed: u64,
}

/// `[disturbance]`: ranges the simulated robot's parameters are drawn from, uniformly and once
/// per episode (a range `[x, x]` pins a value). Every field defaults to no disturbance.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceFile {
    /// Payload added to `robot.mass_kg` (kg).
    pub payload_kg: [f64; 2],
    /// Factor on the rolling (Coulomb) friction.
    pub rolling_friction_scale: [f64; 2],
    /// Factor on the motor torque constant k_t (= back-EMF constant).
    pub torque_constant_scale: [f64; 2],
    /// Factor on the winding resistance R.
    pub resistance_scale: [f64; 2],
    /// Battery internal resistance R_int (Ω): the supply sags to V_max − R_int·i.
    pub battery_resistance_ohm: [f64; 2],
    /// Share of the traction force lost to wheel slip, in [0, 1).
    pub wheel_slip: [f64; 2],
    /// Standard deviation of the initial position error (m, each axis).
    pub initial_position_sigma_m: f64,
    /// Noisy localisation: the tracker acts on a filtered estimate (absent: the true pose).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub localisation: Option<LocalisationFile>,
}

impl Default for DisturbanceFile {
    fn default() -> Self {
        DisturbanceFile {
            payload_kg: [0.0, 0.0],
            rolling_friction_scale: [1.0, 1.0],
            torque_constant_scale: [1.0, 1.0],
            resistance_scale: [1.0, 1.0],
            battery_resistance_ohm: [0.0, 0.0],
            wheel_slip: [0.0, 0.0],
            initial_position_sigma_m: 0.0,
            localisation: None,
        }
    }
}

/// `[disturbance.localisation]`: position fixes with Gaussian noise at a fixed rate.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocalisationFile {
    /// Standard deviation of a fix's position, each axis (m).
    pub position_sigma_m: f64,
    /// Standard deviation of a fix's heading (degrees).
    pub heading_sigma_deg: f64,
    /// Fixes per second (Hz).
    pub rate_hz: f64,
}

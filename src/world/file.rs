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

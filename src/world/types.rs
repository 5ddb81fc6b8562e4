//! The validated world's parts, in SI units (metres, seconds, watts, bit/s, radians).
use crate::geometry::Vec2;

use super::FitDomain;

/// The robot, in SI units.
#[derive(Debug, Clone)]
pub struct Robot {
    /// q_s (m).
    pub start_m: Vec2,
    /// q_d (m).
    pub goal_m: Vec2,
    /// z_r (m).
    pub antenna_height_m: f64,
    /// Footprint radius (m).
    pub radius_m: f64,
    /// Mass (kg).
    pub mass_kg: f64,
    /// v_max (m/s).
    pub v_max_mps: f64,
    /// P(v) = c1 v² + c2 v + c3.
    pub energy: EnergyModel,
    /// Drive settings.
    pub drive: DriveSettings,
    /// The range sensor of the safety layer.
    pub sensor: Sensor,
    /// The safety layer's stopping rule.
    pub safety: SafetySettings,
}

/// A planar range sensor centred on the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    /// Range (m).
    pub range_m: f64,
    /// Field of view centred on the direction of motion (rad, ≤ 2π).
    pub fov_rad: f64,
    /// True: the static obstacles hide the blockers behind them.
    pub occlusion: bool,
}

/// The safety layer's stopping rule v·t_r + v²/(2·a) + margin ≤ gap (DESIGN §11).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetySettings {
    /// Reaction time t_r (s).
    pub reaction_s: f64,
    /// Clearance kept when stopped (m).
    pub margin_m: f64,
    /// Braking deceleration a (m/s²).
    pub decel_mps2: f64,
}

/// Motion power model P(v) = c1 v² + c2 v + c3 (W), eq. (en_mot).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnergyModel {
    /// W·s²/m².
    pub c1: f64,
    /// W·s/m.
    pub c2: f64,
    /// W.
    pub c3: f64,
}

impl EnergyModel {
    /// Power at constant speed `v_mps` (W).
    pub fn power_w(&self, v_mps: f64) -> f64 {
        self.c1 * v_mps * v_mps + self.c2 * v_mps + self.c3
    }

    /// Energy of one slot of length `slot_s` covering distance `dist_m`: eq. (en_mot) term
    /// c1‖Δq‖²/Δt + c2‖Δq‖ + c3Δt (J).
    pub fn slot_energy_j(&self, dist_m: f64, slot_s: f64) -> f64 {
        self.c1 * dist_m * dist_m / slot_s + self.c2 * dist_m + self.c3 * slot_s
    }

    /// Energy of a waypoint path q_0..q_K with slots of `slot_s`: eq. (en_mot) (J).
    pub fn path_energy_j(&self, waypoints: &[Vec2], slot_s: f64) -> f64 {
        waypoints
            .windows(2)
            .map(|w| self.slot_energy_j((w[1] - w[0]).norm(), slot_s))
            .sum()
    }
}

/// DC-motor drive settings, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveSettings {
    /// Viscous friction b (N·s/m).
    pub viscous_friction_nspm: f64,
    /// Fraction of the braking power credited back (regenerative braking), in [0, 1].
    pub regen_efficiency: f64,
    /// Voltage limit (V).
    pub voltage_max_v: f64,
    /// Current limit (A).
    pub current_max_a: f64,
}

/// An antenna site: a position on the floor plan and a height.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Site {
    /// Position on the floor plan (m).
    pub position_m: Vec2,
    /// Height above the floor (m).
    pub height_m: f64,
}

impl Site {
    /// 3D distance from a robot antenna at `q` (floor plan) and height `z_r` (m).
    pub fn distance_m(&self, q: Vec2, z_r: f64) -> f64 {
        let dz = self.height_m - z_r;
        ((q - self.position_m).norm_squared() + dz * dz).sqrt()
    }
}

/// The access point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccessPoint {
    /// Where it is.
    pub site: Site,
    /// Number of antennas N.
    pub antennas: usize,
}

/// The IRS.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Irs {
    /// Where it is.
    pub site: Site,
    /// Number of reflecting elements M.
    pub elements: usize,
}

/// Radio parameters, in SI units (linear powers and gains).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Radio {
    /// B_w (Hz).
    pub bandwidth_hz: f64,
    /// p_t (W).
    pub tx_power_w: f64,
    /// σ² (W).
    pub noise_power_w: f64,
    /// ρ: path gain at 1 m of the robot→AP and robot→IRS links (linear, < 1).
    pub rho: f64,
    /// Exponent of a clear link.
    pub exponent_los: f64,
    /// Exponent of a blocked link.
    pub exponent_nlos: f64,
    /// Exponent of the IRS→AP link.
    pub irs_ap_exponent: f64,
    /// ρ_ia: path gain at 1 m of the IRS→AP link (linear).
    pub rho_irs_ap: f64,
    /// Coherence time of the fading in the simulation (s): `radio.coherence_s`, or the slot
    /// length when the file gives none.
    pub coherence_s: f64,
}

impl Radio {
    /// p_t/σ² (linear).
    pub fn snr_scale(&self) -> f64 {
        self.tx_power_w / self.noise_power_w
    }
}

/// Radio-map settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RadioMapSettings {
    /// Cell size (m).
    pub resolution_m: f64,
    /// Monte Carlo realisations per cell.
    pub realizations: usize,
    /// Fit domain.
    pub fit_domain: FitDomain,
    /// Monte Carlo seed.
    pub seed: u64,
}

/// The mission.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mission {
    /// K.
    pub timeslots: usize,
    /// Δt (s).
    pub slot_s: f64,
    /// r_min (bit/s).
    pub rate_min_bps: f64,
}

impl Mission {
    /// D_max = v_max·Δt (m).
    pub fn d_max_m(&self, v_max_mps: f64) -> f64 {
        v_max_mps * self.slot_s
    }

    /// r_min in Gbit/s, for reports and file names (the unit of the world file).
    pub fn rate_min_gbps(&self) -> f64 {
        self.rate_min_bps / 1e9
    }
}

/// Planner settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannerSettings {
    /// d_s.
    pub safety: f64,
    /// T (m).
    pub trust_region_m: f64,
    /// N_it.
    pub max_iterations: usize,
    /// ε.
    pub tolerance: f64,
    /// Graph grid spacing (m).
    pub graph_resolution_m: f64,
}

/// Simulation settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimSettings {
    /// Physics step (s).
    pub step_s: f64,
    /// Telemetry rate (Hz).
    pub telemetry_hz: f64,
    /// Fading seed.
    pub seed: u64,
    /// Velocity blend of the reference at each slot boundary (s; 0: the linear reference).
    pub blend_s: f64,
}

/// A moving blocker: an elliptic cylinder with a motion (DESIGN §11).
#[derive(Debug, Clone, PartialEq)]
pub struct Blocker {
    /// `person`, `forklift` or a label.
    pub kind: String,
    /// Semi-axes (a, b) (m); a along the direction of motion.
    pub semi_axes_m: [f64; 2],
    /// Height (m).
    pub height_m: f64,
    /// How it moves.
    pub motion: BlockerMotion,
}

/// How a blocker moves.
#[derive(Debug, Clone, PartialEq)]
pub enum BlockerMotion {
    /// Waypoints at a constant speed.
    Path {
        /// The centre's waypoints (m).
        waypoints: Vec<Vec2>,
        /// Speed (m/s).
        speed_mps: f64,
        /// Round and round (else it stops at the last waypoint).
        looped: bool,
        /// Wait at the first waypoint before setting off (s).
        start_s: f64,
    },
    /// A seeded random walk inside a rectangle.
    Walk {
        /// Lower-left and upper-right corners (m).
        region: [Vec2; 2],
        /// Start of the centre (m).
        start: Vec2,
        /// Speed range (m/s).
        speed_mps: [f64; 2],
        /// Largest heading change per second (rad/s).
        turn_rate_rad_s: f64,
        /// Stream of the walk's draws.
        seed: u64,
    },
}

/// A closed range [lo, hi] a parameter is drawn from uniformly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Least value.
    pub lo: f64,
    /// Largest value.
    pub hi: f64,
}

impl Range {
    /// The range [x, x].
    pub const fn pinned(x: f64) -> Range {
        Range { lo: x, hi: x }
    }

    /// True when the range holds one value.
    pub fn is_pinned(&self) -> bool {
        self.lo == self.hi
    }

    /// The value at `u` ∈ [0, 1] (lo + u·(hi − lo); exactly lo when pinned).
    pub fn at(&self, u: f64) -> f64 {
        if self.is_pinned() {
            self.lo
        } else {
            self.lo + u * (self.hi - self.lo)
        }
    }
}

/// How the simulated robot differs from its model (drawn per episode; all nominal by default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disturbance {
    /// Payload (kg).
    pub payload_kg: Range,
    /// Factor on the Coulomb friction.
    pub rolling_friction_scale: Range,
    /// Factor on k_t.
    pub torque_constant_scale: Range,
    /// Factor on R.
    pub resistance_scale: Range,
    /// Battery internal resistance (Ω).
    pub battery_resistance_ohm: Range,
    /// Share of the traction force lost to slip.
    pub wheel_slip: Range,
    /// σ of the initial position error, each axis (m).
    pub initial_position_sigma_m: f64,
    /// Noisy localisation (None: the tracker sees the true pose).
    pub localisation: Option<Localisation>,
}

impl Default for Disturbance {
    fn default() -> Self {
        Disturbance {
            payload_kg: Range::pinned(0.0),
            rolling_friction_scale: Range::pinned(1.0),
            torque_constant_scale: Range::pinned(1.0),
            resistance_scale: Range::pinned(1.0),
            battery_resistance_ohm: Range::pinned(0.0),
            wheel_slip: Range::pinned(0.0),
            initial_position_sigma_m: 0.0,
            localisation: None,
        }
    }
}

impl Disturbance {
    /// True when nothing is disturbed (every range pinned at its nominal value, no noise).
    pub fn is_nominal(&self) -> bool {
        *self == Disturbance::default()
    }
}

/// Position fixes with Gaussian noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Localisation {
    /// σ of a fix, each axis (m).
    pub position_sigma_m: f64,
    /// σ of a fix's heading (rad).
    pub heading_sigma_rad: f64,
    /// Fix rate (Hz).
    pub rate_hz: f64,
}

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

//! World files: the room, robot, access point, IRS, radio, mission, planner and simulation
//! settings and the obstacles of one scenario.
//!
//! A world is written in TOML (see `worlds/README.md` for every field) and read with
//! [`World::from_file`]. Everything inside [`World`] is in SI units (metres, seconds, watts,
//! bit/s, radians); dB, dBm, degrees and Gbps appear only in the file and are converted here.
//!
//! Parsing is strict: unknown keys, wrong types and missing fields are rejected by serde; the
//! values are then validated ([`World::validate`]) and every problem is reported as a
//! [`WorldError`] naming the file, the field (with line and column where known) and the reason.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::geometry::{EllipticCylinder, Vec2};

/// Largest world file accepted, in bytes (a world is a few kilobytes; anything larger is refused
/// before it is parsed).
pub const MAX_WORLD_FILE_BYTES: u64 = 1 << 20;

/// Largest number of radio-map cells accepted (a 500 × 300 map has 1.5e5; 2e7 cells need about
/// 0.5 GB of map memory). Larger grids are refused before anything is allocated.
pub const MAX_MAP_CELLS: f64 = 2.0e7;

/// Largest number of positions in the planner's graph grid (the paper world has 6000 at 0.5 m).
pub const MAX_GRAPH_NODES: f64 = 2.0e5;

/// Largest number of timeslots K.
pub const MAX_TIMESLOTS: usize = 100_000;

/// Largest number of IRS elements M.
pub const MAX_IRS_ELEMENTS: usize = 1 << 16;

/// Largest number of AP antennas N.
pub const MAX_AP_ANTENNAS: usize = 4096;

/// A problem with a world file, or with a value that overrides one of its fields.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The file could not be read.
    #[error("{file}: cannot read the world file: {reason}")]
    Io {
        /// The world file.
        file: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// The file is not valid TOML, or does not have the shape of a world (unknown key, wrong
    /// type, missing field).
    #[error("{}: {}", location(file, *line, *column), message)]
    Parse {
        /// The world file.
        file: PathBuf,
        /// 1-based line, where toml gives one.
        line: Option<usize>,
        /// 1-based column, where toml gives one.
        column: Option<usize>,
        /// toml's message (names the key or field).
        message: String,
    },
    /// A field has a value that is not allowed.
    #[error("{}: field `{field}`: {problem}", location(file, *line, *column))]
    Invalid {
        /// The world file (or `<command line>` for flag overrides).
        file: PathBuf,
        /// Dotted path of the field, e.g. `obstacle[2].semi_axes_m`.
        field: String,
        /// 1-based line of the field in the file, where it could be located.
        line: Option<usize>,
        /// 1-based column of the field in the file, where it could be located.
        column: Option<usize>,
        /// Why the value is rejected.
        problem: String,
    },
}

impl WorldError {
    /// The field named by the error, if any.
    pub fn field(&self) -> Option<&str> {
        match self {
            WorldError::Invalid { field, .. } => Some(field),
            _ => None,
        }
    }
}

fn location(file: &Path, line: Option<usize>, column: Option<usize>) -> String {
    match (line, column) {
        (Some(l), Some(c)) => format!("{}:{}:{}", file.display(), l, c),
        (Some(l), None) => format!("{}:{}", file.display(), l),
        _ => file.display().to_string(),
    }
}

// ---------------------------------------------------------------------------------------------
// The file format (serde), exactly as a person writes it.
// ---------------------------------------------------------------------------------------------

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
}

impl Default for DriveFile {
    fn default() -> Self {
        DriveFile {
            viscous_friction_nspm: 4.0,
            voltage_max_v: 48.0,
            current_max_a: 20.0,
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
}

impl Default for SimFile {
    fn default() -> Self {
        SimFile {
            step_s: 0.005,
            telemetry_hz: 20.0,
            seed: 0,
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

// ---------------------------------------------------------------------------------------------
// The validated world, in SI units.
// ---------------------------------------------------------------------------------------------

/// A validated world, in SI units.
#[derive(Debug, Clone)]
pub struct World {
    /// Scenario name.
    pub name: String,
    /// Where the world was read from (for messages).
    pub source: PathBuf,
    /// Room width and depth (m).
    pub room_m: [f64; 2],
    /// The robot.
    pub robot: Robot,
    /// The access point.
    pub access_point: AccessPoint,
    /// The IRS.
    pub irs: Irs,
    /// Radio parameters.
    pub radio: Radio,
    /// Radio-map settings.
    pub radio_map: RadioMapSettings,
    /// Mission.
    pub mission: Mission,
    /// Planner settings.
    pub planner: PlannerSettings,
    /// Simulation settings.
    pub sim: SimSettings,
    /// Obstacles.
    pub obstacles: Vec<EllipticCylinder>,
    /// The file as written (kept to report field locations and to re-validate overrides).
    pub file: WorldFile,
    text: String,
}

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
}

/// dB (a loss or a gain ratio) to a linear power ratio: 10^(x/10).
pub fn db_to_linear(db: f64) -> f64 {
    10f64.powf(db / 10.0)
}

/// Linear power ratio to dB.
pub fn linear_to_db(x: f64) -> f64 {
    10.0 * x.log10()
}

/// dBm to watts.
pub fn dbm_to_w(dbm: f64) -> f64 {
    1e-3 * db_to_linear(dbm)
}

impl World {
    /// Reads and validates a world file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<World, WorldError> {
        let path = path.as_ref();
        let io = |reason: String| WorldError::Io {
            file: path.to_path_buf(),
            reason,
        };
        let meta = std::fs::metadata(path).map_err(|e| io(e.to_string()))?;
        if meta.is_dir() {
            return Err(io("it is a directory, not a file".into()));
        }
        if meta.len() > MAX_WORLD_FILE_BYTES {
            return Err(io(format!(
                "it is {} bytes; a world file is at most {} bytes",
                meta.len(),
                MAX_WORLD_FILE_BYTES
            )));
        }
        let bytes = std::fs::read(path).map_err(|e| io(e.to_string()))?;
        let text = String::from_utf8(bytes).map_err(|e| {
            io(format!(
                "it is not UTF-8 text (byte {})",
                e.utf8_error().valid_up_to()
            ))
        })?;
        World::from_str_named(&text, path)
    }

    /// Parses and validates world text; `path` only names it in messages.
    pub fn from_str_named(text: &str, path: &Path) -> Result<World, WorldError> {
        if text.trim().is_empty() {
            return Err(WorldError::Io {
                file: path.to_path_buf(),
                reason: "the file is empty".into(),
            });
        }
        let file: WorldFile = toml::from_str(text).map_err(|e| {
            let (line, column) = match e.span() {
                Some(span) => {
                    let (l, c) = line_col(text, span.start);
                    (Some(l), Some(c))
                }
                None => (None, None),
            };
            let mut message = e.message().trim().to_string();
            if let Some(field) = line.and_then(|l| field_at_line(text, l)) {
                if !message.contains(&field) {
                    message = format!("field `{field}`: {message}");
                }
            }
            WorldError::Parse {
                file: path.to_path_buf(),
                line,
                column,
                message,
            }
        })?;
        World::from_parts(file, text.to_string(), path.to_path_buf())
    }

    /// Builds a world from a parsed file and validates it.
    pub fn from_parts(file: WorldFile, text: String, source: PathBuf) -> Result<World, WorldError> {
        let v = Validator {
            file: &source,
            text: &text,
        };
        v.check(&file)?;
        let f = &file;
        let obstacles = f
            .obstacles
            .iter()
            .map(|o| {
                EllipticCylinder::new(
                    Vec2::new(o.center_m[0], o.center_m[1]),
                    o.semi_axes_m,
                    o.yaw_deg.to_radians(),
                    o.height_m,
                )
            })
            .collect::<Vec<_>>();
        let world = World {
            name: f.name.clone(),
            source: source.clone(),
            room_m: f.room.size_m,
            robot: Robot {
                start_m: v2(f.robot.start_m),
                goal_m: v2(f.robot.goal_m),
                antenna_height_m: f.robot.antenna_height_m,
                radius_m: f.robot.radius_m,
                mass_kg: f.robot.mass_kg,
                v_max_mps: f.robot.v_max_mps,
                energy: EnergyModel {
                    c1: f.robot.energy.c1,
                    c2: f.robot.energy.c2,
                    c3: f.robot.energy.c3,
                },
                drive: DriveSettings {
                    viscous_friction_nspm: f.robot.drive.viscous_friction_nspm,
                    voltage_max_v: f.robot.drive.voltage_max_v,
                    current_max_a: f.robot.drive.current_max_a,
                },
            },
            access_point: AccessPoint {
                site: Site {
                    position_m: v2(f.access_point.position_m),
                    height_m: f.access_point.height_m,
                },
                antennas: f.access_point.antennas as usize,
            },
            irs: Irs {
                site: Site {
                    position_m: v2(f.irs.position_m),
                    height_m: f.irs.height_m,
                },
                elements: f.irs.elements as usize,
            },
            radio: Radio {
                bandwidth_hz: f.radio.bandwidth_hz,
                tx_power_w: dbm_to_w(f.radio.tx_power_dbm),
                noise_power_w: dbm_to_w(f.radio.noise_power_dbm),
                rho: db_to_linear(-f.radio.reference_loss_db),
                exponent_los: f.radio.exponent_los,
                exponent_nlos: f.radio.exponent_nlos,
                irs_ap_exponent: f.radio.irs_ap_exponent,
                rho_irs_ap: db_to_linear(-f.radio.irs_ap_reference_loss_db),
            },
            radio_map: RadioMapSettings {
                resolution_m: f.radio_map.resolution_m,
                realizations: f.radio_map.realizations as usize,
                fit_domain: f.radio_map.fit_domain,
                seed: f.radio_map.seed,
            },
            mission: Mission {
                timeslots: f.mission.timeslots as usize,
                slot_s: f.mission.slot_s,
                rate_min_bps: f.mission.rate_min_gbps * 1e9,
            },
            planner: PlannerSettings {
                safety: f.planner.safety,
                trust_region_m: f.planner.trust_region_m,
                max_iterations: f.planner.max_iterations as usize,
                tolerance: f.planner.tolerance,
                graph_resolution_m: f.planner.graph_resolution_m,
            },
            sim: SimSettings {
                step_s: f.sim.step_s,
                telemetry_hz: f.sim.telemetry_hz,
                seed: f.sim.seed,
            },
            obstacles,
            file,
            text,
        };
        Ok(world)
    }

    /// A copy with some fields of the file replaced (command-line overrides), validated again.
    /// Errors name the flag through `flag` (e.g. `--irs-elements`).
    pub fn with_overrides(&self, o: &Overrides) -> Result<World, WorldError> {
        let mut file = self.file.clone();
        if let Some(m) = o.irs_elements {
            file.irs.elements = m;
        }
        if let Some(r) = o.rate_min_gbps {
            file.mission.rate_min_gbps = r;
        }
        if let Some(s) = o.seed {
            file.sim.seed = s;
        }
        World::from_parts(file, self.text.clone(), self.source.clone()).map_err(|e| match e {
            WorldError::Invalid { field, problem, .. } => {
                let flag = match field.as_str() {
                    "irs.elements" if o.irs_elements.is_some() => Some("--irs-elements"),
                    "mission.rate_min_gbps" if o.rate_min_gbps.is_some() => Some("--rmin-gbps"),
                    _ => None,
                };
                match flag {
                    Some(flag) => WorldError::Invalid {
                        file: PathBuf::from("<command line>"),
                        field: flag.to_string(),
                        line: None,
                        column: None,
                        problem,
                    },
                    None => {
                        let (line, column) = locate_field(&self.text, &field).unzip();
                        WorldError::Invalid {
                            file: self.source.clone(),
                            field,
                            line,
                            column,
                            problem,
                        }
                    }
                }
            }
            other => other,
        })
    }

    /// The deadline K·Δt (s).
    pub fn deadline_s(&self) -> f64 {
        self.mission.timeslots as f64 * self.mission.slot_s
    }

    /// D_max = v_max·Δt (m).
    pub fn d_max_m(&self) -> f64 {
        self.mission.d_max_m(self.robot.v_max_mps)
    }

    /// True when `q` lies in the room.
    pub fn in_room(&self, q: Vec2) -> bool {
        q.x >= 0.0 && q.y >= 0.0 && q.x <= self.room_m[0] && q.y <= self.room_m[1]
    }

    /// True when `q` is outside every inflated ellipse, (q−q_c)ᵀP⁻¹(q−q_c) ≥ d_s (Con_Ob).
    pub fn is_free(&self, q: Vec2) -> bool {
        self.obstacles
            .iter()
            .all(|o| o.quad_form(q) >= self.planner.safety)
    }

    /// Number of radio-map cells along x and y.
    pub fn map_cells(&self) -> (usize, usize) {
        let r = self.radio_map.resolution_m;
        (
            (self.room_m[0] / r).round().max(1.0) as usize,
            (self.room_m[1] / r).round().max(1.0) as usize,
        )
    }
}

/// Values given on the command line that replace fields of the world file.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// `--irs-elements M`.
    pub irs_elements: Option<i64>,
    /// `--rmin-gbps R`.
    pub rate_min_gbps: Option<f64>,
    /// `--seed S`.
    pub seed: Option<u64>,
}

fn v2(a: [f64; 2]) -> Vec2 {
    Vec2::new(a[0], a[1])
}

/// 1-based line and column of byte offset `at` in `text`.
fn line_col(text: &str, at: usize) -> (usize, usize) {
    let mut at = at.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |s| s.chars().count()) + 1;
    (line, col)
}

/// Finds the line and column of a field given by its dotted path (`robot.start_m`,
/// `obstacle[2].height_m`) in world text written with ordinary tables and `[[obstacle]]` arrays.
/// Returns `None` where the field is not written in the file (a default) or cannot be found.
pub fn locate_field(text: &str, path: &str) -> Option<(usize, usize)> {
    let mut table = String::new();
    let mut counts: std::collections::HashMap<String, usize> = Default::default();
    for (n, raw) in text.lines().enumerate() {
        let line = raw.trim_start();
        let indent = raw.len() - line.len();
        if let Some(rest) = line.strip_prefix("[[") {
            let name = rest.split("]]").next()?.trim().to_string();
            let i = counts.entry(name.clone()).or_insert(0);
            table = format!("{name}[{i}]");
            *i += 1;
            if table == path {
                return Some((n + 1, indent + 1));
            }
            continue;
        }
        if let Some(rest) = line.strip_prefix('[') {
            table = rest.split(']').next()?.trim().to_string();
            if table == path {
                return Some((n + 1, indent + 1));
            }
            continue;
        }
        if let Some(eq) = line.find('=') {
            let key = line[..eq].trim().trim_matches('"');
            if key.is_empty() || key.starts_with('#') {
                continue;
            }
            let full = if table.is_empty() {
                key.to_string()
            } else {
                format!("{table}.{key}")
            };
            if full == path {
                return Some((n + 1, indent + 1));
            }
        }
    }
    None
}

/// The dotted path of the key or table written on 1-based `line` (the inverse of
/// [`locate_field`]), e.g. `robot.mass_kg` or `obstacle[1]`.
pub fn field_at_line(text: &str, line: usize) -> Option<String> {
    let mut table = String::new();
    let mut counts: std::collections::HashMap<String, usize> = Default::default();
    for (n, raw) in text.lines().enumerate() {
        let l = raw.trim_start();
        let here = n + 1 == line;
        if let Some(rest) = l.strip_prefix("[[") {
            let name = rest.split("]]").next()?.trim().to_string();
            let i = counts.entry(name.clone()).or_insert(0);
            table = format!("{name}[{i}]");
            *i += 1;
        } else if let Some(rest) = l.strip_prefix('[') {
            table = rest.split(']').next()?.trim().to_string();
        } else if here {
            let key = l.split('=').next()?.trim().trim_matches('"');
            if key.is_empty() || key.starts_with('#') {
                return (!table.is_empty()).then(|| table.clone());
            }
            return Some(if table.is_empty() {
                key.to_string()
            } else {
                format!("{table}.{key}")
            });
        }
        if here {
            return (!table.is_empty()).then(|| table.clone());
        }
    }
    None
}

struct Validator<'a> {
    file: &'a Path,
    text: &'a str,
}

impl Validator<'_> {
    fn err(&self, field: &str, problem: impl fmt::Display) -> WorldError {
        let (line, column) = locate_field(self.text, field).unzip();
        WorldError::Invalid {
            file: self.file.to_path_buf(),
            field: field.to_string(),
            line,
            column,
            problem: problem.to_string(),
        }
    }

    fn finite(&self, field: &str, x: f64) -> Result<f64, WorldError> {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(field, format!("must be a finite number, got {x}")))
        }
    }

    fn positive(&self, field: &str, x: f64) -> Result<f64, WorldError> {
        self.finite(field, x)?;
        if x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(field, format!("must be greater than zero, got {x}")))
        }
    }

    fn non_negative(&self, field: &str, x: f64) -> Result<f64, WorldError> {
        self.finite(field, x)?;
        if x >= 0.0 {
            Ok(x)
        } else {
            Err(self.err(field, format!("must not be negative, got {x}")))
        }
    }

    fn pair(&self, field: &str, p: [f64; 2]) -> Result<Vec2, WorldError> {
        self.finite(field, p[0])?;
        self.finite(field, p[1])?;
        Ok(v2(p))
    }

    fn int_range(&self, field: &str, x: i64, lo: i64, hi: i64) -> Result<i64, WorldError> {
        if x < lo || x > hi {
            Err(self.err(
                field,
                format!("must be an integer from {lo} to {hi}, got {x}"),
            ))
        } else {
            Ok(x)
        }
    }

    fn check(&self, f: &WorldFile) -> Result<(), WorldError> {
        if f.name.trim().is_empty() {
            return Err(self.err("name", "must not be empty"));
        }
        if f.name.contains(['/', '\\', '\0']) {
            return Err(self.err("name", "must not contain '/', '\\' or NUL (it names files)"));
        }
        let w = self.positive("room.size_m", f.room.size_m[0])?;
        let h = self.positive("room.size_m", f.room.size_m[1])?;
        let in_room = |q: Vec2| q.x >= 0.0 && q.y >= 0.0 && q.x <= w && q.y <= h;

        // Robot.
        let r = &f.robot;
        let start = self.pair("robot.start_m", r.start_m)?;
        let goal = self.pair("robot.goal_m", r.goal_m)?;
        let z_r = self.non_negative("robot.antenna_height_m", r.antenna_height_m)?;
        let radius = self.positive("robot.radius_m", r.radius_m)?;
        self.positive("robot.mass_kg", r.mass_kg)?;
        let v_max = self.positive("robot.v_max_mps", r.v_max_mps)?;
        self.positive("robot.energy.c1", r.energy.c1)?;
        self.non_negative("robot.energy.c2", r.energy.c2)?;
        self.non_negative("robot.energy.c3", r.energy.c3)?;
        self.positive(
            "robot.drive.viscous_friction_nspm",
            r.drive.viscous_friction_nspm,
        )?;
        self.positive("robot.drive.voltage_max_v", r.drive.voltage_max_v)?;
        self.positive("robot.drive.current_max_a", r.drive.current_max_a)?;
        for (field, q) in [("robot.start_m", start), ("robot.goal_m", goal)] {
            if !(q.x >= radius && q.y >= radius && q.x <= w - radius && q.y <= h - radius) {
                return Err(self.err(
                    field,
                    format!(
                        "({}, {}) is not inside the {w} × {h} m room with the robot radius \
                         {radius} m to spare",
                        q.x, q.y
                    ),
                ));
            }
        }

        // Sites.
        let ap = self.pair("access_point.position_m", f.access_point.position_m)?;
        let z_a = self.positive("access_point.height_m", f.access_point.height_m)?;
        self.int_range(
            "access_point.antennas",
            f.access_point.antennas,
            1,
            MAX_AP_ANTENNAS as i64,
        )?;
        let irs = self.pair("irs.position_m", f.irs.position_m)?;
        let z_i = self.positive("irs.height_m", f.irs.height_m)?;
        self.int_range("irs.elements", f.irs.elements, 0, MAX_IRS_ELEMENTS as i64)?;
        for (field, q) in [("access_point.position_m", ap), ("irs.position_m", irs)] {
            if !in_room(q) {
                return Err(self.err(
                    field,
                    format!("({}, {}) is outside the {w} × {h} m room", q.x, q.y),
                ));
            }
        }
        for (field, z) in [("access_point.height_m", z_a), ("irs.height_m", z_i)] {
            if (z - z_r).abs() < 1e-6 {
                return Err(self.err(
                    field,
                    format!("equals the robot antenna height {z_r} m; the 3D link geometry needs them apart"),
                ));
            }
        }

        // Radio.
        let ra = &f.radio;
        self.positive("radio.bandwidth_hz", ra.bandwidth_hz)?;
        self.finite("radio.tx_power_dbm", ra.tx_power_dbm)?;
        self.finite("radio.noise_power_dbm", ra.noise_power_dbm)?;
        self.non_negative("radio.reference_loss_db", ra.reference_loss_db)?;
        self.positive("radio.exponent_los", ra.exponent_los)?;
        self.positive("radio.exponent_nlos", ra.exponent_nlos)?;
        self.positive("radio.irs_ap_exponent", ra.irs_ap_exponent)?;
        self.non_negative(
            "radio.irs_ap_reference_loss_db",
            ra.irs_ap_reference_loss_db,
        )?;
        for (field, x) in [
            ("radio.tx_power_dbm", ra.tx_power_dbm),
            ("radio.noise_power_dbm", ra.noise_power_dbm),
        ] {
            if x.abs() > 300.0 {
                return Err(self.err(
                    field,
                    format!("{x} dBm is not a physical power (|x| ≤ 300)"),
                ));
            }
        }
        for (field, x) in [
            ("radio.reference_loss_db", ra.reference_loss_db),
            (
                "radio.irs_ap_reference_loss_db",
                ra.irs_ap_reference_loss_db,
            ),
        ] {
            if x > 300.0 {
                return Err(self.err(field, format!("{x} dB is not a physical loss (≤ 300)")));
            }
        }
        for (field, x) in [
            ("radio.exponent_los", ra.exponent_los),
            ("radio.exponent_nlos", ra.exponent_nlos),
            ("radio.irs_ap_exponent", ra.irs_ap_exponent),
        ] {
            if x > 10.0 {
                return Err(self.err(
                    field,
                    format!("a path-loss exponent of {x} is not physical (≤ 10)"),
                ));
            }
        }

        // Radio map.
        let m = &f.radio_map;
        let res = self.positive("radio_map.resolution_m", m.resolution_m)?;
        let cells = (w / res).round() * (h / res).round();
        if !(cells <= MAX_MAP_CELLS) {
            return Err(self.err(
                "radio_map.resolution_m",
                format!(
                    "{res} m over a {w} × {h} m room needs {cells:.3e} cells; at most {MAX_MAP_CELLS:.0e} are allowed"
                ),
            ));
        }
        if res > w.min(h) {
            return Err(self.err(
                "radio_map.resolution_m",
                format!("{res} m is larger than the room ({w} × {h} m)"),
            ));
        }
        self.int_range("radio_map.realizations", m.realizations, 1, 100_000_000)?;

        // Mission.
        let mi = &f.mission;
        let k = self.int_range("mission.timeslots", mi.timeslots, 1, MAX_TIMESLOTS as i64)?;
        let slot = self.positive("mission.slot_s", mi.slot_s)?;
        let rmin = self.non_negative("mission.rate_min_gbps", mi.rate_min_gbps)?;
        if rmin > 1e6 {
            // Found by tests/fuzz_world.rs: 1e308 Gbit/s overflowed to an infinite bit/s.
            return Err(self.err(
                "mission.rate_min_gbps",
                format!("{rmin} Gbit/s is not a rate (at most 1e6)"),
            ));
        }
        let reach = k as f64 * v_max * slot;
        let dist = (goal - start).norm();
        if dist > reach {
            return Err(self.err(
                "robot.goal_m",
                format!(
                    "is {dist:.3} m from the start, farther than the {reach:.3} m the robot can \
                     cover by the deadline (timeslots × v_max_mps × slot_s = {k} × {v_max} × {slot})"
                ),
            ));
        }

        // Planner.
        let p = &f.planner;
        let ds = self.finite("planner.safety", p.safety)?;
        if ds < 1.0 {
            return Err(self.err(
                "planner.safety",
                format!("must be at least 1 (d_s ≥ 1), got {ds}"),
            ));
        }
        self.positive("planner.trust_region_m", p.trust_region_m)?;
        self.int_range("planner.max_iterations", p.max_iterations, 1, 1_000_000)?;
        self.positive("planner.tolerance", p.tolerance)?;
        let g = self.positive("planner.graph_resolution_m", p.graph_resolution_m)?;
        let nodes = (w / g + 1.0) * (h / g + 1.0);
        if !(nodes <= MAX_GRAPH_NODES) {
            return Err(self.err(
                "planner.graph_resolution_m",
                format!(
                    "{g} m over a {w} × {h} m room needs {nodes:.3e} graph positions; at most {MAX_GRAPH_NODES:.0e} are allowed"
                ),
            ));
        }
        if g > v_max * slot {
            return Err(self.err(
                "planner.graph_resolution_m",
                format!(
                    "{g} m is larger than D_max = v_max_mps × slot_s = {} m: no graph edge could leave a node",
                    v_max * slot
                ),
            ));
        }

        // Simulation.
        let s = &f.sim;
        let step = self.positive("sim.step_s", s.step_s)?;
        if step > 0.01 {
            return Err(self.err(
                "sim.step_s",
                format!("must be 0.01 s (100 Hz) or finer, got {step}"),
            ));
        }
        if step < 1e-5 {
            return Err(self.err(
                "sim.step_s",
                format!("{step} s is too fine (at least 1e-5 s)"),
            ));
        }
        let tel = self.positive("sim.telemetry_hz", s.telemetry_hz)?;
        if tel < 10.0 || tel > 1.0 / step {
            return Err(self.err(
                "sim.telemetry_hz",
                format!(
                    "must be between 10 Hz and the physics rate {} Hz, got {tel}",
                    1.0 / step
                ),
            ));
        }
        if k as f64 * slot / step > 5.0e7 {
            return Err(self.err(
                "sim.step_s",
                format!(
                    "the episode would need {:.3e} physics steps; at most 5e7",
                    k as f64 * slot / step
                ),
            ));
        }

        // Obstacles.
        let mut built = Vec::with_capacity(f.obstacles.len());
        for (i, o) in f.obstacles.iter().enumerate() {
            let at = |name: &str| format!("obstacle[{i}].{name}");
            let c = self.pair(&at("center_m"), o.center_m)?;
            self.positive(&at("semi_axes_m"), o.semi_axes_m[0])?;
            self.positive(&at("semi_axes_m"), o.semi_axes_m[1])?;
            self.finite(&at("yaw_deg"), o.yaw_deg)?;
            let oh = self.positive(&at("height_m"), o.height_m)?;
            if !in_room(c) {
                return Err(self.err(
                    &at("center_m"),
                    format!("({}, {}) is outside the room", c.x, c.y),
                ));
            }
            if oh >= z_a {
                return Err(self.err(
                    &at("height_m"),
                    format!("{oh} m is not below the access point height {z_a} m"),
                ));
            }
            built.push(EllipticCylinder::new(
                c,
                o.semi_axes_m,
                o.yaw_deg.to_radians(),
                oh,
            ));
        }
        for (i, o) in built.iter().enumerate() {
            let at = |name: &str| format!("obstacle[{i}].{name}");
            for (field, q) in [("robot.start_m", start), ("robot.goal_m", goal)] {
                let fq = o.quad_form(q);
                if fq < 1.0 {
                    return Err(
                        self.err(field, format!("({}, {}) is inside obstacle[{i}]", q.x, q.y))
                    );
                }
                if fq < ds {
                    return Err(self.err(
                        field,
                        format!(
                            "({}, {}) is inside the inflated margin of obstacle[{i}] \
                             ((q−q_c)ᵀP⁻¹(q−q_c) = {fq:.3} < safety {ds})",
                            q.x, q.y
                        ),
                    ));
                }
                if o.signed_distance(q) < radius {
                    return Err(self.err(
                        field,
                        format!(
                            "({}, {}) is closer to obstacle[{i}] than the robot radius {radius} m",
                            q.x, q.y
                        ),
                    ));
                }
            }
            for (field, q) in [("access_point.position_m", ap), ("irs.position_m", irs)] {
                if o.quad_form(q) < 1.0 {
                    return Err(
                        self.err(field, format!("({}, {}) is inside obstacle[{i}]", q.x, q.y))
                    );
                }
            }
            for (j, other) in built.iter().enumerate().skip(i + 1) {
                if o.overlaps(other) {
                    return Err(self.err(
                        &at("center_m"),
                        format!("obstacle[{i}] overlaps obstacle[{j}]"),
                    ));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locate_finds_nested_and_array_fields() {
        let text = "name = \"x\"\n[robot]\n  start_m = [1, 2]\n[[obstacle]]\nheight_m = 1\n[[obstacle]]\n height_m = 2\n";
        assert_eq!(locate_field(text, "name"), Some((1, 1)));
        assert_eq!(locate_field(text, "robot.start_m"), Some((3, 3)));
        assert_eq!(locate_field(text, "obstacle[1].height_m"), Some((7, 2)));
        assert_eq!(locate_field(text, "obstacle[2].height_m"), None);
    }

    #[test]
    fn line_col_counts_from_one() {
        assert_eq!(line_col("ab\ncd", 0), (1, 1));
        assert_eq!(line_col("ab\ncd", 4), (2, 2));
    }
}

//! World files: the room, robot, access point, IRS, radio, mission, planner and simulation
//! settings and the obstacles of one scenario.
//!
//! A world is written in TOML (see `worlds/README.md` for every field) and read with
//! [`World::from_file`]. Everything inside [`World`] is in SI units (metres, seconds, watts,
//! bit/s, radians); dB, dBm, degrees and Gbps appear only in the file and are converted here.
//!
//! Parsing is strict: unknown keys, wrong types and missing fields are rejected by serde; the
//! values are then validated ([`validate`]) and every problem is reported as a [`WorldError`]
//! naming the file, the field (with line and column where known) and the reason.
//!
//! - [`file`](mod@file): the file format (serde), in the file's units;
//! - [`validate`]: the ranges and the geometry checks;
//! - [`capacity`]: what the planner's graph allocates (the rule it is built and checked by);
//! - [`types`]: the validated parts in SI units;
//! - [`units`]: dB/dBm/linear conversions;
//! - [`locate`]: where a field sits in the text, for messages.

use std::path::{Path, PathBuf};

use crate::geometry::{EllipticCylinder, Vec2};

pub mod capacity;
pub mod file;
pub mod inflate;
pub mod locate;
mod scenario;
pub mod types;
pub mod units;
pub mod validate;

pub use file::*;
pub use inflate::{planning_obstacle, planning_radius_m, TRACKING_MARGIN_M};
pub use locate::{field_at_line, locate_field};
pub use types::*;
pub use units::{db_to_linear, dbm_to_w, linear_to_db};

use locate::line_col;
use validate::Validator;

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

/// Least height difference between the robot antenna and the AP or the IRS (m): the 1 m
/// reference distance of the path-loss model ρ·d^−exponent, so that every 3D robot–site
/// distance is ≥ 1 m wherever the robot is. Worlds closer than this are rejected, not
/// clamped: d ↦ max(d, 1) would put a concave kink in the rate as a function of the distance
/// and break the tangent lower bound of Lemma 2.
pub const MIN_SITE_HEIGHT_GAP_M: f64 = 1.0;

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

/// A validated world, in SI units, read-only.
///
/// A `World` is built only by validation ([`World::from_file`], [`World::from_str_named`],
/// [`World::from_parts`], [`World::with_overrides`]), and nothing can change it afterwards: its
/// parts are read through [`std::ops::Deref`] to [`WorldParts`] (`world.robot.radius_m`), and
/// a different world is made by editing a copy of the file ([`World::file`]) and validating
/// it again. The parts are the one source of truth; the file is kept only to re-validate and
/// to locate fields in messages.
#[derive(Debug, Clone)]
pub struct World {
    parts: WorldParts,
    file: WorldFile,
    text: String,
}

impl std::ops::Deref for World {
    type Target = WorldParts;

    fn deref(&self) -> &WorldParts {
        &self.parts
    }
}

/// The validated parts of a [`World`], in SI units (read through the world).
#[derive(Debug, Clone)]
pub struct WorldParts {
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
    /// Moving blockers (the planner does not see them).
    pub blockers: Vec<Blocker>,
    /// How the simulated robot differs from its model.
    pub disturbance: Disturbance,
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
        let parts = WorldParts {
            name: f.name.clone(),
            source: source.clone(),
            room_m: f.room.size_m,
            robot: robot(&f.robot),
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
                coherence_s: f.radio.coherence_s.unwrap_or(f.mission.slot_s),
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
                blend_s: f.sim.blend_s.unwrap_or(0.5 * f.mission.slot_s),
            },
            obstacles,
            blockers: f.blockers.iter().map(scenario::blocker).collect(),
            disturbance: f
                .disturbance
                .as_ref()
                .map(scenario::disturbance)
                .unwrap_or_default(),
        };
        Ok(World { parts, file, text })
    }

    /// The file as written, before validation and conversion: a copy of it, edited and given
    /// to [`World::from_parts`], is how a variant of this world is made.
    pub fn file(&self) -> &WorldFile {
        &self.file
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

    /// The world file's text as it was read (empty for a world built from parts).
    pub fn text(&self) -> &str {
        &self.text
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

/// `[robot]` in SI units.
fn robot(r: &RobotFile) -> Robot {
    Robot {
        start_m: v2(r.start_m),
        goal_m: v2(r.goal_m),
        antenna_height_m: r.antenna_height_m,
        radius_m: r.radius_m,
        mass_kg: r.mass_kg,
        v_max_mps: r.v_max_mps,
        energy: EnergyModel {
            c1: r.energy.c1,
            c2: r.energy.c2,
            c3: r.energy.c3,
        },
        drive: DriveSettings {
            viscous_friction_nspm: r.drive.viscous_friction_nspm,
            voltage_max_v: r.drive.voltage_max_v,
            current_max_a: r.drive.current_max_a,
            regen_efficiency: r.drive.regen_efficiency,
        },
        sensor: scenario::sensor(r.sensor.clone().unwrap_or_default()),
        safety: scenario::safety(r.safety.clone().unwrap_or_default()),
    }
}

fn v2(a: [f64; 2]) -> Vec2 {
    Vec2::new(a[0], a[1])
}

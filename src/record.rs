//! MCAP recording of episodes with Foxglove's well-known schemas (DESIGN §5). Only this module
//! knows MCAP.
//!
//! Topics (log time = simulation time, in nanoseconds from the start of the episode):
//! - `/scene` `foxglove.SceneUpdate`: floor, obstacles as elliptic cylinders, AP and IRS with
//!   labels, start and goal, and the robot (frame-locked to the `robot` frame).
//! - `/radio_map`, `/los_map` `foxglove.Grid`: mean SNR* (dB) and LOS class (0 = LOS,
//!   1 = NLOS to the AP, 2 = NLOS to the IRS, 3 = NLOS to both) per cell.
//! - `/plan` `foxglove.SceneUpdate`: the initial path (ME or MR), every SCO iterate, the plan.
//! - `/tf` `foxglove.FrameTransform` world→robot; `/robot/pose` `foxglove.PoseInFrame`.
//! - `/links` `foxglove.SceneUpdate`: robot→AP and robot→IRS rays, green LOS, red NLOS.
//! - `/telemetry` JSON (jsonschema): the fields of [`crate::sim::Telemetry`].
//! - `/slots` JSON (jsonschema): the fields of [`crate::sim::SlotSample`], one per slot.
//! - `/events` `foxglove.Log`: planner status, collisions, QoS shortfalls, the summary.
//!
//! The file is written to a temporary name beside the target and renamed into place by
//! [`Recorder::finish`]; a recorder dropped before that (an error, an interrupt) removes its
//! temporary file, so no truncated recording ever sits under the final name. Nothing
//! wall-clock dependent goes into the file: same episode ⇒ byte-identical recording.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use foxglove::messages::{
    line_primitive, log, Color, CubePrimitive, CylinderPrimitive, FrameTransform, Grid,
    LinePrimitive, Log, PackedElementField, Point3, Pose, PoseInFrame, Quaternion, SceneEntity,
    SceneUpdate, SpherePrimitive, TextPrimitive, Timestamp, Vector2, Vector3,
};
use foxglove::{Channel, Context, McapWriteOptions, McapWriterHandle, RawChannel};

use crate::geometry::Vec2;
use crate::plan::Plan;
use crate::radio::RadioEnv;
use crate::radiomap::RadioMap;
use crate::sim::physics::Contact;
use crate::sim::{CollisionRecord, Episode, EpisodeObserver, EpisodeStart, SlotSample, Telemetry};
use crate::world::World;

/// Topic names.
pub mod topics {
    /// The static scene.
    pub const SCENE: &str = "/scene";
    /// Mean SNR map.
    pub const RADIO_MAP: &str = "/radio_map";
    /// LOS class map.
    pub const LOS_MAP: &str = "/los_map";
    /// Initial path, iterates, final plan.
    pub const PLAN: &str = "/plan";
    /// world→robot transform.
    pub const TF: &str = "/tf";
    /// Robot pose.
    pub const ROBOT_POSE: &str = "/robot/pose";
    /// Radio links.
    pub const LINKS: &str = "/links";
    /// Telemetry (JSON).
    pub const TELEMETRY: &str = "/telemetry";
    /// Slot samples (JSON).
    pub const SLOTS: &str = "/slots";
    /// Events (foxglove.Log).
    pub const EVENTS: &str = "/events";
}

/// A recording that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// File-system trouble.
    #[error("{}: {reason}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The MCAP writer failed.
    #[error("{}: MCAP writer: {reason}", path.display())]
    Mcap {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}

/// The temporary name used while `path` is written: `.<name>.partial-<pid>` beside it
/// ([`crate::fsutil::temp_path_beside`]).
pub fn temp_path_for(path: &Path) -> PathBuf {
    crate::fsutil::temp_path_beside(path, "")
}

/// Simulation time (s) to MCAP log time (ns).
pub fn time_ns(t_s: f64) -> u64 {
    (t_s.max(0.0) * 1e9).round() as u64
}

fn stamp(t_s: f64) -> Option<Timestamp> {
    let ns = time_ns(t_s);
    Some(Timestamp::new(
        (ns / 1_000_000_000) as u32,
        (ns % 1_000_000_000) as u32,
    ))
}

fn rgba(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

fn pose_xyz_yaw(x: f64, y: f64, z: f64, yaw: f64) -> Option<Pose> {
    let (s, c) = (0.5 * yaw).sin_cos();
    Some(Pose {
        position: Some(Vector3 { x, y, z }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }),
    })
}

fn p3(x: f64, y: f64, z: f64) -> Point3 {
    Point3 { x, y, z }
}

fn polyline(points: &[Vec2], z: f64, thickness: f64, color: Option<Color>) -> LinePrimitive {
    LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: pose_xyz_yaw(0.0, 0.0, 0.0, 0.0),
        thickness,
        scale_invariant: false,
        points: points.iter().map(|p| p3(p.x, p.y, z)).collect(),
        color,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

fn entity(id: &str, t_s: f64) -> SceneEntity {
    SceneEntity {
        timestamp: stamp(t_s),
        frame_id: "world".into(),
        id: id.into(),
        ..Default::default()
    }
}

fn text(x: f64, y: f64, z: f64, s: &str) -> TextPrimitive {
    TextPrimitive {
        pose: pose_xyz_yaw(x, y, z, 0.0),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: rgba(1.0, 1.0, 1.0, 1.0),
        text: s.into(),
    }
}

/// JSON schema of a flat object whose fields are numbers or booleans.
fn json_schema(title: &str, fields: &[(&str, &str)]) -> Vec<u8> {
    let props: serde_json::Map<String, serde_json::Value> = fields
        .iter()
        .map(|(k, t)| ((*k).to_string(), serde_json::json!({ "type": t })))
        .collect();
    serde_json::to_vec(&serde_json::json!({
        "title": title,
        "type": "object",
        "properties": props,
    }))
    .unwrap_or_default()
}

/// Field names and JSON types of [`Telemetry`].
pub const TELEMETRY_FIELDS: &[(&str, &str)] = &[
    ("t_s", "number"),
    ("slot", "integer"),
    ("x_m", "number"),
    ("y_m", "number"),
    ("ref_x_m", "number"),
    ("ref_y_m", "number"),
    ("speed_mps", "number"),
    ("ref_speed_mps", "number"),
    ("heading_rad", "number"),
    ("voltage_v", "number"),
    ("current_a", "number"),
    ("power_w", "number"),
    ("power_planned_w", "number"),
    ("energy_j", "number"),
    ("energy_planned_j", "number"),
    ("snr_db", "number"),
    ("rate_bps", "number"),
    ("avg_rate_bps", "number"),
    ("rate_min_bps", "number"),
    ("los_ap", "boolean"),
    ("los_irs", "boolean"),
    ("clearance_m", "number"),
    ("tracking_error_m", "number"),
    ("saturated", "boolean"),
];

/// Field names and JSON types of [`SlotSample`] (positions are [x, y] arrays).
pub const SLOT_FIELDS: &[(&str, &str)] = &[
    ("k", "integer"),
    ("t_s", "number"),
    ("position", "array"),
    ("waypoint", "array"),
    ("los_ap", "boolean"),
    ("los_irs", "boolean"),
    ("snr", "number"),
    ("rate_bps", "number"),
    ("map_rate_bps", "number"),
    ("energy_j", "number"),
    ("energy_planned_j", "number"),
    ("waiting", "boolean"),
];

/// Writes one episode's MCAP recording. Use it as the episode's [`EpisodeObserver`]; call
/// [`Recorder::finish`] to close and rename the file into place.
pub struct Recorder {
    _ctx: Arc<Context>,
    handle: Option<McapWriterHandle<BufWriter<File>>>,
    tmp: PathBuf,
    target: PathBuf,
    scene: Channel<SceneUpdate>,
    radio_map: Channel<Grid>,
    los_map: Channel<Grid>,
    plan: Channel<SceneUpdate>,
    tf: Channel<FrameTransform>,
    pose: Channel<PoseInFrame>,
    links: Channel<SceneUpdate>,
    events: Channel<Log>,
    telemetry: Arc<RawChannel>,
    slots: Arc<RawChannel>,
    env: Option<RadioEnv>,
    rate_min_bps: f64,
    messages: usize,
}

impl Recorder {
    /// Starts a recording that will end up at `path` (written to a temporary file beside it
    /// until [`Recorder::finish`]). The parent directory must exist.
    pub fn create(path: &Path) -> Result<Recorder, RecordError> {
        let tmp = temp_path_for(path);
        let mcap_err = |e: foxglove::FoxgloveError| RecordError::Mcap {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let _ = std::fs::remove_file(&tmp);
        let file = File::create(&tmp).map_err(|e| RecordError::Io {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        let ctx = Context::new();
        let handle = ctx
            .mcap_writer_with_options(McapWriteOptions::new().profile(""))
            .create(BufWriter::new(file))
            .map_err(|e| {
                let _ = std::fs::remove_file(&tmp);
                mcap_err(e)
            })?;
        let json_channel = |topic: &str, title: &str, fields: &[(&str, &str)]| {
            ctx.channel_builder(topic)
                .message_encoding("json")
                .schema(foxglove::Schema::new(
                    title,
                    "jsonschema",
                    json_schema(title, fields),
                ))
                .build_raw()
        };
        let telemetry = json_channel(topics::TELEMETRY, "irsbot.Telemetry", TELEMETRY_FIELDS)
            .map_err(mcap_err)?;
        let slots = json_channel(topics::SLOTS, "irsbot.Slot", SLOT_FIELDS).map_err(mcap_err)?;
        Ok(Recorder {
            scene: ctx.channel_builder(topics::SCENE).build(),
            radio_map: ctx.channel_builder(topics::RADIO_MAP).build(),
            los_map: ctx.channel_builder(topics::LOS_MAP).build(),
            plan: ctx.channel_builder(topics::PLAN).build(),
            tf: ctx.channel_builder(topics::TF).build(),
            pose: ctx.channel_builder(topics::ROBOT_POSE).build(),
            links: ctx.channel_builder(topics::LINKS).build(),
            events: ctx.channel_builder(topics::EVENTS).build(),
            telemetry,
            slots,
            _ctx: ctx,
            handle: Some(handle),
            tmp,
            target: path.to_path_buf(),
            env: None,
            rate_min_bps: 0.0,
            messages: 0,
        })
    }

    /// Messages logged so far.
    pub fn message_count(&self) -> usize {
        self.messages
    }

    /// Logs a `foxglove.Log` event on `/events` at simulation time `t_s`.
    pub fn event(&mut self, t_s: f64, level: log::Level, message: &str) {
        let msg = Log {
            timestamp: stamp(t_s),
            level: level as i32,
            message: message.into(),
            name: "irsbot".into(),
            file: String::new(),
            line: 0,
        };
        self.events.log_with_time(&msg, time_ns(t_s));
        self.messages += 1;
    }

    /// Logs the static scene of `world` on `/scene` at time 0 (also done by the episode's
    /// start; call it directly for a recording without an episode).
    pub fn write_scene(&mut self, world: &World, polygons: &[Vec<Vec2>]) {
        let [w, h] = world.room_m;
        let mut floor = entity("floor", 0.0);
        floor.cubes.push(CubePrimitive {
            pose: pose_xyz_yaw(0.5 * w, 0.5 * h, -0.01, 0.0),
            size: Some(Vector3 {
                x: w,
                y: h,
                z: 0.02,
            }),
            color: rgba(0.25, 0.25, 0.28, 1.0),
        });
        floor.lines.push(polyline(
            &[
                Vec2::new(0.0, 0.0),
                Vec2::new(w, 0.0),
                Vec2::new(w, h),
                Vec2::new(0.0, h),
                Vec2::new(0.0, 0.0),
            ],
            0.01,
            0.08,
            rgba(0.8, 0.8, 0.8, 1.0),
        ));
        let mut entities = vec![floor];
        for (i, o) in world.obstacles.iter().enumerate() {
            let mut e = entity(&format!("obstacle-{i}"), 0.0);
            e.cylinders.push(CylinderPrimitive {
                pose: pose_xyz_yaw(o.center.x, o.center.y, 0.5 * o.height_m, o.yaw_rad),
                size: Some(Vector3 {
                    x: 2.0 * o.semi_axes[0],
                    y: 2.0 * o.semi_axes[1],
                    z: o.height_m,
                }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: rgba(0.55, 0.45, 0.35, 0.85),
            });
            if let Some(poly) = polygons.get(i) {
                let mut closed = poly.clone();
                if let Some(first) = poly.first() {
                    closed.push(*first);
                }
                e.lines
                    .push(polyline(&closed, 0.02, 0.02, rgba(1.0, 0.6, 0.2, 1.0)));
            }
            e.texts.push(text(
                o.center.x,
                o.center.y,
                o.height_m + 0.3,
                &format!("O{}", i + 1),
            ));
            entities.push(e);
        }
        let site = |id: &str, label: &str, p: Vec2, z: f64, color| {
            let mut e = entity(id, 0.0);
            e.cylinders.push(CylinderPrimitive {
                pose: pose_xyz_yaw(p.x, p.y, 0.5 * z, 0.0),
                size: Some(Vector3 {
                    x: 0.15,
                    y: 0.15,
                    z,
                }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color,
            });
            e.spheres.push(SpherePrimitive {
                pose: pose_xyz_yaw(p.x, p.y, z, 0.0),
                size: Some(Vector3 {
                    x: 0.5,
                    y: 0.5,
                    z: 0.5,
                }),
                color,
            });
            e.texts.push(text(p.x, p.y, z + 0.6, label));
            e
        };
        let ap = world.access_point.site;
        let irs = world.irs.site;
        entities.push(site(
            "ap",
            &format!("AP (N = {})", world.access_point.antennas),
            ap.position_m,
            ap.height_m,
            rgba(0.2, 0.6, 1.0, 1.0),
        ));
        entities.push(site(
            "irs",
            &format!("IRS (M = {})", world.irs.elements),
            irs.position_m,
            irs.height_m,
            rgba(0.8, 0.3, 1.0, 1.0),
        ));
        for (id, label, p, color) in [
            (
                "start",
                "start",
                world.robot.start_m,
                rgba(0.2, 0.9, 0.2, 0.8),
            ),
            (
                "goal",
                "goal",
                world.robot.goal_m,
                rgba(1.0, 0.85, 0.1, 0.8),
            ),
        ] {
            let mut e = entity(id, 0.0);
            e.cylinders.push(CylinderPrimitive {
                pose: pose_xyz_yaw(p.x, p.y, 0.01, 0.0),
                size: Some(Vector3 {
                    x: 0.6,
                    y: 0.6,
                    z: 0.02,
                }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color,
            });
            e.texts.push(text(p.x, p.y, 0.5, label));
            entities.push(e);
        }
        let r = world.robot.radius_m;
        let mut robot = SceneEntity {
            timestamp: stamp(0.0),
            frame_id: "robot".into(),
            id: "robot".into(),
            frame_locked: true,
            ..Default::default()
        };
        robot.cylinders.push(CylinderPrimitive {
            pose: pose_xyz_yaw(0.0, 0.0, 0.15, 0.0),
            size: Some(Vector3 {
                x: 2.0 * r,
                y: 2.0 * r,
                z: 0.3,
            }),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: rgba(0.1, 0.9, 0.9, 1.0),
        });
        robot.spheres.push(SpherePrimitive {
            pose: pose_xyz_yaw(0.0, 0.0, world.robot.antenna_height_m, 0.0),
            size: Some(Vector3 {
                x: 0.12,
                y: 0.12,
                z: 0.12,
            }),
            color: rgba(1.0, 1.0, 1.0, 1.0),
        });
        entities.push(robot);
        self.scene.log_with_time(
            &SceneUpdate {
                deletions: Vec::new(),
                entities,
            },
            0u64,
        );
        self.messages += 1;
    }

    /// Logs the radio map on `/radio_map` (mean SNR*, dB) and `/los_map` (LOS class) at time 0.
    pub fn write_maps(&mut self, map: &RadioMap) {
        let grid = |name: &str, values: &mut dyn Iterator<Item = f32>| {
            let mut data = Vec::with_capacity(map.len() * 4);
            for v in values {
                data.extend_from_slice(&v.to_le_bytes());
            }
            Grid {
                timestamp: stamp(0.0),
                frame_id: "world".into(),
                pose: pose_xyz_yaw(0.0, 0.0, 0.005, 0.0),
                column_count: map.nx as u32,
                cell_size: Some(Vector2 {
                    x: map.resolution_m,
                    y: map.resolution_m,
                }),
                row_stride: (map.nx * 4) as u32,
                cell_stride: 4,
                fields: vec![PackedElementField {
                    name: name.into(),
                    offset: 0,
                    r#type: foxglove::messages::packed_element_field::NumericType::Float32 as i32,
                }],
                data: data.into(),
            }
        };
        let snr = grid(
            "snr_db",
            &mut map
                .snr_mean
                .iter()
                .map(|&s| (10.0 * s.max(1e-30).log10()) as f32),
        );
        self.radio_map.log_with_time(&snr, 0u64);
        let los = grid("los_class", &mut map.class.iter().map(|&c| c as u8 as f32));
        self.los_map.log_with_time(&los, 0u64);
        self.messages += 2;
    }

    /// Logs the plan on `/plan` at time 0: the initial path, every SCO iterate (thin, grey)
    /// and the final plan, plus the planner status on `/events`.
    pub fn write_plan(&mut self, plan: &Plan, z: f64) {
        let mut entities = Vec::new();
        let mut push = |id: &str, pts: &[Vec2], thick: f64, color: Option<Color>, marks: bool| {
            let mut e = entity(id, 0.0);
            e.lines.push(polyline(pts, z, thick, color));
            if marks {
                for p in pts {
                    e.spheres.push(SpherePrimitive {
                        pose: pose_xyz_yaw(p.x, p.y, z, 0.0),
                        size: Some(Vector3 {
                            x: 0.12,
                            y: 0.12,
                            z: 0.12,
                        }),
                        color,
                    });
                }
            }
            entities.push(e);
        };
        if let Some(p) = &plan.me_path {
            push("initial-me", p, 0.04, rgba(0.3, 0.8, 1.0, 0.6), false);
        }
        if let Some(p) = &plan.mr_path {
            push("initial-mr", p, 0.04, rgba(1.0, 0.5, 0.8, 0.6), false);
        }
        for (j, it) in plan.iterations.iter().enumerate().skip(1) {
            push(
                &format!("iterate-{j}"),
                &it.waypoints,
                0.02,
                rgba(0.7, 0.7, 0.7, 0.5),
                false,
            );
        }
        if !plan.waypoints.is_empty() {
            push(
                "plan",
                &plan.waypoints,
                0.07,
                rgba(1.0, 0.9, 0.2, 1.0),
                true,
            );
        }
        self.plan.log_with_time(
            &SceneUpdate {
                deletions: Vec::new(),
                entities,
            },
            0u64,
        );
        self.messages += 1;
        let level = if plan.feasible {
            log::Level::Info
        } else {
            log::Level::Warning
        };
        self.event(
            0.0,
            level,
            &format!(
                "planner: {:?}, initial {:?}, {} iterates, E = {:.1} J, model rate {:.3} Gbit/s, \
                 map rate {:.3} Gbit/s: {}",
                plan.status,
                plan.initial,
                plan.iterations.len(),
                plan.energy_j,
                plan.avg_rate_bps_model / 1e9,
                plan.avg_rate_bps_map / 1e9,
                plan.message
            ),
        );
    }

    /// Closes the recording and renames it into place; returns the final path.
    pub fn finish(mut self) -> Result<PathBuf, RecordError> {
        let handle = self.handle.take();
        if let Some(h) = handle {
            let mut w = h.close().map_err(|e| RecordError::Mcap {
                path: self.target.clone(),
                reason: e.to_string(),
            })?;
            use std::io::Write;
            w.flush().map_err(|e| RecordError::Io {
                path: self.target.clone(),
                reason: e.to_string(),
            })?;
        }
        std::fs::rename(&self.tmp, &self.target).map_err(|e| RecordError::Io {
            path: self.target.clone(),
            reason: e.to_string(),
        })?;
        Ok(self.target.clone())
    }

    fn json(&mut self, ch: usize, t_s: f64, value: &impl serde::Serialize) {
        if let Ok(bytes) = serde_json::to_vec(value) {
            let c = if ch == 0 {
                &self.telemetry
            } else {
                &self.slots
            };
            c.log_with_meta(
                &bytes,
                foxglove::PartialMetadata::with_log_time(time_ns(t_s)),
            );
            self.messages += 1;
        }
    }
}

impl Drop for Recorder {
    /// A recorder dropped without a successful [`Recorder::finish`] (an error, a failed
    /// close or rename, a full disk, an interrupt) removes its temporary file; after a
    /// successful finish the temporary name no longer exists and this does nothing.
    fn drop(&mut self) {
        if let Some(h) = self.handle.take() {
            let _ = h.close();
        }
        let _ = std::fs::remove_file(&self.tmp);
    }
}

fn contact_name(c: Contact) -> String {
    match c {
        Contact::Obstacle(i) => format!("obstacle O{}", i + 1),
        Contact::Wall(i) => format!("wall {}", ["x = 0", "x = W", "y = 0", "y = H"][i.min(3)]),
    }
}

impl EpisodeObserver for Recorder {
    fn start(&mut self, s: &EpisodeStart<'_>) {
        self.env = Some(RadioEnv::new(s.world));
        self.rate_min_bps = s.world.mission.rate_min_bps;
        self.write_scene(s.world, s.polygons);
        self.event(
            0.0,
            log::Level::Info,
            &format!(
                "episode: {} slots of {} s, physics step {} s ({} steps); drive R = {:.3} Ω, \
                 f_c = {:.2} N, b = {} N·s/m, P0 = {:.2} W",
                s.waypoints.len().saturating_sub(1),
                s.world.mission.slot_s,
                s.world.sim.step_s,
                s.steps,
                s.drive.resistance_ohm,
                s.drive.coulomb_friction_n,
                s.drive.viscous_friction_nspm,
                s.drive.electronics_power_w
            ),
        );
    }

    fn telemetry(&mut self, t: &Telemetry) {
        let ns = time_ns(t.t_s);
        self.tf.log_with_time(
            &FrameTransform {
                timestamp: stamp(t.t_s),
                parent_frame_id: "world".into(),
                child_frame_id: "robot".into(),
                translation: Some(Vector3 {
                    x: t.x_m,
                    y: t.y_m,
                    z: 0.0,
                }),
                rotation: pose_xyz_yaw(0.0, 0.0, 0.0, t.heading_rad).and_then(|p| p.orientation),
            },
            ns,
        );
        self.pose.log_with_time(
            &PoseInFrame {
                timestamp: stamp(t.t_s),
                frame_id: "world".into(),
                pose: pose_xyz_yaw(t.x_m, t.y_m, 0.0, t.heading_rad),
            },
            ns,
        );
        if let Some(env) = &self.env {
            let z = env.z_r;
            let ray = |to: crate::geometry::Vec3, clear: bool| LinePrimitive {
                r#type: line_primitive::Type::LineList as i32,
                pose: pose_xyz_yaw(0.0, 0.0, 0.0, 0.0),
                thickness: 0.04,
                scale_invariant: false,
                points: vec![p3(t.x_m, t.y_m, z), p3(to.x, to.y, to.z)],
                color: if clear {
                    rgba(0.2, 1.0, 0.3, 0.9)
                } else {
                    rgba(1.0, 0.2, 0.2, 0.9)
                },
                colors: Vec::new(),
                indices: Vec::new(),
            };
            let mut ap = entity("link-ap", t.t_s);
            ap.lines.push(ray(env.ap, t.los_ap));
            let mut irs = entity("link-irs", t.t_s);
            irs.lines.push(ray(env.irs, t.los_irs));
            self.links.log_with_time(
                &SceneUpdate {
                    deletions: Vec::new(),
                    entities: vec![ap, irs],
                },
                ns,
            );
            self.messages += 1;
        }
        self.messages += 2;
        self.json(0, t.t_s, t);
    }

    fn slot(&mut self, s: &SlotSample) {
        self.json(1, s.t_s, s);
        if s.rate_bps < self.rate_min_bps {
            self.event(
                s.t_s,
                log::Level::Info,
                &format!(
                    "slot {}: realised rate {:.3} Gbit/s below r_min = {:.3} Gbit/s \
                     (LOS AP {}, LOS IRS {})",
                    s.k,
                    s.rate_bps / 1e9,
                    self.rate_min_bps / 1e9,
                    s.los_ap,
                    s.los_irs
                ),
            );
        }
    }

    fn collision(&mut self, c: &CollisionRecord, t_s: f64) {
        let msg = match c.end_s {
            None => format!(
                "collision: the robot touches {} (penetration {:.2} mm)",
                contact_name(c.contact),
                c.max_depth_m * 1e3
            ),
            Some(_) => format!(
                "collision ended: {} (deepest {:.2} mm, from t = {:.3} s)",
                contact_name(c.contact),
                c.max_depth_m * 1e3,
                c.start_s
            ),
        };
        let level = if c.end_s.is_none() {
            log::Level::Error
        } else {
            log::Level::Warning
        };
        self.event(t_s, level, &msg);
    }

    fn finish(&mut self, e: &Episode) {
        let t = e.sim_steps as f64 * e.step_s;
        let (level, qos) = if e.qos_met {
            (log::Level::Info, "met")
        } else {
            (log::Level::Warning, "MISSED")
        };
        self.event(
            t,
            level,
            &format!(
                "QoS {qos}: realised average rate {:.3} Gbit/s vs r_min {:.3} Gbit/s \
                 (exact map along the realised path {:.3} Gbit/s)",
                e.avg_rate_bps_realised / 1e9,
                e.rate_min_bps / 1e9,
                e.avg_rate_bps_map / 1e9
            ),
        );
        self.event(
            t,
            log::Level::Info,
            &format!(
                "episode end: energy realised {:.2} J vs planned {:.2} J; {} collisions; \
                 tracking error RMS {:.3} m, max {:.3} m",
                e.energy_realised_j,
                e.energy_planned_j,
                e.collision_count(),
                e.rms_tracking_error_m,
                e.max_tracking_error_m
            ),
        );
    }
}

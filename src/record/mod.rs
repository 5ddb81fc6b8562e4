//! MCAP recording of episodes with Foxglove's well-known schemas (DESIGN §5). Only this module
//! knows MCAP.
//!
//! Topics (log time = simulation time, in nanoseconds from the start of the episode):
//! - `/scene` `foxglove.SceneUpdate`: floor, obstacles as elliptic cylinders, AP and IRS with
//!   labels, start and goal, and the robot (frame-locked to the `robot` frame, which `/tf`
//!   gives from t = 0: the episode's poses, or the robot at rest at its start when the plan is
//!   infeasible and no episode runs).
//! - `/radio_map`, `/los_map` `foxglove.Grid`: mean SNR* (dB) and LOS class (0 = LOS,
//!   1 = NLOS to the AP, 2 = NLOS to the IRS, 3 = NLOS to both) per cell.
//! - `/plan` `foxglove.SceneUpdate`: the initial paths (ME, MR) and the plan;
//!   `/plan/iterates`: every SCO iterate.
//! - `/tf` `foxglove.FrameTransform` world→robot; `/robot/pose` and `/reference`
//!   `foxglove.PoseInFrame` (the robot, the point the tracker follows); `/robot/trajectory`
//!   `foxglove.SceneUpdate`, the realised path so far.
//! - `/links` `foxglove.SceneUpdate`: robot→AP and robot→IRS rays, green LOS, red NLOS.
//! - `/telemetry` JSON (jsonschema): the fields of [`crate::sim::Telemetry`], with a Gbit/s
//!   copy `X_gbps` of each `X_bps` for the plots ([`topics::with_gbps`]); `/slots` likewise.
//! - `/slots` JSON (jsonschema): the fields of [`crate::sim::SlotSample`], one per slot.
//! - `/slots_planned_vs_realised` JSON (jsonschema): [`topics::SlotTable`], every slot so far,
//!   rounded, at every slot instant (the Table panel shows the latest message).
//! - `/events` `foxglove.Log`, named by source: planner status, collisions, QoS shortfalls,
//!   safety interventions, the summary.
//! - `/blockers` `foxglove.SceneUpdate` and `/blockers/state` JSON ([`topics::BlockerState`]):
//!   the moving blockers at every telemetry sample, the sensed set, the least clearance (worlds
//!   with blockers only).
//! - `/robot/estimate` `foxglove.PoseInFrame` and `/tf` world→`robot_estimate`: the pose
//!   estimate (worlds with localisation noise or an initial position error only).
//!
//! Also a Metadata record `irsbot.episode` and two attachments (the world file, the summary):
//! see `docs/foxglove.md`.
//!
//! The file is written to a temporary name beside the target and renamed into place by
//! [`Recorder::finish`]; a recorder dropped before that (an error, an interrupt) removes its
//! temporary file, so no truncated recording ever sits under the final name. Nothing
//! wall-clock dependent goes into the file: same episode ⇒ byte-identical recording.
//!
//! - [`topics`]: topic names and the JSON channels' schemas;
//! - `messages`: builders of Foxglove messages;
//! - `scene`: the static content (scene, maps, plan);
//! - `observer`: what each physics step adds (pose, links, telemetry, slots, events);
//! - `scenario`: the blockers, the safety layer's interventions and the pose estimate.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use foxglove::messages::{
    line_primitive, log, Color, CubePrimitive, CylinderPrimitive, FrameTransform, Grid,
    LinePrimitive, Log, PackedElementField, Point3, Pose, PoseInFrame, Quaternion, SceneEntity,
    SceneUpdate, SpherePrimitive, TextPrimitive, Timestamp, TriangleListPrimitive, Vector2,
    Vector3,
};
use foxglove::{Channel, Context, McapWriteOptions, McapWriterHandle, RawChannel};

use crate::geometry::Vec2;
use crate::plan::Plan;
use crate::radio::RadioEnv;
use crate::radiomap::RadioMap;
use crate::sim::physics::Contact;
use crate::sim::{CollisionRecord, Episode, EpisodeObserver, EpisodeStart, SlotSample, Telemetry};
use crate::world::World;

mod messages;
mod observer;
mod scenario;
mod scene;
pub mod topics;

use messages::stamp;
pub use messages::time_ns;
pub use observer::ReplanEvent;
pub use topics::{json_schema_of, sources};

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
    iterates: Channel<SceneUpdate>,
    trajectory: Channel<SceneUpdate>,
    reference: Channel<PoseInFrame>,
    tf: Channel<FrameTransform>,
    pose: Channel<PoseInFrame>,
    links: Channel<SceneUpdate>,
    events: Channel<Log>,
    telemetry: Arc<RawChannel>,
    slots: Arc<RawChannel>,
    slots_table: Arc<RawChannel>,
    /// `/blockers`, `/blockers/state`, `/robot/estimate`: written only when the world has
    /// blockers or a noisy estimate (a channel without messages is not in the file).
    blockers: Channel<SceneUpdate>,
    blocker_state: Arc<RawChannel>,
    estimate: Channel<PoseInFrame>,
    /// What the scenario topics need of the world (set by the episode's start).
    scenario: scenario::ScenarioInfo,
    /// The rows of `/slots_planned_vs_realised` so far.
    slot_rows: Vec<topics::SlotRow>,
    env: Option<RadioEnv>,
    rate_min_bps: f64,
    messages: usize,
    /// The realised path so far (for `/robot/trajectory`) and the time it was last sent.
    path: Vec<Vec2>,
    path_sent_s: f64,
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
        let json_channel = |topic: &str, name: &str, schema: Vec<u8>| {
            ctx.channel_builder(topic)
                .message_encoding("json")
                .schema(foxglove::Schema::new(name, "jsonschema", schema))
                .build_raw()
        };
        let telemetry = json_channel(
            topics::TELEMETRY,
            "irsbot.Telemetry",
            topics::telemetry_schema(),
        )
        .map_err(mcap_err)?;
        let slots = json_channel(
            topics::SLOTS,
            "irsbot.Slot",
            topics::json_schema_with_gbps::<SlotSample>(),
        )
        .map_err(mcap_err)?;
        let slots_table = json_channel(
            topics::SLOTS_TABLE,
            "irsbot.SlotTable",
            json_schema_of::<topics::SlotTable>(),
        )
        .map_err(mcap_err)?;
        let blocker_state = json_channel(
            topics::BLOCKER_STATE,
            "irsbot.BlockerState",
            json_schema_of::<topics::BlockerState>(),
        )
        .map_err(mcap_err)?;
        Ok(Recorder {
            scene: ctx.channel_builder(topics::SCENE).build(),
            radio_map: ctx.channel_builder(topics::RADIO_MAP).build(),
            los_map: ctx.channel_builder(topics::LOS_MAP).build(),
            plan: ctx.channel_builder(topics::PLAN).build(),
            iterates: ctx.channel_builder(topics::PLAN_ITERATES).build(),
            trajectory: ctx.channel_builder(topics::TRAJECTORY).build(),
            reference: ctx.channel_builder(topics::REFERENCE).build(),
            tf: ctx.channel_builder(topics::TF).build(),
            pose: ctx.channel_builder(topics::ROBOT_POSE).build(),
            links: ctx.channel_builder(topics::LINKS).build(),
            events: ctx.channel_builder(topics::EVENTS).build(),
            telemetry,
            slots,
            slots_table,
            blockers: ctx.channel_builder(topics::BLOCKERS).build(),
            blocker_state,
            estimate: ctx.channel_builder(topics::ROBOT_ESTIMATE).build(),
            scenario: scenario::ScenarioInfo::default(),
            slot_rows: Vec::new(),
            _ctx: ctx,
            handle: Some(handle),
            tmp,
            target: path.to_path_buf(),
            env: None,
            rate_min_bps: 0.0,
            messages: 0,
            path: Vec::new(),
            path_sent_s: f64::NEG_INFINITY,
        })
    }

    /// Messages logged so far.
    pub fn message_count(&self) -> usize {
        self.messages
    }

    /// Logs a `foxglove.Log` event on `/events` at simulation time `t_s`, named by its
    /// `source` ([`sources`]: `planner`, `physics`, `qos`, `safety`, `radio`), which the Log panel
    /// can filter on.
    pub fn event(&mut self, t_s: f64, level: log::Level, source: &str, message: &str) {
        let msg = Log {
            timestamp: stamp(t_s),
            level: level as i32,
            message: message.into(),
            name: source.into(),
            file: String::new(),
            line: 0,
        };
        self.events.log_with_time(&msg, time_ns(t_s));
        self.messages += 1;
    }
}

impl Recorder {
    /// Writes an MCAP Metadata record `name` with `entries` (Foxglove lists it under the
    /// file's metadata).
    pub fn write_metadata(
        &mut self,
        name: &str,
        entries: std::collections::BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        let Some(h) = &self.handle else {
            return Ok(());
        };
        h.write_metadata(name, entries)
            .map_err(|e| RecordError::Mcap {
                path: self.target.clone(),
                reason: e.to_string(),
            })
    }

    /// Attaches `data` as `name` with `media_type`, at log and create time 0 so that the same
    /// episode still records the same bytes.
    pub fn attach(&mut self, name: &str, media_type: &str, data: &[u8]) -> Result<(), RecordError> {
        let Some(h) = &self.handle else {
            return Ok(());
        };
        h.attach(&foxglove::McapAttachment {
            log_time: 0,
            create_time: 0,
            name: name.to_string(),
            media_type: media_type.to_string(),
            data: std::borrow::Cow::Borrowed(data),
        })
        .map_err(|e| RecordError::Mcap {
            path: self.target.clone(),
            reason: e.to_string(),
        })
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
            // On the disk before it takes the final name: a crash after the rename must not
            // leave a recording with missing blocks under it.
            w.flush()
                .and_then(|_| w.get_ref().sync_all())
                .map_err(|e| RecordError::Io {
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

    /// Logs `value` as JSON at `t_s` on `/telemetry` (`ch` 0), `/slots` (1),
    /// `/slots_planned_vs_realised` (2) or `/blockers/state` (3).
    fn json(&mut self, ch: usize, t_s: f64, value: &impl serde::Serialize) {
        if let Ok(bytes) = serde_json::to_vec(value) {
            let c = match ch {
                0 => &self.telemetry,
                1 => &self.slots,
                2 => &self.slots_table,
                _ => &self.blocker_state,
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

//! Topic names and the JSON schemas of the JSON channels.

/// The static scene.
pub const SCENE: &str = "/scene";
/// Mean SNR map.
pub const RADIO_MAP: &str = "/radio_map";
/// LOS class map.
pub const LOS_MAP: &str = "/los_map";
/// The initial paths (ME, MR) and the final plan.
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
/// Every SCO iterate (foxglove.SceneUpdate; the last one is the plan), on a topic of its own.
pub const PLAN_ITERATES: &str = "/plan/iterates";
/// The realised path so far (foxglove.SceneUpdate, re-sent every simulated second and at the end).
pub const TRAJECTORY: &str = "/robot/trajectory";
/// The reference point the tracker follows, heading along the reference velocity
/// (foxglove.PoseInFrame).
pub const REFERENCE: &str = "/reference";

/// Colour range of `/radio_map` in the shipped layout (dB; Foxglove's 3D panel takes the
/// range from the layer, not the data). It is the link budget of the shipped radio settings
/// with about 5 dB to spare: the mean SNR* peaks under the AP, p_t/σ² + 10·log10(ρN) −
/// 20·log10(4.5 m) = 31 dB on `paper.toml` (46 dB with the calibrated −94 dBm noise), and is
/// lowest in NLOS corners, −25 dB (−2 dB calibrated). A map outside it gets a warning on
/// `/events`.
pub const RADIO_MAP_RANGE_DB: (f64, f64) = (-30.0, 50.0);

/// Height of the shadow triangles of `/scene` above the floor (m): between the floor's top
/// (z = 0) and `/radio_map`, so that a map drawn over them hides them.
pub const SHADOW_Z_M: f64 = 0.002;

/// Height of `/radio_map` and `/los_map` above the floor (m): apart, so they do not flicker
/// together when both are shown.
pub const RADIO_MAP_Z_M: f64 = 0.004;
/// See [`RADIO_MAP_Z_M`].
pub const LOS_MAP_Z_M: f64 = 0.008;

/// Sources of `/events` (the `name` of each `foxglove.Log`).
pub mod sources {
    /// The planner's status and the QoS margin search.
    pub const PLANNER: &str = "planner";
    /// The episode: drive, collisions, energy and tracking.
    pub const PHYSICS: &str = "physics";
    /// Shortfalls below r_min and the QoS verdict.
    pub const QOS: &str = "qos";
    /// The radio map (its colour range).
    pub const RADIO: &str = "radio";
}

/// The JSON Schema of `T`, derived from the type itself (schemars, draft 2020-12): every
/// field with its type, arrays with their `items`, every field required. Foxglove parses a
/// `jsonschema` channel from it; a schema it cannot read drops the channel.
pub fn json_schema_of<T: schemars::JsonSchema>() -> Vec<u8> {
    serde_json::to_vec(&schemars::schema_for!(T)).expect("a schema serialises")
}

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
/// Every slot so far, one row each, rounded for reading (JSON [`SlotTable`]), re-sent at
/// every slot instant: the Table panel shows the latest message, so this is the whole episode
/// up to the time shown. The topic's name is the Table panel's title (its toolbar shows the
/// message path, not a title).
pub const SLOTS_TABLE: &str = "/slots_planned_vs_realised";
/// Events (foxglove.Log).
pub const EVENTS: &str = "/events";
/// Every SCO iterate (foxglove.SceneUpdate; the last one is the plan), on a topic of its own.
pub const PLAN_ITERATES: &str = "/plan/iterates";
/// The realised path so far (foxglove.SceneUpdate, re-sent every simulated second and at the end).
pub const TRAJECTORY: &str = "/robot/trajectory";
/// The reference point the tracker follows, heading along the reference velocity
/// (foxglove.PoseInFrame).
pub const REFERENCE: &str = "/reference";

/// The moving blockers (foxglove.SceneUpdate at every telemetry sample; worlds with
/// `[[blocker]]` only): one entity `blocker-I` per blocker (an elliptic cylinder coloured by its
/// kind, opaque and ringed in red while sensed, labelled `BI kind`) and `sensed`, the lines from
/// the robot to the sensed blockers.
pub const BLOCKERS: &str = "/blockers";
/// The robot against the blockers (JSON [`BlockerState`] at every telemetry sample; worlds with
/// blockers only): the least clearance, the nearest blocker, the sensed set.
pub const BLOCKER_STATE: &str = "/blockers/state";
/// The robot's estimate of its pose (foxglove.PoseInFrame at every telemetry sample, and `/tf`
/// world→`robot_estimate`; worlds with localisation noise or an initial position error only).
pub const ROBOT_ESTIMATE: &str = "/robot/estimate";
/// The frame of the pose estimate.
pub const ESTIMATE_FRAME: &str = "robot_estimate";
/// The topics recorded only in worlds with blockers ([`BLOCKERS`], [`BLOCKER_STATE`]) or with a
/// noisy pose estimate ([`ROBOT_ESTIMATE`]).
pub const SCENARIO_TOPICS: [&str; 3] = [BLOCKERS, BLOCKER_STATE, ROBOT_ESTIMATE];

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

/// One row of [`SLOTS_TABLE`]: a slot's figures rounded to what a person compares (1 Mbit/s,
/// 10 mJ, 1 mm). Display only: the exact values are on [`SLOTS`].
/// Its schema is inlined in [`SlotTable`]'s (Foxglove drops a `jsonschema` with `$ref`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, schemars::JsonSchema)]
#[schemars(inline)]
pub struct SlotRow {
    /// Slot instant k.
    pub k: usize,
    /// k·Δt (s).
    pub t_s: f64,
    /// Line of sight robot→AP at the slot instant.
    pub los_ap: bool,
    /// Line of sight robot→IRS at the slot instant.
    pub los_irs: bool,
    /// Realised rate (Gbit/s, 3 decimals).
    pub rate_gbps: f64,
    /// Rate of the exact mean map at the robot's position (Gbit/s, 3 decimals).
    pub map_gbps: f64,
    /// True when the realised rate is below r_min.
    pub below_rmin: bool,
    /// Realised energy of slot k−1→k (J, 2 decimals).
    pub energy_j: f64,
    /// Planned energy of slot k−1→k (J, 2 decimals).
    pub planned_j: f64,
    /// Distance from the robot to its waypoint q_k (m, 3 decimals).
    pub off_wp_m: f64,
}

impl SlotRow {
    /// The row of slot sample `s` against `rate_min_bps`.
    pub fn of(s: &crate::sim::SlotSample, rate_min_bps: f64) -> SlotRow {
        let round = |v: f64, digits: i32| {
            let f = 10f64.powi(digits);
            (v * f).round() / f
        };
        let off = (s.position[0] - s.waypoint[0]).hypot(s.position[1] - s.waypoint[1]);
        SlotRow {
            k: s.k,
            t_s: round(s.t_s, 3),
            los_ap: s.los_ap,
            los_irs: s.los_irs,
            rate_gbps: round(s.rate_bps / 1e9, 3),
            map_gbps: round(s.map_rate_bps / 1e9, 3),
            below_rmin: s.rate_bps < rate_min_bps,
            energy_j: round(s.energy_j, 2),
            planned_j: round(s.energy_planned_j, 2),
            off_wp_m: round(off, 3),
        }
    }
}

/// The message of [`SLOTS_TABLE`]: every slot up to the time it is logged.
#[derive(Debug, Clone, serde::Serialize, schemars::JsonSchema)]
pub struct SlotTable {
    /// One row per slot instant so far, in order of k.
    pub slots: Vec<SlotRow>,
}

/// The message of [`BLOCKER_STATE`]: the robot against the blockers at a telemetry sample.
#[derive(Debug, Clone, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct BlockerState {
    /// Simulation time (s).
    pub t_s: f64,
    /// Least clearance from the robot's disc to a blocker's ellipse (m; the signed distance
    /// minus the robot radius, negative in contact).
    pub clearance_m: f64,
    /// The nearest blocker, `BI kind` (I from 1, in the world's order).
    pub nearest: String,
    /// Blockers in the sensor's last scan.
    pub sensed_count: usize,
    /// Their labels, `BI kind`.
    pub sensed: Vec<String>,
}

/// The label of blocker `index` (from 0) of `kind`: `B1 person`.
pub fn blocker_label(index: usize, kind: &str) -> String {
    format!("B{} {kind}", index + 1)
}

/// A link's state for the state-transition panel: `LOS`, `blocker` (a moving blocker hides
/// the site, whether or not an obstacle does too) or `obstacle`.
pub fn link_state(los: bool, blocked_by_blocker: bool) -> &'static str {
    match (los, blocked_by_blocker) {
        (true, _) => "LOS",
        (false, true) => "blocker",
        (false, false) => "obstacle",
    }
}

/// The drive's state for the state-transition panel: `free`, `saturated` (the drive limits
/// cut the force), `braking` (the safety layer slows the reference) or `saturated, braking`.
pub fn drive_state(saturated: bool, braking: bool) -> &'static str {
    match (saturated, braking) {
        (false, false) => "free",
        (true, false) => "saturated",
        (false, true) => "braking",
        (true, true) => "saturated, braking",
    }
}

/// The fields [`telemetry_value`] adds to a [`crate::sim::Telemetry`], with their schemas.
fn telemetry_extras() -> [(&'static str, serde_json::Value); 4] {
    let string = |d: &str| serde_json::json!({"type": "string", "description": d});
    [
        (
            "est_error_m",
            serde_json::json!({
                "type": "number",
                "format": "double",
                "description": "Distance from the pose estimate (est_x_m, est_y_m) to the \
                                true position (m)",
            }),
        ),
        ("ap_link", string("Robot→AP ray: LOS, blocker or obstacle")),
        (
            "irs_link",
            string("Robot→IRS ray: LOS, blocker or obstacle"),
        ),
        (
            "drive",
            string("free, saturated, braking (the safety layer) or saturated, braking"),
        ),
    ]
}

/// The `/telemetry` message of `t`: its fields, a Gbit/s copy of each `X_bps`
/// ([`with_gbps`]), `est_error_m` (the distance from the pose estimate to the true pose) and
/// the states `ap_link`, `irs_link` ([`link_state`]) and `drive` ([`drive_state`]) for the
/// state-transition panel (a row per state, three rows in the layout's panel).
pub fn telemetry_value(t: &crate::sim::Telemetry) -> serde_json::Value {
    let mut v = with_gbps(t);
    if let Some(obj) = v.as_object_mut() {
        let e = (t.est_x_m - t.x_m).hypot(t.est_y_m - t.y_m);
        obj.insert("est_error_m".into(), serde_json::json!(e));
        let ap = link_state(t.los_ap, t.ap_blocked_by_blocker);
        obj.insert("ap_link".into(), serde_json::json!(ap));
        let irs = link_state(t.los_irs, t.irs_blocked_by_blocker);
        obj.insert("irs_link".into(), serde_json::json!(irs));
        let drive = drive_state(t.saturated, t.braking);
        obj.insert("drive".into(), serde_json::json!(drive));
    }
    v
}

/// The JSON schema of [`telemetry_value`]'s messages.
pub fn telemetry_schema() -> Vec<u8> {
    let mut schema: serde_json::Value =
        serde_json::from_slice(&json_schema_with_gbps::<crate::sim::Telemetry>())
            .expect("a schema parses");
    for (name, prop) in telemetry_extras() {
        if let Some(props) = schema
            .get_mut("properties")
            .and_then(serde_json::Value::as_object_mut)
        {
            props.insert(name.into(), prop);
        }
        if let Some(req) = schema
            .get_mut("required")
            .and_then(serde_json::Value::as_array_mut)
        {
            req.push(serde_json::json!(name));
        }
    }
    serde_json::to_vec(&schema).expect("a schema serialises")
}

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
    /// The safety layer: each time it begins to brake, for what, and the gap.
    pub const SAFETY: &str = "safety";
}

/// The JSON Schema of `T`, derived from the type itself (schemars, draft 2020-12): every
/// field with its type, arrays with their `items`, every field required. Foxglove parses a
/// `jsonschema` channel from it; a schema it cannot read drops the channel.
pub fn json_schema_of<T: schemars::JsonSchema>() -> Vec<u8> {
    serde_json::to_vec(&schemars::schema_for!(T)).expect("a schema serialises")
}

/// A recorded JSON message with a Gbit/s copy `X_gbps` of each `X_bps` number, so that the
/// layout's rate plots read in Gbit/s (the code stays in bit/s; the plot panels cannot scale
/// a series). Objects without `*_bps` fields come back unchanged.
pub fn with_gbps(value: &impl serde::Serialize) -> serde_json::Value {
    let mut v = serde_json::to_value(value).unwrap_or(serde_json::Value::Null);
    if let Some(obj) = v.as_object_mut() {
        let copies: Vec<(String, f64)> = obj
            .iter()
            .filter_map(|(k, x)| Some((k.strip_suffix("_bps")?.to_string(), x.as_f64()? / 1e9)))
            .collect();
        for (stem, gbps) in copies {
            obj.insert(format!("{stem}_gbps"), serde_json::json!(gbps));
        }
    }
    v
}

/// The JSON schema of `T` with the `X_gbps` properties that [`with_gbps`] adds.
pub fn json_schema_with_gbps<T: schemars::JsonSchema>() -> Vec<u8> {
    let mut schema = serde_json::to_value(schemars::schema_for!(T)).expect("a schema serialises");
    if let Some(props) = schema
        .get_mut("properties")
        .and_then(serde_json::Value::as_object_mut)
    {
        let stems: Vec<String> = props
            .keys()
            .filter_map(|k| k.strip_suffix("_bps").map(str::to_string))
            .collect();
        for stem in stems {
            props.insert(
                format!("{stem}_gbps"),
                serde_json::json!({
                    "type": "number",
                    "format": "double",
                    "description": format!("{stem}_bps in Gbit/s (for the plots)"),
                }),
            );
        }
    }
    serde_json::to_vec(&schema).expect("a schema serialises")
}

//! Topic names and the JSON schemas of the JSON channels.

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

/// JSON schema of a flat object whose fields are numbers or booleans.
pub(super) fn json_schema(title: &str, fields: &[(&str, &str)]) -> Vec<u8> {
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

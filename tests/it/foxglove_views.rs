//! What Foxglove needs of a recording and of the shipped layout, checked on a real episode of
//! the paper world (the pipeline `irsbot run` uses):
//! - every JSON channel's schema is one Foxglove's JSON-schema parser accepts (its rules,
//!   from Lichtblick's `parseJsonSchema.ts`, restated below), and every recorded message
//!   validates against it (`super::json_schema`) with exactly its properties;
//! - every message path of the layout names a recorded topic and a field of its schema; every
//!   panel has a title and sits in the layout tree; the radio-map colour range is the
//!   recorder's;
//! - the grids: `/radio_map` FLOAT32 dB, `/los_map` UINT8 RGBA fields, at distinct heights;
//! - the Metadata record `irsbot.episode` and the attachments (the world file's exact bytes,
//!   the summary);
//! - an infeasible plan is recorded too.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use irsbot::internals::record::topics;
use irsbot::pipeline::{self, Options};
use irsbot::World;
use serde_json::Value;

fn paper() -> World {
    World::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/paper.toml")).expect("paper")
}

pub(crate) fn record(world: &World, name: &str) -> (PathBuf, irsbot::pipeline::Run) {
    record_seeded(world, name, None)
}

/// `world`'s episode (the world's seed, or `seed`) recorded to `name` in the tests' directory.
pub(crate) fn record_seeded(
    world: &World,
    name: &str,
    seed: Option<u64>,
) -> (PathBuf, irsbot::pipeline::Run) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("foxglove");
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join(name);
    let run = pipeline::run(
        world,
        &Options {
            episode: pipeline::EpisodeConfig {
                recording: Some(path.clone()),
                seed,
                ..Default::default()
            },
            ..Default::default()
        },
    )
    .expect("run");
    (path, run)
}

/// Lichtblick's rules for a `jsonschema` channel: an object with `type: "object"`, each
/// property one `type` string among boolean, string, number, integer, object (recursively)
/// and array, an array with an `items` object whose `type` is one of those but array.
/// Anything else (a type list such as `["number", "null"]`, `$ref`, `anyOf`) drops the channel.
pub(crate) fn foxglove_accepts(schema: &Value, at: &str) -> Result<(), String> {
    if schema["type"] != "object" {
        return Err(format!("{at}: not `type: object`"));
    }
    let props = schema["properties"]
        .as_object()
        .ok_or(format!("{at}: no properties"))?;
    for (k, p) in props {
        let at = format!("{at}.{k}");
        match p["type"].as_str() {
            Some("boolean" | "string" | "number" | "integer") => {}
            Some("object") => foxglove_accepts(p, &at)?,
            Some("array") => match p["items"]["type"].as_str() {
                Some("boolean" | "string" | "number" | "integer") => {}
                Some("object") => foxglove_accepts(&p["items"], &at)?,
                other => return Err(format!("{at}: array items of type {other:?}")),
            },
            _ => return Err(format!("{at}: type {} is not one string", p["type"])),
        }
    }
    Ok(())
}

pub(crate) struct Recording {
    /// Topic → (schema name, schema encoding, schema bytes).
    pub(crate) schemas: BTreeMap<String, (String, String, Vec<u8>)>,
    /// Topic → messages (raw bytes), in log-time order.
    pub(crate) messages: BTreeMap<String, Vec<Vec<u8>>>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    attachments: BTreeMap<String, (String, Vec<u8>)>,
}

pub(crate) fn read(path: &Path) -> Recording {
    let bytes = std::fs::read(path).expect("recording");
    let mut r = Recording {
        schemas: BTreeMap::new(),
        messages: BTreeMap::new(),
        metadata: BTreeMap::new(),
        attachments: BTreeMap::new(),
    };
    for m in mcap::MessageStream::new(&bytes).expect("mcap") {
        let m = m.expect("message");
        if let Some(s) = &m.channel.schema {
            r.schemas.insert(
                m.channel.topic.clone(),
                (s.name.clone(), s.encoding.clone(), s.data.to_vec()),
            );
        }
        r.messages
            .entry(m.channel.topic.clone())
            .or_default()
            .push(m.data.to_vec());
    }
    let summary = mcap::read::Summary::read(&bytes)
        .expect("summary")
        .expect("a summary section");
    for i in &summary.metadata_indexes {
        let md = mcap::read::metadata(&bytes, i).expect("metadata");
        r.metadata.insert(md.name, md.metadata);
    }
    for i in &summary.attachment_indexes {
        let a = mcap::read::attachment(&bytes, i).expect("attachment");
        r.attachments
            .insert(a.name.clone(), (a.media_type.clone(), a.data.to_vec()));
    }
    r
}

#[test]
fn json_channels_have_schemas_foxglove_parses_and_every_message_validates() {
    let (path, _) = record(&paper(), "schemas.mcap");
    let rec = read(&path);
    let mut checked = 0;
    for topic in [topics::TELEMETRY, topics::SLOTS, topics::SLOTS_TABLE] {
        let (_, encoding, data) = &rec.schemas[topic];
        assert_eq!(encoding, "jsonschema", "{topic}");
        let schema: Value = serde_json::from_slice(data).expect("schema json");
        foxglove_accepts(&schema, topic).unwrap();
        let validator = crate::json_schema::Validator::new(&schema).expect("a schema it knows");
        let props: BTreeSet<&String> = schema["properties"]
            .as_object()
            .expect("properties")
            .keys()
            .collect();
        for m in &rec.messages[topic] {
            let v: Value = serde_json::from_slice(m).expect("message json");
            if let Err(e) = validator.validate(&v, topic) {
                panic!("{topic}: {v} does not validate: {e}");
            }
            let keys: BTreeSet<&String> = v.as_object().expect("object").keys().collect();
            assert_eq!(keys, props, "{topic}: message keys differ from the schema");
            checked += 1;
        }
    }
    assert!(checked > 600, "{checked} messages");
    // A schema that Foxglove would drop is caught: an Option field (schemars: a type list).
    let bad: Value = serde_json::json!({"type": "object", "properties": {
        "x": {"type": ["number", "null"]}, "p": {"type": "array"}}});
    assert!(foxglove_accepts(&bad, "bad").is_err());
}

#[test]
fn the_layout_names_recorded_fields_and_every_panel_is_titled_and_placed() {
    let (path, _) = record(&paper(), "layout.mcap");
    let rec = read(&path);
    let layout: Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/foxglove/irsbot-layout.json"
        ))
        .expect("layout"),
    )
    .expect("layout json");
    let fields = |topic: &str| -> BTreeSet<String> {
        let (_, _, data) = rec
            .schemas
            .get(topic)
            .unwrap_or_else(|| panic!("layout names {topic}, which is not recorded"));
        let s: Value = serde_json::from_slice(data).expect("schema");
        s["properties"]
            .as_object()
            .expect("properties")
            .keys()
            .cloned()
            .collect()
    };
    // The topics of blockers and of the estimate are not in the paper world's recording:
    // `foxglove_scenarios` checks them on a factory one.
    let scenario = |topic: &str| topics::SCENARIO_TOPICS.contains(&topic);
    let check_path = |path: &str| {
        let (topic, field) = path.split_once('.').expect("topic.field");
        if scenario(topic) {
            return;
        }
        assert!(
            fields(topic).contains(field),
            "layout path {path}: {topic} has no field {field}"
        );
    };
    fn leaves(n: &Value, out: &mut Vec<String>) {
        match n {
            Value::String(s) => out.push(s.clone()),
            _ => {
                leaves(&n["first"], out);
                leaves(&n["second"], out);
            }
        }
    }
    let mut placed = Vec::new();
    leaves(&layout["layout"], &mut placed);
    let configs = layout["configById"].as_object().expect("configById");
    let ids: BTreeSet<&String> = configs.keys().collect();
    assert_eq!(
        ids,
        placed.iter().collect(),
        "panels and the layout tree differ"
    );
    let mut paths = 0;
    for (id, cfg) in configs {
        for key in ["foxglovePanelTitle", "lichtblickPanelTitle"] {
            assert!(
                cfg[key].as_str().is_some_and(|t| !t.is_empty()),
                "{id}: no {key}"
            );
        }
        if id.starts_with("Plot!") || id.starts_with("StateTransitions!") {
            for p in cfg["paths"].as_array().expect("paths") {
                check_path(p["value"].as_str().expect("path"));
                paths += 1;
            }
        }
        if id.starts_with("Table!") {
            check_path(cfg["topicPath"].as_str().expect("topicPath"));
        }
        if id.starts_with("RosOut!") {
            assert_eq!(cfg["topicToRender"], topics::EVENTS);
        }
        if id.starts_with("3D!") {
            let t = cfg["topics"].as_object().expect("topics");
            for topic in t.keys().filter(|t| !scenario(t)) {
                assert!(
                    rec.messages.contains_key(topic),
                    "3D shows unrecorded {topic}"
                );
            }
            let (lo, hi) = topics::RADIO_MAP_RANGE_DB;
            let map = &t[topics::RADIO_MAP];
            assert_eq!(map["colorMode"], "colormap");
            assert_eq!(map["colorField"], "snr_db");
            assert_eq!(
                (map["minValue"].as_f64(), map["maxValue"].as_f64()),
                (Some(lo), Some(hi))
            );
            assert_eq!(t[topics::LOS_MAP]["colorMode"], "rgba-fields");
        }
    }
    assert!(paths >= 15, "{paths} paths");
}

/// The panel boxes (x, y, w, h) of a layout tree in a `w`×`h` area, by their split percentages.
fn boxes(n: &Value, (x, y, w, h): (f64, f64, f64, f64), out: &mut BTreeMap<String, [f64; 4]>) {
    if let Value::String(id) = n {
        out.insert(id.clone(), [x, y, w, h]);
        return;
    }
    let f = n["splitPercentage"].as_f64().unwrap_or(50.0) / 100.0;
    if n["direction"] == "row" {
        boxes(&n["first"], (x, y, w * f, h), out);
        boxes(&n["second"], (x + w * f, y, w * (1.0 - f), h), out);
    } else {
        boxes(&n["first"], (x, y, w, h * f), out);
        boxes(&n["second"], (x, y + h * f, w, h * (1.0 - f)), out);
    }
}

/// What makes the layout readable (docs/foxglove.md, *What "readable" means*): the room
/// framed (the 3D panel aims at `targetOffset`), a view following the robot, transforms
/// preloaded, legends beside the data without values, the slots table on its topic, and on
/// a 1920×1080 window (panel area 1920×958 px: the panel boxes of render.sh's report.json) every
/// plot at least 230 px tall and 420 px wide.
#[test]
fn the_layout_frames_the_room_and_keeps_every_panel_readable() {
    let layout: Value = serde_json::from_str(include_str!("../../foxglove/irsbot-layout.json"))
        .expect("layout json");
    let c = &layout["configById"];
    let [w, h] = paper().room_m;
    let room = &c["3D!irsbot"]["cameraState"];
    for key in ["target", "targetOffset"] {
        let v: Vec<f64> = room[key]
            .as_array()
            .expect(key)
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(v, [w / 2.0, h / 2.0, 0.0], "{key}");
    }
    assert_eq!(c["3D!irsbot"]["followMode"], "follow-none");
    assert_eq!(c["3D!follow"]["followMode"], "follow-position");
    assert_eq!(c["3D!follow"]["followTf"], "robot");
    let mut area = BTreeMap::new();
    boxes(&layout["layout"], (0.0, 0.0, 1920.0, 958.0), &mut area);
    for (id, cfg) in c.as_object().expect("configs") {
        let [_, _, bw, bh] = area[id];
        if id.starts_with("3D!") {
            assert_eq!(cfg["scene"]["transforms"]["enablePreloading"], true, "{id}");
        }
        if id.starts_with("Plot!") || id.starts_with("StateTransitions!") {
            assert!(bw >= 420.0 && bh >= 230.0, "{id}: {bw:.0}×{bh:.0} px");
        }
        if id.starts_with("Plot!") {
            // The legend beside the plot, not over it: Lichtblick's legend rows are 30 px high
            // (PlotLegendRow's ROW_HEIGHT), one per series, and must fit beside the plot
            // (panel toolbar 26 px); 170 px shows a 12-character label whole (140 px cut a
            // 10-character one in the 1080p screenshots).
            let n = cfg["paths"].as_array().unwrap().len() as f64;
            assert_eq!(
                cfg["legendDisplay"], "left",
                "{id}: the legend floats over the data"
            );
            assert!(cfg["sidebarDimension"].as_f64().unwrap() >= 170.0, "{id}");
            assert!(30.0 * n <= bh - 26.0, "{id}: {n} legend rows in {bh:.0} px");
            assert_eq!(cfg["showLegend"], true, "{id}");
            assert_eq!(cfg["showPlotValuesInLegend"], false, "{id}");
            for p in cfg["paths"].as_array().unwrap() {
                let label = p["label"].as_str().expect("label");
                assert!(
                    !label.is_empty() && label.chars().count() <= 12,
                    "{id}: {label}"
                );
            }
        }
    }
    assert_eq!(
        c["Table!slots"]["topicPath"],
        format!("{}.slots", topics::SLOTS_TABLE)
    );
}

#[test]
fn grids_shadows_events_metadata_and_attachments() {
    use foxglove::messages::Grid;
    use foxglove::Decode;
    let world = paper();
    let (path, run) = record(&world, "meta.mcap");
    let rec = read(&path);
    // The grids: FLOAT32 dB and UINT8 RGBA + class, at distinct heights, the map's size.
    let grid = |topic: &str| Grid::decode(rec.messages[topic][0].as_slice()).expect("grid");
    let (snr, los) = (grid(topics::RADIO_MAP), grid(topics::LOS_MAP));
    let names = |g: &Grid| g.fields.iter().map(|f| f.name.clone()).collect::<Vec<_>>();
    assert_eq!(names(&snr), ["snr_db"]);
    assert_eq!(names(&los), ["red", "green", "blue", "alpha", "los_class"]);
    let z = |g: &Grid| {
        g.pose
            .as_ref()
            .and_then(|p| p.position.as_ref())
            .map(|p| p.z)
    };
    assert_eq!(z(&snr), Some(topics::RADIO_MAP_Z_M));
    assert_eq!(z(&los), Some(topics::LOS_MAP_Z_M));
    let map = run.radio.map.as_ref().expect("a recorded run has its map");
    let cells = map.len();
    assert_eq!(los.data.len(), 5 * cells);
    for (i, c) in map.class.iter().enumerate() {
        let (r, g, b) = c.rgb();
        assert_eq!(los.data[5 * i..5 * i + 5], [r, g, b, 255, *c as u8]);
    }
    assert_shadows_inscribed(&rec, &world);
    // The map is inside the layout's colour range: no radio warning.
    let events: Vec<foxglove::messages::Log> = rec.messages[topics::EVENTS]
        .iter()
        .map(|m| foxglove::messages::Log::decode(m.as_slice()).expect("log"))
        .collect();
    assert!(events.iter().all(|e| e.name != "radio"));
    let sources: BTreeSet<&str> = events.iter().map(|e| e.name.as_str()).collect();
    assert!(
        sources.is_subset(&BTreeSet::from(["planner", "physics", "qos"])),
        "{sources:?}"
    );
    // The paper episode misses QoS at 1.5 Gbit/s: the slot shortfalls are warnings.
    assert!(events
        .iter()
        .any(|e| e.name == "qos" && e.level == foxglove::messages::log::Level::Warning as i32));
    // At rest at t = 0 the robot already faces its first move (the heading is held, not 0).
    let first: Value = serde_json::from_slice(&rec.messages[topics::TELEMETRY][0]).unwrap();
    assert_eq!(first["speed_mps"], 0.0);
    let wp = &run.plan.plan().waypoints;
    let d = wp
        .windows(2)
        .map(|w| w[1] - w[0])
        .find(|d| d.norm() > 1e-3)
        .unwrap();
    assert_eq!(first["heading_rad"].as_f64(), Some(d.y.atan2(d.x)));
    assert_ne!(first["heading_rad"].as_f64(), Some(0.0));
    assert_metadata_and_attachments(&rec, &run);
}

/// A map beyond the layout's colour range (20 dB more transmit power: the peak moves from 31 to
/// 51 dB) is announced on /events.
#[test]
fn a_map_beyond_the_colour_range_is_announced() {
    use foxglove::Decode;
    let world = paper();
    let mut f = world.file().clone();
    f.radio.tx_power_dbm += 20.0;
    let loud = World::from_parts(f, world.text().to_string(), world.source.clone()).unwrap();
    let (path, _) = record(&loud, "loud.mcap");
    let warned = read(&path).messages[topics::EVENTS]
        .iter()
        .map(|m| foxglove::messages::Log::decode(m.as_slice()).expect("log"))
        .any(|e| e.name == "radio" && e.level == foxglove::messages::log::Level::Warning as i32);
    assert!(warned, "no colour-range warning for a 51 dB map");
}

/// An infeasible plan: scene, maps, the best path, the planner's warning and metadata.
#[test]
fn an_infeasible_plan_records_the_scene_maps_and_best_path() {
    let world = paper();
    let w = world
        .with_overrides(&irsbot::Overrides {
            rate_min_gbps: Some(5.0),
            ..Default::default()
        })
        .unwrap();
    let (path, run) = record(&w, "infeasible.mcap");
    assert!(!run.summary().plan.feasible && run.summary().episode_skipped);
    assert_eq!(run.report.recording.as_deref(), Some(path.as_path()));
    let rec = read(&path);
    for t in [
        topics::SCENE,
        topics::RADIO_MAP,
        topics::LOS_MAP,
        topics::PLAN,
        topics::EVENTS,
    ] {
        assert!(
            rec.messages.contains_key(t),
            "infeasible recording lacks {t}"
        );
    }
    assert!(!rec.messages.contains_key(topics::TELEMETRY));
    assert_eq!(rec.metadata["irsbot.episode"]["feasible"], "false");
    // The robot stands at its start: its entity's frame has a transform (no "missing
    // transform" in the 3D panel).
    assert_scene_frames_have_transforms(&rec);
    let tf = transforms(&rec);
    assert_eq!(tf.len(), 1);
    let t = tf[0].translation.as_ref().expect("translation");
    assert_eq!([t.x, t.y], [w.robot.start_m.x, w.robot.start_m.y]);
}

fn transforms(rec: &Recording) -> Vec<foxglove::messages::FrameTransform> {
    use foxglove::Decode;
    rec.messages
        .get(topics::TF)
        .map(|ms| {
            ms.iter()
                .map(|m| foxglove::messages::FrameTransform::decode(m.as_slice()).expect("tf"))
                .collect()
        })
        .unwrap_or_default()
}

/// Every entity of `/scene` not in `world` is in a frame that `/tf` gives (child of `world`)
/// at or before the entity's timestamp.
fn assert_scene_frames_have_transforms(rec: &Recording) {
    use foxglove::Decode;
    let ns = |t: &Option<foxglove::messages::Timestamp>| {
        t.as_ref().map_or(0, |t| {
            u64::from(t.sec()) * 1_000_000_000 + u64::from(t.nsec())
        })
    };
    let tf = transforms(rec);
    let mut foreign = 0;
    for m in &rec.messages[topics::SCENE] {
        let update = foxglove::messages::SceneUpdate::decode(m.as_slice()).expect("scene");
        for e in update.entities.iter().filter(|e| e.frame_id != "world") {
            foreign += 1;
            assert!(
                tf.iter().any(|t| t.child_frame_id == e.frame_id
                    && t.parent_frame_id == "world"
                    && ns(&t.timestamp) <= ns(&e.timestamp)),
                "/scene entity {} in frame {} has no transform at its time",
                e.id,
                e.frame_id
            );
        }
    }
    assert!(
        foreign > 0,
        "no entity outside `world`: the check checked nothing"
    );
}

/// `/slots_planned_vs_realised`: the n-th message holds the rows of the first n slots, each the
/// rounded `/slots` sample, at that slot's time; the table a person sees at the end is the
/// whole episode.
#[test]
fn the_slots_table_holds_every_slot_so_far() {
    let (path, run) = record(&paper(), "table.mcap");
    let rec = read(&path);
    assert_scene_frames_have_transforms(&rec);
    let slots: Vec<Value> = rec.messages[topics::SLOTS]
        .iter()
        .map(|m| serde_json::from_slice(m).expect("slot"))
        .collect();
    let tables: Vec<Value> = rec.messages[topics::SLOTS_TABLE]
        .iter()
        .map(|m| serde_json::from_slice(m).expect("table"))
        .collect();
    let k_slots = run.plan.plan().waypoints.len();
    assert_eq!(slots.len(), k_slots);
    assert_eq!(tables.len(), k_slots);
    let r_min = paper().mission.rate_min_bps;
    let close = |a: &Value, b: f64, step: f64| {
        let a = a.as_f64().expect("number");
        assert!(
            (a - b).abs() <= 0.5 * step + 1e-12,
            "{a} vs {b} (step {step})"
        );
    };
    for (n, t) in tables.iter().enumerate() {
        let rows = t["slots"].as_array().expect("slots");
        assert_eq!(rows.len(), n + 1, "message {n}");
        for (i, (row, s)) in rows.iter().zip(&slots).enumerate() {
            assert_eq!(row["k"], i, "message {n}");
            assert_eq!(row["los_ap"], s["los_ap"]);
            assert_eq!(row["los_irs"], s["los_irs"]);
            let rate = s["rate_bps"].as_f64().unwrap();
            assert_eq!(row["below_rmin"], rate < r_min);
            close(&row["rate_gbps"], rate / 1e9, 1e-3);
            close(
                &row["map_gbps"],
                s["map_rate_bps"].as_f64().unwrap() / 1e9,
                1e-3,
            );
            close(&row["energy_j"], s["energy_j"].as_f64().unwrap(), 1e-2);
            close(
                &row["planned_j"],
                s["energy_planned_j"].as_f64().unwrap(),
                1e-2,
            );
            close(&row["t_s"], s["t_s"].as_f64().unwrap(), 1e-3);
        }
    }
    let last = tables.last().unwrap()["slots"].as_array().unwrap();
    assert!(
        last.iter().any(|r| r["below_rmin"] == true),
        "the paper episode misses QoS"
    );
    assert!(last.iter().any(|r| r["off_wp_m"].as_f64().unwrap() > 0.0));
}

/// The shadows of /scene: one entity per site, triangle fans between the floor and the grids,
/// translucent, in the site's NLOS colour; every triangle's centroid has no line of sight to
/// that site (the fans are inscribed in the shadows).
fn assert_shadows_inscribed(rec: &Recording, world: &World) {
    use foxglove::Decode;
    let scene = foxglove::messages::SceneUpdate::decode(rec.messages[topics::SCENE][0].as_slice())
        .expect("scene");
    const _: () = assert!(0.0 < topics::SHADOW_Z_M && topics::SHADOW_Z_M < topics::RADIO_MAP_Z_M);
    let z_r = world.robot.antenna_height_m;
    for (id, site, class) in [
        (
            "shadows-ap",
            world.access_point.site,
            irsbot::internals::radio::LosClass::NlosAp,
        ),
        (
            "shadows-irs",
            world.irs.site,
            irsbot::internals::radio::LosClass::NlosIrs,
        ),
    ] {
        let e = scene
            .entities
            .iter()
            .find(|e| e.id == id)
            .unwrap_or_else(|| panic!("no entity {id}"));
        assert!(!e.triangles.is_empty(), "{id}");
        let at = irsbot::internals::geometry::Vec3::new(
            site.position_m.x,
            site.position_m.y,
            site.height_m,
        );
        for t in &e.triangles {
            let c = t.color.as_ref().expect("colour");
            let (r, g, b) = class.rgb();
            assert_eq!(
                [c.r, c.g, c.b],
                [r as f64 / 255.0, g as f64 / 255.0, b as f64 / 255.0]
            );
            assert!(c.a > 0.0 && c.a < 1.0);
            assert!(t.points.len() >= 3 && t.points.len() % 3 == 0);
            assert!(t.points.iter().all(|p| p.z == topics::SHADOW_Z_M));
            for tri in t.points.chunks_exact(3) {
                let x = (tri[0].x + tri[1].x + tri[2].x) / 3.0;
                let y = (tri[0].y + tri[1].y + tri[2].y) / 3.0;
                let q = irsbot::internals::geometry::Vec3::new(x, y, z_r);
                assert!(
                    !irsbot::internals::geometry::line_of_sight(&world.obstacles, q, at),
                    "{id}: ({x}, {y})"
                );
            }
        }
    }
}

/// The episode's metadata record and its two attachments (the world file, the summary).
fn assert_metadata_and_attachments(rec: &Recording, run: &irsbot::pipeline::Run) {
    let md = &rec.metadata["irsbot.episode"];
    let s = run.summary();
    assert_eq!(md["world"], "paper");
    assert_eq!(md["irs_elements"], "64");
    assert_eq!(md["seed"], "0");
    assert_eq!(md["qos_met"], s.radio.qos_met.unwrap().to_string());
    assert_eq!(
        md["energy_realised_j"],
        s.energy.energy_realised_j.unwrap().to_string()
    );
    assert_eq!(md["irsbot_version"], env!("CARGO_PKG_VERSION"));
    let (mt, toml) = &rec.attachments["paper.toml"];
    assert_eq!(mt, "application/toml");
    assert_eq!(
        toml,
        &std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/paper.toml")).unwrap()
    );
    let (mt, json) = &rec.attachments["summary.json"];
    assert_eq!(mt, "application/json");
    let attached: Value = serde_json::from_slice(json).expect("summary json");
    let mut expected = serde_json::to_value(s).unwrap();
    expected
        .as_object_mut()
        .unwrap()
        .retain(|k, _| !k.ends_with("_ms") && k != "recording");
    assert_eq!(attached, expected);
}

#[test]
fn the_same_episode_records_the_same_bytes_from_any_world_path() {
    // The world file read from another folder (same name and bytes) and written elsewhere.
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("foxglove-elsewhere");
    std::fs::create_dir_all(&dir).unwrap();
    let copy = dir.join("paper.toml");
    std::fs::copy(
        concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/paper.toml"),
        &copy,
    )
    .unwrap();
    let (a, _) = record(&paper(), "here.mcap");
    let (b, _) = record(&World::from_file(&copy).unwrap(), "elsewhere.mcap");
    assert!(std::fs::read(a).unwrap() == std::fs::read(b).unwrap());
}

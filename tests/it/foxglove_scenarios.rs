//! The scenario topics of a recording (issue 20 item 8), on a factory episode (seed 1, the
//! pipeline's defaults):
//! - `/blockers`: one entity per blocker per telemetry sample, at the true pose (a path
//!   blocker that never came near the robot where its path puts it at that time), coloured and
//!   labelled, the sensed ones ringed, and the lines robot→sensed blocker;
//! - `/blockers/state`: the least clearance, recomputed from the recorded poses, never below
//!   the episode's minimum;
//! - a `safety` event per intervention the summary counts;
//! - the estimate (`/tf` world→`robot_estimate`, `/robot/estimate`, `est_error_m`) equal to
//!   the telemetry's, the links orange while a blocker blocks them;
//! - the layout's message paths and 3D topics on this recording;
//! - a world without blockers and without localisation noise records none of this.

use std::collections::BTreeSet;
use std::path::PathBuf;

use foxglove::messages::{FrameTransform, Log, PoseInFrame, SceneUpdate};
use foxglove::Decode;
use irsbot::internals::geometry::{EllipticCylinder, Vec2};
use irsbot::internals::record::topics;
use irsbot::internals::sim::blockers::{path_pose, BlockerPose};
use irsbot::internals::world::BlockerMotion;
use irsbot::pipeline;
use irsbot::World;
use serde_json::Value;

use super::foxglove_views::{foxglove_accepts, read, record_seeded, Recording};

fn factory() -> World {
    World::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/factory.toml")).expect("factory")
}

fn record(world: &World, name: &str, seed: u64) -> (PathBuf, pipeline::Run) {
    record_seeded(world, name, Some(seed))
}

fn json(rec: &Recording, topic: &str) -> Vec<Value> {
    rec.messages
        .get(topic)
        .map(|ms| {
            ms.iter()
                .map(|m| serde_json::from_slice(m).expect("json"))
                .collect()
        })
        .unwrap_or_default()
}

fn decode<T: Decode>(rec: &Recording, topic: &str) -> Vec<T> {
    rec.messages[topic]
        .iter()
        .map(|m| T::decode(m.as_slice()).expect("decode"))
        .collect()
}

fn ns(t: &Option<foxglove::messages::Timestamp>) -> u64 {
    t.as_ref().map_or(0, |t| {
        u64::from(t.sec()) * 1_000_000_000 + u64::from(t.nsec())
    })
}

fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"))
}

/// A factory episode's recording and what the tests compare it with (recorded once).
struct Fixture {
    world: World,
    rec: Recording,
    tel: Vec<Value>,
    /// The robot (world→robot) and the estimate (world→robot_estimate) at each sample.
    robot: Vec<(u64, Vec2)>,
    estimate: Vec<(u64, Vec2)>,
    min_clearance_blockers_m: f64,
    safety_interventions: usize,
}

fn fixture() -> &'static Fixture {
    static F: std::sync::OnceLock<Fixture> = std::sync::OnceLock::new();
    F.get_or_init(|| {
        let world = factory();
        let (path, run) = record(&world, "factory-1.mcap", 1);
        let rec = read(&path);
        let s = run.summary();
        let tel = json(&rec, topics::TELEMETRY);
        let tf: Vec<FrameTransform> = decode(&rec, topics::TF);
        let pose_at = |frame: &str| -> Vec<(u64, Vec2)> {
            tf.iter()
                .filter(|t| t.child_frame_id == frame)
                .map(|t| {
                    let p = t.translation.as_ref().expect("translation");
                    (ns(&t.timestamp), Vec2::new(p.x, p.y))
                })
                .collect()
        };
        let (robot, estimate) = (pose_at("robot"), pose_at(topics::ESTIMATE_FRAME));
        Fixture {
            min_clearance_blockers_m: s.scenario.min_clearance_blockers_m.expect("blockers"),
            safety_interventions: s.scenario.safety_interventions.expect("interventions"),
            world,
            rec,
            tel,
            robot,
            estimate,
        }
    })
}

#[test]
fn the_estimate_is_the_telemetrys() {
    let Fixture {
        rec,
        tel,
        robot,
        estimate,
        ..
    } = fixture();
    assert!(tel.len() > 500, "{} samples", tel.len());
    assert_eq!(robot.len(), tel.len());
    assert_eq!(estimate.len(), tel.len());
    // The estimate: /tf, /robot/estimate and est_error_m are the telemetry's.
    let est_poses: Vec<PoseInFrame> = decode(rec, topics::ROBOT_ESTIMATE);
    assert_eq!(est_poses.len(), tel.len());
    let mut max_err: f64 = 0.0;
    for (((t, (_, q)), (_, e)), p) in tel.iter().zip(robot).zip(estimate).zip(&est_poses) {
        assert_eq!([q.x, q.y], [f(t, "x_m"), f(t, "y_m")]);
        assert_eq!([e.x, e.y], [f(t, "est_x_m"), f(t, "est_y_m")]);
        let pp = p.pose.as_ref().unwrap().position.as_ref().unwrap();
        assert_eq!([pp.x, pp.y], [e.x, e.y]);
        let err = f(t, "est_error_m");
        assert!((err - (e - q).norm()).abs() <= 1e-12, "{err}");
        max_err = max_err.max(err);
    }
    // 3 cm localisation noise (factory.toml), filtered: an error, of centimetres.
    assert!(
        max_err > 1e-3 && max_err < 0.3,
        "estimate error up to {max_err} m"
    );
}

/// `/blockers` decoded, and centres[k][i]: blocker i at sample k (checking one entity per
/// blocker per sample, at the sample's time, its size and label).
fn blocker_centres(fx: &Fixture) -> (Vec<SceneUpdate>, Vec<Vec<Vec2>>) {
    let Fixture {
        world,
        rec,
        tel,
        robot,
        ..
    } = fx;
    let n = world.blockers.len();
    assert!(n >= 10, "{n} blockers");
    // /blockers: every blocker once per sample, at the telemetry's times.
    let updates: Vec<SceneUpdate> = decode(rec, topics::BLOCKERS);
    assert_eq!(updates.len(), tel.len());
    let ids: BTreeSet<String> = (0..n)
        .map(|i| format!("blocker-{i}"))
        .chain(["sensed".to_string()])
        .collect();
    // centres[k][i]: blocker i at sample k.
    let mut centres: Vec<Vec<Vec2>> = Vec::new();
    let mut sensed_lines = 0;
    for (k, u) in updates.iter().enumerate() {
        let got: BTreeSet<String> = u.entities.iter().map(|e| e.id.clone()).collect();
        assert_eq!(got, ids, "sample {k}");
        assert_eq!(u.entities.len(), n + 1);
        let mut c = vec![Vec2::zeros(); n];
        for e in &u.entities {
            assert_eq!(ns(&e.timestamp), robot[k].0);
            if let Some(i) = e.id.strip_prefix("blocker-") {
                let i: usize = i.parse().unwrap();
                let b = &world.blockers[i];
                let cyl = &e.cylinders[0];
                let p = cyl.pose.as_ref().unwrap().position.as_ref().unwrap();
                c[i] = Vec2::new(p.x, p.y);
                let size = cyl.size.as_ref().unwrap();
                assert_eq!(
                    [size.x, size.y, size.z],
                    [2.0 * b.semi_axes_m[0], 2.0 * b.semi_axes_m[1], b.height_m]
                );
                assert_eq!(e.texts[0].text, format!("B{} {}", i + 1, b.kind));
            } else {
                sensed_lines += e.lines.iter().map(|l| l.points.len() / 2).sum::<usize>();
            }
        }
        centres.push(c);
    }
    assert!(sensed_lines > 0, "no sensed blocker in the episode");

    (updates, centres)
}

#[test]
fn every_blocker_is_recorded_at_every_sample_at_its_true_pose() {
    let fx = fixture();
    let (world, robot) = (&fx.world, &fx.robot);
    let (_, centres) = blocker_centres(fx);
    // True positions: a path blocker that never came within 0.5 m of the robot never
    // yielded (it yields within 2 cm), so it is where its path formula puts it.
    let mut checked = 0;
    for (i, b) in world.blockers.iter().enumerate() {
        let far = centres
            .iter()
            .zip(robot.iter())
            .all(|(c, (_, q))| (c[i] - q).norm() - b.semi_axes_m[0] - world.robot.radius_m > 0.5);
        if !far || !matches!(b.motion, BlockerMotion::Path { .. }) {
            continue;
        }
        let mut prev = BlockerPose {
            center: centres[0][i],
            heading_rad: 0.0,
            velocity: Vec2::zeros(),
        };
        for (c, (t_ns, _)) in centres.iter().zip(robot.iter()) {
            let p = path_pose(&b.motion, *t_ns as f64 * 1e-9, prev);
            assert!(
                (p.center - c[i]).norm() <= 1e-6,
                "B{} at t = {t_ns} ns: recorded {:?}, path {:?}",
                i + 1,
                c[i],
                p.center
            );
            prev = p;
        }
        checked += 1;
    }
    assert!(checked >= 5, "only {checked} path blockers checked");
}

#[test]
fn the_blocker_state_is_the_least_clearance_of_the_recorded_poses() {
    let fx = fixture();
    let (world, rec, tel, robot) = (&fx.world, &fx.rec, &fx.tel, &fx.robot);
    let (updates, centres) = blocker_centres(fx);
    // /blockers/state: its schema, and the least clearance recomputed from the poses.
    let (_, _, schema) = &rec.schemas[topics::BLOCKER_STATE];
    let schema: Value = serde_json::from_slice(schema).unwrap();
    foxglove_accepts(&schema, topics::BLOCKER_STATE).unwrap();
    let validator = crate::json_schema::Validator::new(&schema).unwrap();
    let states = json(rec, topics::BLOCKER_STATE);
    assert_eq!(states.len(), tel.len());
    let props: Vec<&String> = schema["properties"].as_object().unwrap().keys().collect();
    // The schema of `sensed`'s items is checked on real labels, not only on empty lists.
    assert!(
        states
            .iter()
            .any(|st| st["sensed"].as_array().is_some_and(|a| !a.is_empty())),
        "no scan sensed a blocker"
    );
    let mut least = f64::INFINITY;
    for (k, st) in states.iter().enumerate() {
        validator.validate(st, topics::BLOCKER_STATE).unwrap();
        let keys: Vec<&String> = st.as_object().unwrap().keys().collect();
        assert_eq!(
            keys, props,
            "/blockers/state: message keys differ from the schema"
        );
        let q = robot[k].1;
        let (mut best, mut who) = (f64::INFINITY, 0);
        for (i, b) in world.blockers.iter().enumerate() {
            let u = &updates[k].entities[i];
            let o = u.cylinders[0]
                .pose
                .as_ref()
                .unwrap()
                .orientation
                .as_ref()
                .unwrap();
            let yaw = 2.0 * o.z.atan2(o.w);
            let d = EllipticCylinder::new(centres[k][i], b.semi_axes_m, yaw, b.height_m)
                .signed_distance(q)
                - world.robot.radius_m;
            if d < best {
                (best, who) = (d, i);
            }
        }
        assert!((f(st, "clearance_m") - best).abs() <= 1e-9, "sample {k}");
        assert_eq!(
            st["nearest"],
            format!("B{} {}", who + 1, world.blockers[who].kind)
        );
        assert_eq!(
            st["sensed_count"].as_u64().unwrap() as usize,
            st["sensed"].as_array().unwrap().len()
        );
        least = least.min(best);
    }
    let min_summary = fx.min_clearance_blockers_m;
    assert!(
        least >= min_summary - 1e-9 && least < min_summary + 0.05,
        "{least} vs {min_summary}"
    );
}

#[test]
fn interventions_are_safety_events_and_blocked_links_are_orange() {
    let fx = fixture();
    let (world, rec, tel) = (&fx.world, &fx.rec, &fx.tel);
    // One `safety` event per intervention.
    let events: Vec<Log> = decode(rec, topics::EVENTS);
    let safety: Vec<&Log> = events.iter().filter(|e| e.name == "safety").collect();
    let count = fx.safety_interventions;
    assert!(count > 0);
    assert_eq!(safety.len(), count);
    for e in &safety {
        assert!(
            e.message.starts_with("safety: braking for "),
            "{}",
            e.message
        );
        assert!(e.message.contains("gap "), "{}", e.message);
    }
    let labels: Vec<String> = world
        .blockers
        .iter()
        .enumerate()
        .map(|(i, b)| format!("blocker B{} {} (gap", i + 1, b.kind))
        .collect();
    let for_blockers = safety
        .iter()
        .filter(|e| e.message.contains("blocker"))
        .inspect(|e| {
            assert!(
                labels.iter().any(|l| e.message.contains(l.as_str())),
                "{}",
                e.message
            )
        })
        .count();
    assert!(for_blockers > 0, "no intervention for a blocker");

    // The links: orange while a blocker alone (or with an obstacle) hides the site.
    let links: Vec<SceneUpdate> = decode(rec, topics::LINKS);
    let mut orange = 0;
    for (t, u) in tel.iter().zip(&links) {
        for (id, los, blk, state) in [
            ("link-ap", "los_ap", "ap_blocked_by_blocker", "ap_link"),
            ("link-irs", "los_irs", "irs_blocked_by_blocker", "irs_link"),
        ] {
            let e = u.entities.iter().find(|e| e.id == id).unwrap();
            let c = e.lines[0].color.as_ref().unwrap();
            let (los, blk) = (t[los] == true, t[blk] == true);
            let want = match (los, blk) {
                (true, _) => [0.2, 1.0, 0.3],
                (false, true) => [1.0, 0.55, 0.0],
                (false, false) => [1.0, 0.2, 0.2],
            };
            assert_eq!([c.r, c.g, c.b], want, "{id} at {}", t["t_s"]);
            let named = match (los, blk) {
                (true, _) => "LOS",
                (false, true) => "blocker",
                (false, false) => "obstacle",
            };
            assert_eq!(t[state], named);
            orange += usize::from(!los && blk);
        }
    }
    assert!(orange > 0, "no link blocked by a blocker");
    assert!(tel.iter().any(|t| t["drive"] == "braking"));
    assert_layout_on(rec);
}

/// Every message path and 3D topic of the layout is in the factory recording.
fn assert_layout_on(rec: &Recording) {
    let layout: Value = serde_json::from_str(include_str!("../../foxglove/irsbot-layout.json"))
        .expect("layout json");
    let fields = |topic: &str| -> BTreeSet<String> {
        let (_, _, data) = rec
            .schemas
            .get(topic)
            .unwrap_or_else(|| panic!("layout names {topic}, not recorded"));
        let s: Value = serde_json::from_slice(data).unwrap();
        s["properties"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect()
    };
    let mut scenario_paths = 0;
    for (id, cfg) in layout["configById"].as_object().unwrap() {
        if let Some(paths) = cfg["paths"].as_array() {
            for p in paths {
                let path = p["value"].as_str().unwrap();
                let (topic, field) = path.split_once('.').unwrap();
                assert!(fields(topic).contains(field), "{id}: {path}");
                scenario_paths += usize::from(
                    topics::SCENARIO_TOPICS.contains(&topic)
                        || ["speed_scale", "est_error_m", "ap_link", "irs_link", "drive"]
                            .contains(&field),
                );
            }
        }
        if id.starts_with("3D!") {
            let t = cfg["topics"].as_object().unwrap();
            for topic in topics::SCENARIO_TOPICS
                .iter()
                .filter(|t| **t != topics::BLOCKER_STATE)
            {
                assert!(t.contains_key(*topic), "{id} does not show {topic}");
            }
            for topic in t.keys() {
                assert!(rec.messages.contains_key(topic), "{id}: {topic}");
            }
        }
    }
    assert!(scenario_paths >= 6, "{scenario_paths} scenario paths");
}

/// The paper world (no blocker, exact pose): no blocker or estimate message, a zero estimate
/// error.
#[test]
fn a_world_without_blockers_records_no_blocker_or_estimate_messages() {
    let world =
        World::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/paper.toml")).expect("paper");
    let (path, _) = record(&world, "paper.mcap", 0);
    let rec = read(&path);
    for t in topics::SCENARIO_TOPICS {
        assert!(!rec.messages.contains_key(t), "{t} recorded");
        assert!(!rec.schemas.contains_key(t), "{t} has a channel");
    }
    let tf: Vec<FrameTransform> = decode(&rec, topics::TF);
    assert!(tf.iter().all(|t| t.child_frame_id == "robot"));
    let tel = json(&rec, topics::TELEMETRY);
    assert!(!tel.is_empty() && tel.iter().all(|t| t["est_error_m"] == 0.0));
    let events: Vec<Log> = decode(&rec, topics::EVENTS);
    assert!(events.iter().all(|e| e.name != "safety"));
}

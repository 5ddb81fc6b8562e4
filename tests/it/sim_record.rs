//! MCAP recordings read back with the `mcap` crate: topics, schemas, counts, log times,
//! decoded values, byte-for-byte determinism and the temporary-file discipline.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use foxglove::messages::{FrameTransform, Log};
use foxglove::Decode;
use irsbot::internals::geometry::Vec2;
use irsbot::internals::record::{temp_path_for, topics, Recorder};
use irsbot::internals::sim::{run_episode, Episode, EpisodeOptions, SimError};
use irsbot::internals::world::World;

fn out(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("sim_record");
    std::fs::create_dir_all(&dir).expect("tmp dir");
    let p = dir.join(name);
    let _ = std::fs::remove_file(&p);
    p
}

/// The paper world with a 10-slot mission from (20, 14) to (30, 16), which passes between O1
/// and O2 (LOS changes on the way).
fn world_and_line() -> (World, Vec<Vec2>) {
    let w =
        World::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/paper.toml")).expect("paper");
    let mut file = w.file().clone();
    file.mission.timeslots = 10;
    file.robot.start_m = [20.0, 14.0];
    file.robot.goal_m = [30.0, 16.0];
    let text = toml::to_string(&file).expect("toml");
    let world = World::from_str_named(&text, Path::new("line.toml")).expect("world");
    let (a, b) = (Vec2::new(20.0, 14.0), Vec2::new(30.0, 16.0));
    let wps = (0..=10).map(|i| a + (b - a) * (i as f64 / 10.0)).collect();
    (world, wps)
}

fn record(path: &Path, seed: u64) -> Episode {
    let (world, wps) = world_and_line();
    let mut rec = Recorder::create(path).expect("recorder");
    let opts = EpisodeOptions {
        seed,
        ..Default::default()
    };
    let ep = run_episode(&world, &wps, &opts, &mut rec).expect("episode");
    assert!(temp_path_for(path).exists());
    let written = rec.finish().expect("finish");
    assert_eq!(written, path);
    assert!(!temp_path_for(path).exists(), "temporary file left behind");
    ep
}

#[test]
fn recording_reads_back() {
    let path = out("line.mcap");
    let ep = record(&path, 3);
    let bytes = std::fs::read(&path).expect("read");
    let mut count: BTreeMap<String, usize> = BTreeMap::new();
    let mut schema: BTreeMap<String, String> = BTreeMap::new();
    let mut last_time = 0u64;
    let mut last_telemetry: Option<serde_json::Value> = None;
    let mut last_tf: Option<FrameTransform> = None;
    let mut logs: Vec<Log> = Vec::new();
    for m in mcap::MessageStream::new(&bytes).expect("mcap") {
        let m = m.expect("message");
        assert!(
            m.log_time >= last_time,
            "log time went back on {}",
            m.channel.topic
        );
        last_time = m.log_time;
        let topic = m.channel.topic.clone();
        *count.entry(topic.clone()).or_default() += 1;
        if let Some(s) = &m.channel.schema {
            schema.insert(topic.clone(), s.name.clone());
        }
        match topic.as_str() {
            topics::TELEMETRY => {
                last_telemetry = Some(serde_json::from_slice(&m.data).expect("json"));
            }
            topics::TF => last_tf = Some(FrameTransform::decode(&m.data[..]).expect("tf")),
            topics::EVENTS => logs.push(Log::decode(&m.data[..]).expect("log")),
            _ => {}
        }
    }
    let expect_schema = [
        (topics::SCENE, "foxglove.SceneUpdate"),
        (topics::TF, "foxglove.FrameTransform"),
        (topics::ROBOT_POSE, "foxglove.PoseInFrame"),
        (topics::LINKS, "foxglove.SceneUpdate"),
        (topics::EVENTS, "foxglove.Log"),
        (topics::TELEMETRY, "irsbot.Telemetry"),
        (topics::SLOTS, "irsbot.Slot"),
    ];
    for (t, s) in expect_schema {
        assert_eq!(schema.get(t).map(String::as_str), Some(s), "topic {t}");
    }
    // 10 s at 200 Hz = 2000 steps; telemetry every 10 steps (20 Hz) including both ends.
    assert_eq!(ep.sim_steps, 2000);
    let n_tel = 2000 / 10 + 1;
    assert_eq!(count[topics::TELEMETRY], n_tel);
    assert_eq!(count[topics::TF], n_tel);
    assert_eq!(count[topics::ROBOT_POSE], n_tel);
    assert_eq!(count[topics::LINKS], n_tel);
    assert_eq!(count[topics::SLOTS], 11);
    assert_eq!(count[topics::SCENE], 1);
    // The last log time is the end of the episode, 10 s.
    assert_eq!(last_time, 10_000_000_000);
    // Decoded values agree with the episode.
    let tel = last_telemetry.expect("telemetry");
    assert_eq!(tel["energy_j"].as_f64(), Some(ep.energy_realised_j));
    assert_eq!(tel["t_s"].as_f64(), Some(10.0));
    let tf = last_tf.expect("tf");
    let tr = tf.translation.expect("translation");
    assert_eq!(tf.child_frame_id, "robot");
    assert_eq!(Some(tr.x), tel["x_m"].as_f64());
    assert!(logs.iter().any(|l| l.message.starts_with("QoS")));
    assert!(logs.iter().any(|l| l.message.starts_with("episode end")));
}

#[test]
fn same_seed_byte_identical_recordings() {
    let (a, b, c) = (out("det-a.mcap"), out("det-b.mcap"), out("det-c.mcap"));
    record(&a, 11);
    record(&b, 11);
    record(&c, 12);
    let (ba, bb, bc) = (
        std::fs::read(&a).expect("a"),
        std::fs::read(&b).expect("b"),
        std::fs::read(&c).expect("c"),
    );
    assert!(ba == bb, "same seed, different bytes");
    assert!(ba != bc, "the seed does not reach the recording");
}

#[test]
fn an_interrupted_episode_leaves_no_file() {
    let path = out("interrupted.mcap");
    let (world, wps) = world_and_line();
    let mut rec = Recorder::create(&path).expect("recorder");
    let cancel = irsbot::CancelToken::new();
    cancel.cancel();
    let opts = EpisodeOptions {
        cancel,
        ..Default::default()
    };
    let r = run_episode(&world, &wps, &opts, &mut rec);
    assert!(matches!(r, Err(SimError::Interrupted { .. })));
    drop(rec);
    assert!(!path.exists());
    assert!(!temp_path_for(&path).exists());
}

//! Random valid worlds never make `check`, `radiomap`, `plan` or `run` panic, fail, or emit a
//! NaN or an infinity in their JSON (a world the validator rejects is skipped: that is exit 2
//! with a message, tested in `bad_worlds.rs`).

use std::process::Command;

use proptest::prelude::*;

fn world_text(
    size: (f64, f64),
    start: (f64, f64),
    goal: (f64, f64),
    obstacles: &[(f64, f64, f64, f64, f64, f64)],
    k: i64,
    m: i64,
    rmin: f64,
) -> String {
    let (w, h) = size;
    let mut t = format!(
        r#"name = "random"
[room]
size_m = [{w}, {h}]
[robot]
start_m = [{}, {}]
goal_m = [{}, {}]
antenna_height_m = 0.5
radius_m = 0.25
mass_kg = 9.0
v_max_mps = 3.0
[robot.energy]
c1 = 4.39
c2 = 24.67
c3 = 14.77
[access_point]
position_m = [{}, {h}]
height_m = 5.0
antennas = 8
[irs]
position_m = [{}, 0.0]
height_m = 2.5
elements = {m}
[radio]
bandwidth_hz = 200e6
tx_power_dbm = 20.0
noise_power_dbm = -94.0
reference_loss_db = 68.0
exponent_los = 2.0
exponent_nlos = 4.5
irs_ap_exponent = 2.0
irs_ap_reference_loss_db = 12.0
[radio_map]
resolution_m = 0.5
realizations = 10
[mission]
timeslots = {k}
slot_s = 1.0
rate_min_gbps = {rmin}
[planner]
safety = 1.35
trust_region_m = 1.0
max_iterations = 20
tolerance = 0.01
graph_resolution_m = 1.0
[sim]
step_s = 0.01
telemetry_hz = 10
"#,
        start.0 * w,
        start.1 * h,
        goal.0 * w,
        goal.1 * h,
        w / 2.0,
        w / 3.0
    );
    for (x, y, a, b, yaw, oh) in obstacles {
        t.push_str(&format!(
            "[[obstacle]]\ncenter_m = [{}, {}]\nsemi_axes_m = [{a}, {b}]\nyaw_deg = {yaw}\nheight_m = {oh}\n",
            x * w,
            y * h
        ));
    }
    t
}

fn finite(v: &serde_json::Value) -> bool {
    match v {
        serde_json::Value::Number(n) => n.as_f64().is_some_and(f64::is_finite),
        serde_json::Value::Array(a) => a.iter().all(finite),
        serde_json::Value::Object(o) => o.values().all(finite),
        _ => true,
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 10, max_global_rejects: 200, ..ProptestConfig::default() })]

    #[test]
    fn random_worlds_run_end_to_end(
        size in (12.0..30.0f64, 10.0..20.0f64),
        start in (0.05..0.3f64, 0.2..0.8f64),
        goal in (0.7..0.95f64, 0.2..0.8f64),
        obstacles in prop::collection::vec((0.3..0.7f64, 0.1..0.9f64, 0.3..2.5f64, 0.3..2.5f64, -90.0..90.0f64, 0.5..4.0f64), 0..4),
        k in 8i64..20,
        m in prop_oneof![Just(0i64), Just(16), Just(64)],
        rmin in 0.0..2.5f64,
    ) {
        let dir = std::env::temp_dir().join(format!("irsbot-rand-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("world.toml");
        std::fs::write(&path, world_text(size, start, goal, &obstacles, k, m, rmin)).unwrap();
        let run = |args: &[&str]| {
            Command::new(env!("CARGO_BIN_EXE_irsbot")).args(args).arg(&path).arg("--json").output().unwrap()
        };
        let check = run(&["check"]);
        prop_assume!(check.status.code() != Some(2));
        let mcap = dir.join("ep.mcap");
        for args in [
            vec!["check"],
            vec!["radiomap"],
            vec!["plan"],
            vec!["run", "--out", mcap.to_str().unwrap()],
        ] {
            let o = run(&args);
            let err = String::from_utf8_lossy(&o.stderr);
            prop_assert!(o.status.success(), "{args:?}: exit {:?}: {err}", o.status.code());
            prop_assert!(!err.contains("panicked"));
            let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
            prop_assert!(finite(&v), "{args:?}: non-finite number in {v}");
            // serde_json turns NaN into null, so also require the numbers that must be there.
            let must: &[&str] = match args[0] {
                "radiomap" => &["elapsed_ms"],
                "plan" => &["energy_j", "avg_rate_bps_model", "avg_rate_bps_map", "elapsed_ms"],
                "run" if v["feasible"] == true => &[
                    "energy_planned_j", "energy_realised_j", "avg_rate_bps_model", "avg_rate_bps_map",
                    "avg_rate_bps_realised", "max_tracking_error_m", "sim_steps",
                ],
                "run" => &["energy_planned_j", "avg_rate_bps_model"],
                _ => &[],
            };
            for key in must {
                prop_assert!(v[*key].is_number(), "{args:?}: `{key}` is {} in {v}", v[*key]);
            }
            // With no obstacle there is no clearance to report (null by design).
            if args[0] == "run" && v["feasible"] == true && !obstacles.is_empty() {
                prop_assert!(v["min_clearance_m"].is_number(), "min_clearance_m in {v}");
            }
            if args[0] == "radiomap" {
                for key in ["a", "b", "c", "nu", "mu", "rms_db"] {
                    prop_assert!(v["fit"][key].is_number(), "fit.{key} is {}", v["fit"][key]);
                }
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

//! World files: the shipped worlds parse, and every kind of bad value is rejected with a
//! message naming the file, the field (with its line where it is written) and the problem.

use std::path::Path;
use std::process::Command;

use irsbot::internals::world::{World, WorldError};

const PAPER: &str = include_str!("../../worlds/paper.toml");

fn parse(text: &str) -> Result<World, WorldError> {
    World::from_str_named(text, Path::new("test.toml"))
}

/// Replaces the first occurrence of `from` (which must exist) in the paper world.
fn paper_with(from: &str, to: &str) -> String {
    assert!(PAPER.contains(from), "paper.toml has no {from:?}");
    PAPER.replacen(from, to, 1)
}

#[test]
fn paper_world_is_valid_and_in_si_units() {
    let w = World::from_file("worlds/paper.toml").expect("paper world");
    assert_eq!(w.name, "paper");
    assert_eq!(w.obstacles.len(), 6);
    assert_eq!(w.mission.timeslots, 30);
    assert!((w.mission.rate_min_bps - 1.5e9).abs() < 1e-3);
    assert!((w.radio.tx_power_w - 0.1).abs() < 1e-15); // 20 dBm
    assert!((w.radio.noise_power_w - 1e-11).abs() < 1e-24); // -80 dBm
    assert!((w.radio.rho - 10f64.powf(-6.8)).abs() < 1e-20);
    assert!((w.obstacles[2].yaw_rad - 30f64.to_radians()).abs() < 1e-15);
    assert!((w.d_max_m() - 3.0).abs() < 1e-15);
    assert_eq!(w.map_cells(), (500, 300));
}

#[test]
fn every_shipped_world_is_valid() {
    let mut n = 0;
    for dir in ["worlds", "worlds/regression"] {
        let Ok(entries) = std::fs::read_dir(dir) else {
            continue;
        };
        for e in entries {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml")
                && !p.to_string_lossy().ends_with(".expect.toml")
            {
                World::from_file(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                n += 1;
            }
        }
    }
    assert!(n >= 1);
}

/// (what to replace, replacement, field the message must name, words it must contain)
const BAD: &[(&str, &str, &str, &str)] = &[
    (
        "[radio_map]",
        "[sim]\nblend_s = 1e-300\n\n[radio_map]",
        "sim.blend_s",
        "shorter than the physics step",
    ),
    (
        "[radio]\n",
        "[radio]\ncoherence_s = 0.001\n",
        "radio.coherence_s",
        "shorter than the physics step",
    ),
    (
        "[radio]\n",
        "[radio]\ncoherence_s = -1.0\n",
        "radio.coherence_s",
        "greater than zero",
    ),
    (
        "[robot.energy]",
        "[robot.drive]\nregen_efficiency = 1.5\n\n[robot.energy]",
        "robot.drive.regen_efficiency",
        "not a fraction in [0, 1]",
    ),
    (
        "[robot.energy]",
        "[robot.drive]\nregen_efficiency = -0.1\n\n[robot.energy]",
        "robot.drive.regen_efficiency",
        "must not be negative",
    ),
    (
        "size_m = [50.0, 30.0]",
        "size_m = [50.0, 0.0]",
        "room.size_m",
        "greater than zero",
    ),
    (
        "size_m = [50.0, 30.0]",
        "size_m = [50.0, -3.0]",
        "room.size_m",
        "greater than zero",
    ),
    (
        "size_m = [50.0, 30.0]",
        "size_m = [50.0, nan]",
        "room.size_m",
        "finite",
    ),
    (
        "size_m = [50.0, 30.0]",
        "size_m = [inf, 30.0]",
        "room.size_m",
        "finite",
    ),
    (
        "start_m = [9.5, 15.5]",
        "start_m = [-1.0, 15.5]",
        "robot.start_m",
        "room",
    ),
    (
        "goal_m = [40.5, 14.5]",
        "goal_m = [40.5, 31.0]",
        "robot.goal_m",
        "room",
    ),
    (
        "start_m = [9.5, 15.5]",
        "start_m = [25.0, 19.0]",
        "robot.start_m",
        "inside obstacle[0]",
    ),
    // Outside the ellipse (f = 1.21) but inside the inflated margin (d_s = 1.35).
    (
        "start_m = [9.5, 15.5]",
        "start_m = [25.0, 16.8]",
        "robot.start_m",
        "inflated",
    ),
    (
        "goal_m = [40.5, 14.5]",
        "goal_m = [40.5, 14.5]\n# moved",
        "",
        "",
    ),
    (
        "radius_m = 0.25",
        "radius_m = 0.0",
        "robot.radius_m",
        "greater than zero",
    ),
    (
        "mass_kg = 9.0",
        "mass_kg = -9.0",
        "robot.mass_kg",
        "greater than zero",
    ),
    (
        "v_max_mps = 3.0",
        "v_max_mps = nan",
        "robot.v_max_mps",
        "finite",
    ),
    (
        "v_max_mps = 3.0",
        "v_max_mps = 1.0",
        "robot.goal_m",
        "deadline",
    ),
    (
        "c1 = 4.39",
        "c1 = -4.39",
        "robot.energy.c1",
        "greater than zero",
    ),
    ("c3 = 14.77", "c3 = inf", "robot.energy.c3", "finite"),
    (
        "position_m = [25.0, 30.0]",
        "position_m = [25.0, 31.0]",
        "access_point.position_m",
        "outside",
    ),
    (
        "position_m = [25.0, 0.0]",
        "position_m = [25.0, 10.5]",
        "irs.position_m",
        "inside obstacle",
    ),
    (
        "height_m = 5.0",
        "height_m = 0.0",
        "access_point.height_m",
        "greater than zero",
    ),
    // A robot–site distance below the 1 m reference distance of the path-loss model.
    (
        "antenna_height_m = 0.5",
        "antenna_height_m = 4.6",
        "access_point.height_m",
        "5 m is 0.4 m above the robot antenna (robot.antenna_height_m = 4.6); the path-loss \
         model needs ≥ 1 m, its reference distance",
    ),
    (
        "height_m = 2.5",
        "height_m = 0.9",
        "irs.height_m",
        "0.9 m is 0.4 m above the robot antenna",
    ),
    (
        "height_m = 2.5",
        "height_m = 0.1",
        "irs.height_m",
        "0.1 m is 0.4 m below the robot antenna",
    ),
    // Exactly 1 m apart (the IRS at 2.5 m over a 1.5 m antenna) is allowed.
    ("antenna_height_m = 0.5", "antenna_height_m = 1.5", "", ""),
    (
        "antennas = 16",
        "antennas = 0",
        "access_point.antennas",
        "integer from 1",
    ),
    (
        "elements = 64",
        "elements = -1",
        "irs.elements",
        "integer from 0",
    ),
    (
        "bandwidth_hz = 200e6",
        "bandwidth_hz = 0.0",
        "radio.bandwidth_hz",
        "greater than zero",
    ),
    (
        "noise_power_dbm = -80.0",
        "noise_power_dbm = nan",
        "radio.noise_power_dbm",
        "finite",
    ),
    (
        "exponent_nlos = 4.5",
        "exponent_nlos = -4.5",
        "radio.exponent_nlos",
        "greater than zero",
    ),
    (
        "resolution_m = 0.1",
        "resolution_m = 0.0",
        "radio_map.resolution_m",
        "greater than zero",
    ),
    (
        "resolution_m = 0.1",
        "resolution_m = 1e-5",
        "radio_map.resolution_m",
        "cells",
    ),
    (
        "realizations = 10000",
        "realizations = 0",
        "radio_map.realizations",
        "integer from 1",
    ),
    (
        "timeslots = 30",
        "timeslots = 0",
        "mission.timeslots",
        "integer from 1",
    ),
    (
        "slot_s = 1.0",
        "slot_s = 0.0",
        "mission.slot_s",
        "greater than zero",
    ),
    (
        "rate_min_gbps = 1.5",
        "rate_min_gbps = -1.0",
        "mission.rate_min_gbps",
        "negative",
    ),
    (
        "safety = 1.35",
        "safety = 0.5",
        "planner.safety",
        "at least 1",
    ),
    (
        "trust_region_m = 1.0",
        "trust_region_m = 0.0",
        "planner.trust_region_m",
        "greater than zero",
    ),
    (
        "tolerance = 0.01",
        "tolerance = nan",
        "planner.tolerance",
        "finite",
    ),
    (
        "max_iterations = 100",
        "max_iterations = 0",
        "planner.max_iterations",
        "integer from 1",
    ),
    (
        "graph_resolution_m = 0.5",
        "graph_resolution_m = 0.0001",
        "planner.graph_resolution_m",
        "graph positions",
    ),
    (
        "semi_axes_m = [3.0, 2.0]",
        "semi_axes_m = [3.0, 0.0]",
        "obstacle[0].semi_axes_m",
        "greater than zero",
    ),
    (
        "height_m = 2.0",
        "height_m = 6.0",
        "obstacle[0].height_m",
        "access point",
    ),
    (
        "center_m = [25.0, 10.5]",
        "center_m = [25.0, 16.0]",
        "obstacle[0].center_m",
        "overlaps obstacle[1]",
    ),
];

#[test]
fn bad_values_name_the_field_line_and_problem() {
    for &(from, to, field, words) in BAD {
        let text = paper_with(from, to);
        if field.is_empty() {
            parse(&text).expect("a harmless edit stays valid");
            continue;
        }
        let err = parse(&text)
            .err()
            .unwrap_or_else(|| panic!("{to:?} was accepted"));
        let msg = err.to_string();
        assert_eq!(err.field(), Some(field), "{to:?}: {msg}");
        assert!(
            msg.contains(words),
            "{to:?}: message lacks {words:?}: {msg}"
        );
        assert!(msg.starts_with("test.toml:"), "{msg}");
        // The field is written in the file, so its line must be given.
        let WorldError::Invalid { line, .. } = &err else {
            unreachable!()
        };
        let line = line.unwrap_or_else(|| panic!("no line for {field}: {msg}"));
        let key = field.rsplit('.').next().unwrap();
        let written = text.lines().nth(line - 1).unwrap();
        assert!(
            written.contains(key) || written.contains("[[obstacle]]"),
            "{field} located at line {line}: {written:?}"
        );
    }
}

#[test]
fn shape_errors_come_from_toml_with_line_and_column() {
    let cases = [
        (
            paper_with("mass_kg = 9.0", "mass_kg = 9.0\nwheels = 4"),
            "wheels",
        ),
        (
            paper_with("mass_kg = 9.0", "mass_kg = \"heavy\""),
            "mass_kg",
        ),
        (paper_with("[irs]", "[irs_typo]"), "irs"),
        (paper_with("antennas = 16", "antennas = 16.5"), "antennas"),
        (paper_with("name = \"paper\"", "name = "), "name"),
        (PAPER.replace("slot_s = 1.0\n", ""), "slot_s"),
    ];
    for (text, word) in cases {
        let err = parse(&text).expect_err("must be rejected");
        let msg = err.to_string();
        assert!(
            matches!(
                err,
                WorldError::Parse {
                    line: Some(_),
                    column: Some(_),
                    ..
                }
            ),
            "{msg}"
        );
        assert!(msg.contains(word), "message lacks {word:?}: {msg}");
    }
}

#[test]
fn empty_directory_and_binary_files_are_io_errors() {
    let dir = std::env::temp_dir().join(format!("irsbot-world-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let empty = dir.join("empty.toml");
    std::fs::write(&empty, "").unwrap();
    let binary = dir.join("binary.toml");
    std::fs::write(&binary, [0xff, 0xfe, 0x00, 0x81]).unwrap();
    for (p, words) in [
        (empty.as_path(), "empty"),
        (dir.as_path(), "directory"),
        (binary.as_path(), "UTF-8"),
        (Path::new("/nonexistent/world.toml"), "cannot read"),
    ] {
        let err = World::from_file(p).expect_err("must be rejected");
        let msg = err.to_string();
        assert!(
            msg.contains(words) && msg.contains(&*p.to_string_lossy()),
            "{msg}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn check_command_exits_2_with_the_message_on_stderr() {
    let exe = env!("CARGO_BIN_EXE_irsbot");
    let ok = Command::new(exe)
        .args(["check", "worlds/paper.toml"])
        .output()
        .unwrap();
    assert!(ok.status.success());
    assert!(String::from_utf8_lossy(&ok.stdout).contains("valid"));

    let dir = std::env::temp_dir().join(format!("irsbot-check-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, paper_with("mass_kg = 9.0", "mass_kg = nan")).unwrap();
    let out = Command::new(exe).arg("check").arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("robot.mass_kg") && err.contains("bad.toml:"),
        "{err}"
    );
    assert!(
        !err.contains("panicked") && !err.contains("backtrace"),
        "{err}"
    );
    assert!(out.stdout.is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}

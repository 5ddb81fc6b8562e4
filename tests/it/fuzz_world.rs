//! Fuzzing the world parser and validator with proptest: arbitrary text, and the paper world
//! with random values, deleted lines and duplicated lines, must never panic; whatever is
//! accepted must be a world whose numbers are all finite and in range.
//!
//! CI runs these with the default case count; `PROPTEST_CASES=100000 cargo test --test
//! fuzz_world` fuzzes longer.

use std::path::Path;

use irsbot::internals::plan::Problem;
use irsbot::internals::world::World;
use proptest::prelude::*;

const PAPER: &str = include_str!("../../worlds/paper.toml");

fn parse(text: &str) -> Option<World> {
    World::from_str_named(text, Path::new("fuzz.toml")).ok()
}

/// Invariants every accepted world satisfies.
fn sane(w: &World) {
    let finite = [
        w.room_m[0],
        w.room_m[1],
        w.robot.start_m.x,
        w.robot.goal_m.y,
        w.robot.v_max_mps,
        w.radio.tx_power_w,
        w.radio.noise_power_w,
        w.radio.rho,
        w.radio.rho_irs_ap,
        w.mission.slot_s,
        w.mission.rate_min_bps,
        w.planner.safety,
    ];
    assert!(finite.iter().all(|x| x.is_finite()), "{finite:?}");
    assert!(w.radio.noise_power_w > 0.0 && w.radio.tx_power_w > 0.0);
    assert!(w.mission.timeslots >= 1 && w.planner.safety >= 1.0);
    assert!(w.in_room(w.robot.start_m) && w.in_room(w.robot.goal_m));
    let problem = Problem::from_world(w);
    assert!(problem.is_free(w.robot.start_m) && problem.is_free(w.robot.goal_m));
    assert!((w.robot.goal_m - w.robot.start_m).norm() <= w.deadline_s() * w.robot.v_max_mps + 1e-9);
    // Every robot–site distance is at least the 1 m reference distance of the path loss.
    for z in [w.access_point.site.height_m, w.irs.site.height_m] {
        assert!(
            (z - w.robot.antenna_height_m).abs() >= irsbot::internals::world::MIN_SITE_HEIGHT_GAP_M
        );
    }
}

fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("0".to_string()),
        Just("-0.0".to_string()),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("9223372036854775807".to_string()),
        Just("\"text\"".to_string()),
        Just("[1.0, 2.0]".to_string()),
        Just("true".to_string()),
        any::<f64>().prop_map(|x| format!("{x:?}")),
        (-100.0..100.0f64).prop_map(|x| format!("{x}")),
        (-1000i64..1000).prop_map(|x| x.to_string()),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,400}") {
        if let Some(w) = parse(&text) { sane(&w); }
    }

    #[test]
    fn arbitrary_toml_shaped_text_never_panics(
        lines in prop::collection::vec("(\\[{1,2}[a-z_.]{0,12}\\]{0,2}|[a-z_]{1,12} = [-0-9.e\\[\\], \"a-z]{0,16})", 0..40)
    ) {
        let text = lines.join("\n");
        if let Some(w) = parse(&text) { sane(&w); }
    }

    #[test]
    fn paper_with_one_value_replaced(line in 0usize..200, value in number()) {
        let lines: Vec<&str> = PAPER.lines().collect();
        let i = line % lines.len();
        let text = match lines[i].split_once('=') {
            Some((k, _)) => {
                let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                v[i] = format!("{k}= {value}");
                v.join("\n")
            }
            None => PAPER.to_string(),
        };
        if let Some(w) = parse(&text) { sane(&w); }
    }

    #[test]
    fn paper_with_lines_deleted_or_duplicated(ops in prop::collection::vec((0usize..200, any::<bool>()), 1..6)) {
        let mut lines: Vec<String> = PAPER.lines().map(str::to_string).collect();
        for (at, dup) in ops {
            let i = at % lines.len();
            if dup { let l = lines[i].clone(); lines.insert(i, l); } else { lines.remove(i); }
        }
        if let Some(w) = parse(&lines.join("\n")) { sane(&w); }
    }

    #[test]
    fn random_valid_looking_worlds(
        obstacles in prop::collection::vec((0.0..50.0f64, 0.0..30.0f64, 0.1..8.0f64, 0.1..8.0f64, -180.0..180.0f64, 0.1..6.0f64), 0..12),
        start in (0.0..50.0f64, 0.0..30.0f64),
        goal in (0.0..50.0f64, 0.0..30.0f64),
        k in 1i64..60,
    ) {
        let mut text = PAPER.split("[[obstacle]]").next().unwrap().to_string();
        text = text
            .replace("start_m = [9.5, 15.5]", &format!("start_m = [{}, {}]", start.0, start.1))
            .replace("goal_m = [40.5, 14.5]", &format!("goal_m = [{}, {}]", goal.0, goal.1))
            .replace("timeslots = 30", &format!("timeslots = {k}"));
        for (x, y, a, b, yaw, h) in obstacles {
            text.push_str(&format!(
                "[[obstacle]]\ncenter_m = [{x}, {y}]\nsemi_axes_m = [{a}, {b}]\nyaw_deg = {yaw}\nheight_m = {h}\n\n"
            ));
        }
        if let Some(w) = parse(&text) { sane(&w); }
    }
}

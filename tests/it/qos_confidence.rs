//! QoS that holds (issue 5 §3), end to end through `irsbot sweep`: with `--qos-confidence 0.9`
//! the fraction of real closed-loop episodes meeting r_min is at least what a binomial bound
//! allows for a success probability of 0.9, while the paper's `--qos model` does worse; and the
//! exact mean-rate estimate the margins rest on obeys Jensen and its own error bar.

use std::path::{Path, PathBuf};
use std::process::Command;

use irsbot::internals::qos::success_fraction;
use irsbot::internals::radio::fading_pool;
use irsbot::internals::radio::RadioEnv;
use irsbot::internals::world::World;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("irsbot-qos-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const SEEDS: usize = 12;

/// Runs the paper world at M = 0, r_min = 1.4 Gbit/s over SEEDS seeds; returns
/// (episodes meeting r_min, planned energy of the plan).
fn sweep(out: &Path, qos: &[&str]) -> (usize, f64) {
    let o = Command::new(env!("CARGO_BIN_EXE_irsbot"))
        // The paper's rate model: the margin bisection of issue 5 wraps it.
        .args(["sweep", "worlds/paper.toml", "--irs-elements", "0"])
        .args(["--rate-model", "paper", "--starts", "paper"])
        .args([
            "--rmin-gbps",
            "1.4",
            "--seeds",
            &format!("0..{SEEDS}"),
            "--out",
        ])
        .arg(out)
        .args(qos)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out).unwrap();
    let rows: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), SEEDS);
    let met = rows
        .iter()
        .filter(|r| r["qos_met"].as_bool() == Some(true))
        .count();
    (met, rows[0]["energy_planned_j"].as_f64().unwrap())
}

/// P(Bin(n, p) ≤ k).
fn binom_cdf(n: usize, p: f64, k: usize) -> f64 {
    let mut c = 1.0f64;
    let mut s = 0.0;
    for i in 0..=k.min(n) {
        if i > 0 {
            c *= (n - i + 1) as f64 / i as f64;
        }
        s += c * p.powi(i as i32) * (1.0 - p).powi((n - i) as i32);
    }
    s
}

#[test]
fn confidence_mode_meets_r_min_in_real_episodes_and_model_mode_does_not() {
    let d = dir("conf");
    let (met_model, e_model) = sweep(&d.join("model.jsonl"), &["--qos-confidence", "off"]);
    let (met_conf, e_conf) = sweep(&d.join("conf.jsonl"), &["--qos-confidence", "0.9"]);
    // The largest success count k that a true success probability of 0.9 reaches with
    // probability ≥ 99%: P(X ≤ k − 1) ≤ 1% (k = 8 of 12).
    let k_min = (1..=SEEDS)
        .filter(|&k| binom_cdf(SEEDS, 0.9, k - 1) <= 0.01)
        .max()
        .unwrap();
    assert!(k_min >= 8, "bound {k_min}");
    assert!(
        met_conf >= k_min,
        "--qos-confidence 0.9: {met_conf}/{SEEDS} met, binomial bound {k_min}"
    );
    assert!(
        met_model < met_conf,
        "--qos model met {met_model}/{SEEDS}, confidence {met_conf}/{SEEDS}"
    );
    // The margin costs energy: the robust plan is longer.
    assert!(e_conf > e_model, "{e_conf} J vs {e_model} J");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn mean_rate_is_below_the_rate_of_the_mean_snr_within_its_error() {
    let w = World::from_file("worlds/paper-calibrated.toml").unwrap();
    let env = RadioEnv::new(&w);
    let pool = fading_pool(env.m, env.n, 4096, 7);
    for q in [
        irsbot::internals::geometry::Vec2::new(10.0, 15.0),
        irsbot::internals::geometry::Vec2::new(25.0, 5.0),
        irsbot::internals::geometry::Vec2::new(40.0, 25.0),
    ] {
        let (mean, se) = env.pool_mean_rate_bps(q, &pool);
        let map = env.mean_map_rate_bps(q);
        // Jensen: E[log(1+X)] ≤ log(1+E[X]).
        assert!(mean <= map + 4.0 * se, "{q:?}: {mean} > {map}");
        // The documented error: a few Mbit/s at most.
        assert!(se < 1e7, "{q:?}: standard error {se} bit/s");
        // A second, independent pool agrees within the error bars.
        let other = fading_pool(env.m, env.n, 4096, 8);
        let (m2, se2) = env.pool_mean_rate_bps(q, &other);
        assert!(
            (mean - m2).abs() < 5.0 * (se * se + se2 * se2).sqrt(),
            "{mean} vs {m2}"
        );
    }
    // Success fraction: a path far below r_min never succeeds, far above always does.
    let path: Vec<_> = (0..=w.mission.timeslots)
        .map(|_| irsbot::internals::geometry::Vec2::new(25.0, 25.0))
        .collect();
    let r = env.mean_map_rate_bps(path[0]);
    assert_eq!(success_fraction(&env, &path, 0.5 * r, &pool, 500, 1), 1.0);
    assert_eq!(success_fraction(&env, &path, 2.0 * r, &pool, 500, 1), 0.0);
}

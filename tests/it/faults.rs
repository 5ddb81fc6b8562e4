//! Faults survived: a full disk while recording, SIGINT and SIGTERM mid-run, and a plan the motor cannot
//! track. Each ends with a clear report and, where a file was being written, nothing under the
//! final name and no temporary file left behind.

use std::path::PathBuf;
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("irsbot-faults-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn left_in(d: &PathBuf) -> Vec<String> {
    std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

#[cfg(unix)]
#[test]
fn a_full_disk_while_recording_leaves_nothing_and_exits_3() {
    // RLIMIT_FSIZE makes every write past 100 KiB fail (EFBIG) as a full disk would; the
    // recording of the paper episode is ~2.5 MB. SIGXFSZ is ignored so the write fails
    // instead of killing the process.
    let d = scratch("full");
    let out = d.join("full.mcap");
    let o = Command::new("bash")
        .arg("-c")
        .arg(format!(
            "trap '' XFSZ; ulimit -f 100; exec '{}' run worlds/paper.toml --out '{}'",
            env!("CARGO_BIN_EXE_irsbot"),
            out.display()
        ))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("full.mcap") && err.contains("cannot write"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(left_in(&d).is_empty(), "left behind: {:?}", left_in(&d));
    std::fs::remove_dir_all(&d).unwrap();
}

#[cfg(unix)]
#[test]
fn sigint_and_sigterm_mid_run_leave_no_file_and_exit_130() {
    for signal in ["INT", "TERM"] {
        let d = scratch(&format!("sig{signal}"));
        let out = d.join("interrupted.mcap");
        // The paper world on a 4 cm radio map: its map and fit take seconds, so the signal
        // lands mid-run however fast the machine is.
        let world = scratch(&format!("sig{signal}-world")).join("slow.toml");
        let text = std::fs::read_to_string("worlds/paper.toml").unwrap();
        assert!(text.contains("resolution_m = 0.1\n"));
        std::fs::write(
            &world,
            text.replace("resolution_m = 0.1\n", "resolution_m = 0.04\n"),
        )
        .unwrap();
        let mut child = Command::new(env!("CARGO_BIN_EXE_irsbot"))
            .args(["run"])
            .arg(&world)
            .arg("--out")
            .arg(&out)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Signal only once the handler is installed: the kernel lists caught signals in
        // /proc/PID/status (SigCgt, a hex mask; bit n−1 is signal n).
        let bit = if signal == "INT" {
            1u64 << 1
        } else {
            1u64 << 14
        };
        let pid = child.id();
        let caught = || {
            std::fs::read_to_string(format!("/proc/{pid}/status"))
                .ok()
                .and_then(|st| {
                    st.lines()
                        .find_map(|l| l.strip_prefix("SigCgt:"))
                        .and_then(|m| u64::from_str_radix(m.trim(), 16).ok())
                })
                .is_some_and(|m| m & bit != 0)
        };
        let t0 = std::time::Instant::now();
        while !caught() {
            assert!(
                child.try_wait().unwrap().is_none(),
                "exited before its handler was set"
            );
            assert!(
                t0.elapsed().as_secs() < 60,
                "no SIG{signal} handler after 60 s"
            );
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        assert!(Command::new("kill")
            .args([&format!("-{signal}"), &pid.to_string()])
            .status()
            .unwrap()
            .success());
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(130), "SIG{signal}: {err}");
        assert!(err.contains("interrupted"), "SIG{signal}: {err}");
        assert!(
            left_in(&d).is_empty(),
            "SIG{signal} left: {:?}",
            left_in(&d)
        );
        std::fs::remove_dir_all(&d).unwrap();
        std::fs::remove_dir_all(world.parent().unwrap()).unwrap();
    }
}

#[test]
fn a_plan_the_motor_cannot_track_is_reported_not_crashed() {
    // An 8 V motor cannot reach the planned speeds: the episode runs to the end and reports
    // the tracking error, the missed QoS and whatever it ran into.
    let d = scratch("weak");
    let world = d.join("weak.toml");
    let text = std::fs::read_to_string("worlds/paper.toml")
        .unwrap()
        .replace(
            "[access_point]",
            "[robot.drive]\nvoltage_max_v = 8.0\n\n[access_point]",
        );
    std::fs::write(&world, text).unwrap();
    let out = d.join("weak.mcap");
    let o = Command::new(env!("CARGO_BIN_EXE_irsbot"))
        .args(["run", "--json", "--out"])
        .arg(&out)
        .arg(&world)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["feasible"], true);
    // The plan asks for up to 3 m/s; far behind means metres of error, not centimetres.
    assert!(v["max_tracking_error_m"].as_f64().unwrap() > 1.0, "{v}");
    assert_eq!(v["qos_met"], false);
    assert!(v["energy_realised_j"].as_f64().unwrap().is_finite());
    assert!(out.exists());
    std::fs::remove_dir_all(&d).unwrap();
}

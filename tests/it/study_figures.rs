//! `irsbot figures` end to end on a small configuration: every figure is written as a PNG
//! (valid signature, not blank) and an SVG (titled with the world), the numbers behind them
//! are in summary.json / sweep_summary.json, and a bad results file is an input error.

use std::path::PathBuf;
use std::process::Command;

fn exe() -> Command {
    Command::new(env!("CARGO_BIN_EXE_irsbot"))
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("irsbot-study-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn figures_from_a_small_sweep_are_written_and_non_empty() {
    let d = dir("small");
    let results = d.join("results.jsonl");
    let o = exe()
        .args(["sweep", "worlds/paper.toml", "--irs-elements", "0,16"])
        .args(["--rmin-gbps", "1.0,2.0", "--seeds", "0..2", "--out"])
        .arg(&results)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let figs = d.join("figs");
    let o = exe()
        .args(["figures", "worlds/paper.toml", "--irs-elements", "0,16"])
        .args(["--rmin-gbps", "1.0,2.0", "--from"])
        .arg(&results)
        .arg("--out-dir")
        .arg(&figs)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stems = [
        "init",
        "path1",
        "path2",
        "en_it",
        "radio_map",
        "energy_planned_realised",
        "rate_vs_rmin",
        "qos_frontier",
    ];
    for s in stems {
        let png = std::fs::read(figs.join(format!("{s}.png"))).unwrap();
        assert!(
            png.starts_with(b"\x89PNG\r\n\x1a\n"),
            "{s}.png is not a PNG"
        );
        // Decoded, the figure is drawn: at least 2% of its pixels are not white (a blank
        // canvas has none; the sparsest figure here, a line chart, has about 4%) and it uses
        // more than a handful of colours (curves, tints, anti-aliased text).
        let mut dec = png::Decoder::new(std::io::Cursor::new(&png))
            .read_info()
            .unwrap();
        let mut px = vec![0u8; dec.output_buffer_size()];
        let info = dec.next_frame(&mut px).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb, "{s}.png");
        let rgb: Vec<[u8; 3]> = px[..info.buffer_size()]
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        let drawn = rgb.iter().filter(|&&p| p != [255, 255, 255]).count();
        assert!(
            drawn * 50 >= rgb.len(),
            "{s}.png: only {drawn} of {} pixels are drawn",
            rgb.len()
        );
        let colours: std::collections::HashSet<[u8; 3]> = rgb.iter().copied().collect();
        assert!(colours.len() > 8, "{s}.png has {} colours", colours.len());
        let svg = std::fs::read_to_string(figs.join(format!("{s}.svg"))).unwrap();
        assert!(svg.contains("<svg"), "{s}.svg");
        assert!(svg.contains("paper"), "{s}.svg does not name the world");
        assert!(
            svg.matches("<text").count() >= 5,
            "{s}.svg has no axes text"
        );
    }
    // The literal world cannot reach 2 Gbit/s: the Path figure says so.
    let p2 = std::fs::read_to_string(figs.join("path2.svg")).unwrap();
    assert!(
        p2.contains("INFEASIBLE"),
        "path2.svg does not flag infeasibility"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(figs.join("summary.json")).unwrap()).unwrap();
    let cases = summary["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 4);
    for c in cases {
        let feasible = c["feasible"].as_bool().unwrap();
        assert_eq!(feasible, c["rate_min_gbps"].as_f64().unwrap() < 1.5, "{c}");
        // Jensen: the mean rate never exceeds the rate of the mean SNR.
        assert!(c["rate_mean_gbps"].as_f64().unwrap() <= c["rate_map_gbps"].as_f64().unwrap());
        let e: Vec<f64> = c["energy_iterates_j"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!(e.windows(2).all(|w| w[1] <= w[0] * (1.0 + 1e-9)), "{e:?}");
    }
    let sweep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(figs.join("sweep_summary.json")).unwrap())
            .unwrap();
    assert_eq!(sweep["cells"].as_array().unwrap().len(), 4);
    for f in sweep["frontier"].as_array().unwrap() {
        assert_eq!(f["feasible_max_gbps"].as_f64(), Some(1.0), "{f}");
    }
    // No temporary files are left behind.
    for e in std::fs::read_dir(&figs).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!n.starts_with('.'), "left {n}");
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_bad_results_file_is_an_input_error() {
    let d = dir("bad");
    let bad = d.join("bad.jsonl");
    std::fs::write(&bad, "{\"irs_elements\": 0}\n").unwrap();
    let o = exe()
        .args([
            "figures",
            "worlds/paper.toml",
            "--irs-elements",
            "0",
            "--from",
        ])
        .arg(&bad)
        .arg("--out-dir")
        .arg(d.join("figs"))
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("bad.jsonl:1"));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_bad_confidence_is_an_input_error_that_creates_nothing() {
    let d = dir("badconf");
    let out = d.join("figs");
    let o = exe()
        .args([
            "figures",
            "worlds/paper.toml",
            "--qos-confidence",
            "1.5",
            "--out-dir",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--qos-confidence"));
    assert!(
        !out.exists(),
        "the output folder was created for a rejected flag"
    );
}

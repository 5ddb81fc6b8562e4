//! Every file in `tests/bad_worlds/` is a world with one thing wrong. `irsbot check` must reject
//! each with exit code 2 and one line on stderr that names the file, the field (with line and
//! column where the file has them) and the problem, without a panic or a backtrace.
//!
//! The messages are the table of `docs/errors.md`; this test fails when the table drifts from
//! what the binary says. Regenerate it with `IRSBOT_BLESS=1 cargo test --test it bad_worlds`.

use std::path::{Path, PathBuf};
use std::process::Command;

fn check(path: &Path) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_irsbot"))
        .arg("check")
        .arg(path)
        .env("RUST_BACKTRACE", "1")
        .output()
        .expect("run irsbot");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Command lines with one bad value each (the world is valid).
const BAD_FLAGS: &[&[&str]] = &[
    &["probe", "worlds/paper.toml", "--at", "1,2,3"],
    &["probe", "worlds/paper.toml", "--at", "x,2"],
    &["probe", "worlds/paper.toml", "--at", "60,2"],
    &["probe", "worlds/paper.toml", "--at", "nan,2"],
    &["radiomap", "worlds/paper.toml", "--irs-elements", "-1"],
    &["radiomap", "worlds/paper.toml", "--monte-carlo", "0"],
    &[
        "radiomap",
        "worlds/paper.toml",
        "--png",
        "/nonexistent/dir/map.png",
    ],
    &["plan", "worlds/paper.toml", "--rmin-gbps", "nan"],
    &["plan", "worlds/paper.toml", "--rmin-gbps", "-1"],
    &["plan", "worlds/paper.toml", "--obstacles", "corners"],
    &["plan", "worlds/paper.toml", "--qos-confidence", "0.998"],
    &["plan", "worlds/paper.toml", "--qos-confidence", "often"],
    &[
        "plan",
        "worlds/paper.toml",
        "--paper",
        "--rate-model",
        "los-aware",
    ],
    &[
        "plan",
        "worlds/paper.toml",
        "--qos-confidence",
        "0.9",
        "--qos-trials",
        "0",
    ],
    &["run", "worlds/paper.toml", "--irs-elements", "-1"],
    &["run", "worlds/paper.toml", "--seed", "-3"],
    &[
        "run",
        "worlds/paper.toml",
        "--qos-confidence",
        "0.95",
        "--qos-trials",
        "58",
    ],
    &[
        "run",
        "worlds/paper.toml",
        "--out",
        "/nonexistent/dir/x.mcap",
    ],
    &["sweep", "worlds/paper.toml", "--seeds", "5..2"],
    &["sweep", "worlds/paper.toml", "--shard", "2/2"],
    &[
        "sweep",
        "worlds/paper.toml",
        "--rate-model",
        "paper",
        "--qos-confidence",
        "0.9999",
    ],
    &[
        "sweep",
        "worlds/paper.toml",
        "--out",
        "/nonexistent/dir/r.jsonl",
    ],
    &["merge", "/nonexistent/r.jsonl"],
];

fn bad_worlds() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir("tests/bad_worlds")
        .expect("tests/bad_worlds")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn every_bad_world_is_rejected_clearly_and_the_table_is_current() {
    let mut rows = Vec::new();
    for path in bad_worlds() {
        let (code, stdout, stderr) = check(&path);
        let shown = path.display().to_string();
        assert_eq!(code, Some(2), "{shown}: exit {code:?}\n{stderr}");
        assert!(stdout.is_empty(), "{shown}: printed to stdout: {stdout}");
        let msg = stderr.trim_end();
        assert_eq!(
            msg.lines().count(),
            1,
            "{shown}: more than one line:\n{msg}"
        );
        assert!(msg.starts_with("error: "), "{shown}: {msg}");
        assert!(
            msg.contains(&shown),
            "{shown}: message does not name the file: {msg}"
        );
        for bad in ["panicked", "backtrace", "RUST_BACKTRACE"] {
            assert!(!msg.contains(bad), "{shown}: {msg}");
        }
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        rows.push(format!(
            "| `{name}` | {} | `{}` |",
            code.unwrap(),
            msg.trim_start_matches("error: ").replace('|', "\\|")
        ));
    }
    assert!(rows.len() >= 100, "only {} bad worlds", rows.len());
    let mut flag_rows = Vec::new();
    for args in BAD_FLAGS {
        let out = Command::new(env!("CARGO_BIN_EXE_irsbot"))
            .args(*args)
            .env("RUST_BACKTRACE", "1")
            .output()
            .expect("run irsbot");
        let shown = args.join(" ");
        let stderr = String::from_utf8_lossy(&out.stderr);
        let code = out.status.code();
        assert!(
            matches!(code, Some(2) | Some(3)),
            "{shown}: exit {code:?}\n{stderr}"
        );
        assert!(out.stdout.is_empty(), "{shown}: printed to stdout");
        let first = stderr.lines().next().unwrap_or_default();
        assert!(first.starts_with("error"), "{shown}: {stderr}");
        assert!(!stderr.contains("panicked"), "{shown}: {stderr}");
        let flag = args.iter().rev().find(|a| a.starts_with("--")).copied();
        if let Some(flag) = flag.filter(|_| code == Some(2)) {
            assert!(
                stderr.contains(flag),
                "{shown}: message does not name {flag}: {stderr}"
            );
        }
        flag_rows.push(format!(
            "| `irsbot {shown}` | {} | `{}` |",
            code.unwrap(),
            first.trim_start_matches("error: ").replace('|', "\\|")
        ));
    }
    let table = format!(
        "# Error messages\n\n\
         Generated by `tests/it/bad_worlds.rs` from the files in `tests/bad_worlds/` (one thing wrong \
         in each) and checked on every test run, so it cannot drift from what `irsbot check` \
         says. Regenerate with `IRSBOT_BLESS=1 cargo test --test it bad_worlds`.\n\n\
         Exit codes: 0 success, 1 internal error, 2 bad input (world file or flag), 3 an output \
         could not be written, 130 interrupted.\n\n\
         | world file | exit | message on stderr |\n|---|---|---|\n{}\n\n\
         ## Command-line values\n\n\
         | command | exit | first line on stderr |\n|---|---|---|\n{}\n",
        rows.join("\n"),
        flag_rows.join("\n")
    );
    let doc = Path::new("docs/errors.md");
    if std::env::var_os("IRSBOT_BLESS").is_some() {
        std::fs::write(doc, &table).unwrap();
    } else {
        let current = std::fs::read_to_string(doc).unwrap_or_default();
        assert!(
            current == table,
            "docs/errors.md is out of date: run IRSBOT_BLESS=1 cargo test --test it bad_worlds"
        );
    }
}

#[test]
fn a_huge_file_is_refused_before_it_is_parsed() {
    let dir = std::env::temp_dir().join(format!("irsbot-huge-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("huge.toml");
    let mut text = std::fs::read_to_string("worlds/paper.toml").unwrap();
    while text.len() <= 1 << 20 {
        text.push_str("# padding to make the file larger than any world file\n");
    }
    std::fs::write(&p, text).unwrap();
    let (code, _, stderr) = check(&p);
    assert_eq!(code, Some(2));
    assert!(
        stderr.contains("bytes") && stderr.contains("huge.toml"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

//! Unit tests of the grid, the shards, the writer, resuming and merging.

use std::io::Write;
use std::path::PathBuf;

use super::*;
use crate::experiments::ExperimentError;

fn grid() -> Grid {
    Grid {
        world: "w".into(),
        irs_elements: vec![0, 16, 64],
        rate_min_gbps: vec![1.0, 1.5],
        seeds: (0..5).collect(),
        options: String::new(),
    }
}

#[test]
fn shards_partition_the_grid() {
    let g = grid();
    for n in 1..8 {
        let mut seen = vec![0; g.len()];
        for i in 0..n {
            for c in Shard::new(i, n).unwrap().select(&g) {
                seen[c.index] += 1;
            }
        }
        assert!(seen.iter().all(|&k| k == 1), "n = {n}: {seen:?}");
    }
}

#[test]
fn shard_parsing_and_environment() {
    assert_eq!(Shard::parse("2/4").unwrap(), Shard { index: 2, count: 4 });
    assert!(Shard::parse("4/4").is_err());
    assert!(Shard::parse("1/0").is_err());
    assert!(Shard::parse("x").is_err());
    let env = |pairs: &'static [(&'static str, &'static str)]| {
        move |k: &str| {
            pairs
                .iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    };
    assert_eq!(Shard::from_env(env(&[])).unwrap(), None);
    assert_eq!(
        Shard::from_env(env(&[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "4")
        ]))
        .unwrap(),
        Some(Shard { index: 3, count: 4 })
    );
    assert_eq!(
        Shard::from_env(env(&[
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "1")
        ]))
        .unwrap(),
        Some(Shard { index: 3, count: 4 })
    );
    assert!(Shard::from_env(env(&[("SLURM_ARRAY_TASK_ID", "3")])).is_err());
    assert_eq!(
        Shard::from_env(env(&[
            ("JOB_COMPLETION_INDEX", "0"),
            ("IRSBOT_SHARD_COUNT", "2")
        ]))
        .unwrap(),
        Some(Shard { index: 0, count: 2 })
    );
}

#[test]
fn seeds_parse() {
    assert_eq!(parse_seeds("0..3").unwrap(), vec![0, 1, 2]);
    assert_eq!(parse_seeds("2..=3").unwrap(), vec![2, 3]);
    assert_eq!(parse_seeds("5,1").unwrap(), vec![5, 1]);
    assert!(parse_seeds("3..3").is_err());
    assert!(parse_seeds("-1").is_err());
}

fn job(c: &Combination) -> Result<serde_json::Value, ExperimentError> {
    Ok(serde_json::json!({ "value": c.index * 10 }))
}

#[test]
fn run_resume_and_merge() {
    let dir = std::env::temp_dir().join(format!("irsbot-sweep-unit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let g = grid();
    let shards: Vec<PathBuf> = (0..3).map(|i| dir.join(format!("s{i}.jsonl"))).collect();
    for (i, p) in shards.iter().enumerate() {
        let _ = std::fs::remove_file(p);
        let todo = Shard::new(i, 3).unwrap().select(&g);
        // First run: only the first 2 lines of each shard, then a torn line.
        let n = run(&g, &todo[..2], p, job, &|_| {}, &|| false).unwrap();
        assert_eq!(n, 2);
        let mut f = std::fs::OpenOptions::new().append(true).open(p).unwrap();
        f.write_all(b"{\"key\":\"M=").unwrap();
        drop(f);
        // Resume: the torn line is dropped, the two complete ones are kept.
        let (keys, dropped) = resume(p, &g.id()).unwrap();
        assert_eq!((keys.len(), dropped), (2, 1));
        let rest: Vec<_> = todo
            .into_iter()
            .filter(|c| !keys.contains(&c.key()))
            .collect();
        run(&g, &rest, p, job, &|_| {}, &|| false).unwrap();
    }
    // Missing shard → error; all shards → every combination exactly once.
    assert!(merge(&shards[..2]).is_err());
    let m = merge(&shards).unwrap();
    assert_eq!(m.lines.len(), g.len());
    for (i, l) in m.lines.iter().enumerate() {
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        assert_eq!(v["index"], i);
        assert_eq!(v["value"], i * 10);
    }
    // Duplicates are caught.
    assert!(merge(&[shards[0].clone(), shards[0].clone()]).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

//! Sweeps: every combination of IRS size M, r_min and seed run as an independent job, in
//! parallel, resumable, and shardable across machines.
//!
//! A sweep is a [`Grid`]; its combinations are enumerated in a fixed order (M, then r_min, then
//! seed) and numbered. Shard I of N takes the combinations whose number is ≡ I (mod N), so the
//! shards are disjoint, their union is the grid, and each is balanced across M.
//!
//! Results are JSON lines (one object per combination, written whole with a trailing newline
//! and flushed). A rerun with the same output file keeps every complete line and skips its
//! combination; a line cut short by a crash does not parse and is dropped and redone.
//! Lines are written in combination order whatever the thread count.

use std::collections::{BTreeMap, HashSet};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::ExperimentError;
use crate::cancel::CancelToken;
use crate::pipeline::{self, EpisodeSummary, PlanStage, RadioStage};
use crate::plan::PlanOptions;
use crate::qos::QosOptions;
use crate::sim::TrackerGains;
use crate::world::{Overrides, World};

/// A sweep value (a grid list, seeds, a shard or its environment) that does not parse: what
/// is wrong, for a person. The command line names the flag.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ValueError(pub String);

impl From<String> for ValueError {
    fn from(s: String) -> Self {
        ValueError(s)
    }
}

impl From<&str> for ValueError {
    fn from(s: &str) -> Self {
        ValueError(s.to_string())
    }
}

/// The parameters of one job.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Combination {
    /// Position in the grid's enumeration.
    pub index: usize,
    /// M.
    pub irs_elements: usize,
    /// r_min (Gbit/s), as given on the command line.
    pub rate_min_gbps: f64,
    /// Fading seed.
    pub seed: u64,
}

impl Combination {
    /// A key that identifies the combination within its grid.
    pub fn key(&self) -> String {
        format!(
            "M={},r={},s={}",
            self.irs_elements, self.rate_min_gbps, self.seed
        )
    }
}

/// The values swept.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// World name.
    pub world: String,
    /// M values.
    pub irs_elements: Vec<usize>,
    /// r_min values (Gbit/s).
    pub rate_min_gbps: Vec<f64>,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// Everything else that changes a result (planner and QoS options), e.g.
    /// `obstacles=segments,qos=model`: a results file belongs to one set of options.
    #[serde(default)]
    pub options: String,
}

impl Grid {
    /// All combinations, numbered in enumeration order (M, then r_min, then seed).
    pub fn combinations(&self) -> Vec<Combination> {
        let mut v = Vec::with_capacity(self.len());
        for &m in &self.irs_elements {
            for &r in &self.rate_min_gbps {
                for &s in &self.seeds {
                    v.push(Combination {
                        index: v.len(),
                        irs_elements: m,
                        rate_min_gbps: r,
                        seed: s,
                    });
                }
            }
        }
        v
    }

    /// Number of combinations.
    pub fn len(&self) -> usize {
        self.irs_elements.len() * self.rate_min_gbps.len() * self.seeds.len()
    }

    /// True when the grid has no combination.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// A compact identity of the grid, stored in every result line so that `merge` can tell
    /// which combinations must be present.
    pub fn id(&self) -> String {
        serde_json::to_string(self).expect("a grid serialises")
    }
}

/// Shard I of N (0 ≤ I < N).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// I.
    pub index: usize,
    /// N.
    pub count: usize,
}

impl Shard {
    /// The whole grid.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N`.
    pub fn parse(s: &str) -> Result<Shard, ValueError> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("expected I/N (e.g. 0/4), got {s:?}"))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| format!("{i:?} is not a shard index"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("{n:?} is not a shard count"))?;
        Shard::new(index, count)
    }

    /// Checks 0 ≤ index < count.
    pub fn new(index: usize, count: usize) -> Result<Shard, ValueError> {
        if count == 0 {
            return Err("the shard count must be at least 1".into());
        }
        if index >= count {
            return Err(format!("shard index {index} is not below the count {count}").into());
        }
        Ok(Shard { index, count })
    }

    /// The shard given by a cluster's environment, if any: Slurm job arrays
    /// (`SLURM_ARRAY_TASK_ID` with `SLURM_ARRAY_TASK_COUNT`) or Kubernetes Indexed Jobs
    /// (`JOB_COMPLETION_INDEX` with `IRSBOT_SHARD_COUNT`, since Kubernetes does not export the
    /// completion count). `get` reads a variable.
    pub fn from_env(get: impl Fn(&str) -> Option<String>) -> Result<Option<Shard>, ValueError> {
        let num = |name: &str| -> Result<Option<usize>, String> {
            match get(name) {
                None => Ok(None),
                Some(v) => v
                    .trim()
                    .parse()
                    .map(Some)
                    .map_err(|_| format!("environment variable {name}={v:?} is not a number")),
            }
        };
        if let Some(i) = num("SLURM_ARRAY_TASK_ID")? {
            let n = num("SLURM_ARRAY_TASK_COUNT")?.ok_or(
                "SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not (use --array=0-(N-1))",
            )?;
            // Slurm arrays may start at 1 (--array=1-N); SLURM_ARRAY_TASK_MIN tells.
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            return Shard::new(i.checked_sub(min).ok_or("SLURM_ARRAY_TASK_ID < MIN")?, n).map(Some);
        }
        if let Some(i) = num("JOB_COMPLETION_INDEX")? {
            let n = num("IRSBOT_SHARD_COUNT")?.ok_or(
                "JOB_COMPLETION_INDEX is set but IRSBOT_SHARD_COUNT is not (set it to the Job's completions)",
            )?;
            return Shard::new(i, n).map(Some);
        }
        Ok(None)
    }

    /// The combinations of `grid` in this shard.
    pub fn select(&self, grid: &Grid) -> Vec<Combination> {
        grid.combinations()
            .into_iter()
            .filter(|c| c.index % self.count == self.index)
            .collect()
    }
}

/// Parses a comma-separated list (`0,16,32`) with `parse` for each item.
pub fn parse_list<T>(
    s: &str,
    parse: impl Fn(&str) -> Result<T, String>,
) -> Result<Vec<T>, ValueError> {
    let v: Vec<T> = s
        .split(',')
        .map(|p| parse(p.trim()))
        .collect::<Result<_, _>>()?;
    if v.is_empty() {
        return Err("the list is empty".into());
    }
    Ok(v)
}

/// Parses seeds: `A..B` (B excluded), `A..=B`, or a comma-separated list.
pub fn parse_seeds(s: &str) -> Result<Vec<u64>, ValueError> {
    let num = |p: &str| -> Result<u64, String> {
        p.trim()
            .parse()
            .map_err(|_| format!("{p:?} is not a seed (a non-negative integer)"))
    };
    let v: Vec<u64> = if let Some((a, b)) = s.split_once("..=") {
        (num(a)?..=num(b)?).collect()
    } else if let Some((a, b)) = s.split_once("..") {
        (num(a)?..num(b)?).collect()
    } else {
        parse_list(s, num)?
    };
    if v.is_empty() {
        return Err(format!("{s:?} gives no seeds").into());
    }
    if v.len() > 1_000_000 {
        return Err(format!("{s:?} gives {} seeds; at most 1e6", v.len()).into());
    }
    Ok(v)
}

/// Reads the complete result lines already in `path` (a missing file has none). Lines that do
/// not parse as JSON objects with a `key` (a crash cut them short) are dropped; the file is
/// rewritten without them (atomically) so that new lines append cleanly. A complete line of
/// another sweep (its `grid` differs from `grid_id`: other values or options) is an error, so
/// that results of different sweeps never mix in one file.
pub fn resume(path: &Path, grid_id: &str) -> std::io::Result<(HashSet<String>, usize)> {
    let text = match std::fs::read(path) {
        Ok(b) => String::from_utf8_lossy(&b).into_owned(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((HashSet::new(), 0)),
        Err(e) => return Err(e),
    };
    let mut keep = String::new();
    let mut keys = HashSet::new();
    let mut dropped = 0;
    for line in text.split_inclusive('\n') {
        let complete = line.ends_with('\n');
        let value = serde_json::from_str::<serde_json::Value>(line.trim_end()).ok();
        if let Some(g) = value
            .as_ref()
            .and_then(|v| v.get("grid"))
            .and_then(|g| g.as_str())
        {
            if complete && g != grid_id {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    format!(
                        "it holds results of another sweep (grid {g}); this sweep is {grid_id}: \
                         use another --out"
                    ),
                ));
            }
        }
        let parsed = value
            .as_ref()
            .and_then(|v| v.get("key").and_then(|k| k.as_str()).map(str::to_string));
        match parsed {
            // A duplicate of a line already kept is dropped too.
            Some(k) if complete && !keys.contains(&k) => {
                keys.insert(k);
                keep.push_str(line);
            }
            _ => {
                if !line.trim().is_empty() {
                    dropped += 1;
                }
            }
        }
    }
    if keep.len() != text.len() {
        crate::fsutil::write_atomic(path, keep.as_bytes())?;
    }
    Ok((keys, dropped))
}

/// One line of a results file: the job's result with the combination's `key`, `index` and
/// the sweep's `grid` identity.
#[derive(Serialize)]
struct Line<'a, T> {
    #[serde(flatten)]
    result: &'a T,
    key: String,
    index: usize,
    grid: &'a str,
}

/// Runs `job` for every combination in `todo` on the current rayon pool and appends one JSON
/// line per combination to `out`, in combination order. `job` returns the result (a struct or
/// a JSON object); the `key`, `index` and `grid` fields are added here. `done` is called after
/// each line with the number written so far. Stops early (after the jobs in flight) when
/// `stop` returns true. Returns the number of lines written.
pub fn run<T, E, F>(
    grid: &Grid,
    todo: &[Combination],
    out: &Path,
    job: F,
    done: &(dyn Fn(usize) + Sync),
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<usize, E>
where
    T: Serialize,
    E: From<ExperimentError> + Send,
    F: Fn(&Combination) -> Result<T, E> + Sync,
{
    let output = |reason: String| {
        E::from(ExperimentError::Output {
            path: out.to_path_buf(),
            reason,
        })
    };
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(out)
        .map_err(|e| output(format!("cannot open for appending: {e}")))?;
    struct Writer {
        file: std::fs::File,
        next: usize,
        pending: BTreeMap<usize, Vec<u8>>,
        written: usize,
    }
    let writer = Mutex::new(Writer {
        file,
        next: 0,
        pending: BTreeMap::new(),
        written: 0,
    });
    let grid_id = grid.id();
    let write_ready = |w: &mut Writer| -> std::io::Result<()> {
        while let Some(bytes) = w.pending.remove(&w.next) {
            if !bytes.is_empty() {
                w.file.write_all(&bytes)?;
                w.file.flush()?;
                w.written += 1;
                done(w.written);
            }
            w.next += 1;
        }
        Ok(())
    };
    todo.par_iter()
        .enumerate()
        .try_for_each(|(pos, c)| -> Result<(), E> {
            let bytes = if stop() {
                Vec::new()
            } else {
                let result = job(c)?;
                let line = Line {
                    result: &result,
                    key: c.key(),
                    index: c.index,
                    grid: &grid_id,
                };
                let mut bytes = serde_json::to_vec(&line)
                    .map_err(|e| output(format!("a result does not serialise: {e}")))?;
                bytes.push(b'\n');
                bytes
            };
            let mut w = writer.lock().expect("writer lock");
            w.pending.insert(pos, bytes);
            write_ready(&mut w).map_err(|e| output(format!("write failed: {e}")))
        })?;
    let w = writer.into_inner().expect("writer lock");
    Ok(w.written)
}

/// The outcome of checking merged result lines.
#[derive(Debug, Clone, PartialEq)]
pub struct MergeReport {
    /// The grid all lines belong to.
    pub grid: Grid,
    /// The lines, one per combination, in combination order.
    pub lines: Vec<String>,
}

/// Concatenates the result lines of several files (shards), checking that they all belong to
/// one grid and that every combination is there exactly once.
pub fn merge(files: &[PathBuf]) -> Result<MergeReport, ExperimentError> {
    let fail = |m: String| ExperimentError::Merge(m);
    if files.is_empty() {
        return Err(fail("no result files given".into()));
    }
    let mut grid: Option<(Grid, String)> = None;
    let mut by_index: BTreeMap<usize, (String, String)> = BTreeMap::new();
    for f in files {
        let text = std::fs::read_to_string(f).map_err(|e| ExperimentError::Input {
            path: f.clone(),
            problem: format!("cannot read: {e}"),
        })?;
        for (n, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let at = || format!("{}:{}", f.display(), n + 1);
            let v: serde_json::Value = serde_json::from_str(line).map_err(|e| {
                fail(format!(
                    "{}: not a complete JSON line ({e}); rerun the sweep to redo it",
                    at()
                ))
            })?;
            let gid = v
                .get("grid")
                .and_then(|g| g.as_str())
                .ok_or_else(|| fail(format!("{}: no `grid` field", at())))?;
            let index = v
                .get("index")
                .and_then(|i| i.as_u64())
                .ok_or_else(|| fail(format!("{}: no `index` field", at())))?
                as usize;
            let key = v
                .get("key")
                .and_then(|k| k.as_str())
                .unwrap_or_default()
                .to_string();
            match &grid {
                None => {
                    let g: Grid = serde_json::from_str(gid)
                        .map_err(|e| fail(format!("{}: bad `grid` field: {e}", at())))?;
                    grid = Some((g, gid.to_string()));
                }
                Some((_, id)) if id != gid => {
                    return Err(fail(format!(
                        "{}: belongs to another sweep (its grid differs from the first file's)",
                        at()
                    )))
                }
                _ => {}
            }
            if let Some((prev, _)) = by_index.get(&index) {
                return Err(fail(format!(
                    "{}: combination {key} appears twice (first in {prev})",
                    at()
                )));
            }
            by_index.insert(index, (at(), line.to_string()));
        }
    }
    let (grid, _) = grid.ok_or_else(|| fail("the result files hold no lines".into()))?;
    let all = grid.combinations();
    let missing: Vec<String> = all
        .iter()
        .filter(|c| !by_index.contains_key(&c.index))
        .map(|c| c.key())
        .collect();
    if !missing.is_empty() {
        let shown: Vec<_> = missing.iter().take(5).cloned().collect();
        return Err(fail(format!(
            "{} of {} combinations are missing (e.g. {}); run the missing shards",
            missing.len(),
            all.len(),
            shown.join("; ")
        )));
    }
    if let Some((&i, (at, _))) = by_index.iter().find(|(&i, _)| i >= all.len()) {
        return Err(fail(format!(
            "{at}: index {i} is outside the grid of {} combinations",
            all.len()
        )));
    }
    Ok(MergeReport {
        grid,
        lines: by_index.into_values().map(|(_, l)| l).collect(),
    })
}

/// What every episode of a sweep shares beyond its combination.
#[derive(Debug, Clone, Default)]
pub struct SweepOptions {
    /// Planner options.
    pub plan: PlanOptions,
    /// QoS options.
    pub qos: QosOptions,
    /// Also write each episode's recording to `recordings/` (the default name of
    /// [`pipeline::default_recording_path`]).
    pub record: bool,
    /// Receding-horizon replanning in every episode.
    pub replan: pipeline::ReplanPolicy,
}

impl SweepOptions {
    /// The options as they enter [`Grid::options`]: a results file belongs to one set.
    pub fn id(&self) -> String {
        let name = |v: serde_json::Result<serde_json::Value>| {
            v.ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default()
        };
        format!(
            "obstacles={},qos={},qos_confidence={},rate_model={},starts={},energy_model={},replan={}",
            name(serde_json::to_value(self.plan.obstacles)),
            name(serde_json::to_value(self.qos.mode)),
            self.qos
                .confidence
                .map_or("none".to_string(), |p| p.to_string()),
            self.plan.rate_model.name(),
            name(serde_json::to_value(self.plan.starts)),
            self.plan.energy_model.name(),
            self.replan.mode.name()
        ) + &self
            .replan
            .confidence
            .map_or(String::new(), |p| format!(",replan_confidence={p}"))
    }
}

/// Every override of `grid` as a valid world, before anything runs: a bad M or r_min is an
/// error naming the field, not a failure halfway through.
pub fn check_grid(world: &World, grid: &Grid) -> Result<(), ExperimentError> {
    for &m in &grid.irs_elements {
        for &r in &grid.rate_min_gbps {
            world.with_overrides(&Overrides {
                irs_elements: Some(m as i64),
                rate_min_gbps: Some(r),
                seed: None,
            })?;
        }
    }
    Ok(())
}

/// Runs the combinations `todo` of `grid` through the pipeline on the current rayon pool and
/// appends their [`EpisodeSummary`] lines to `out` (see [`run`]). One [`RadioStage`] per M and
/// one [`PlanStage`] per (M, r_min) are shared by the episodes that use them (neither depends
/// on the seed); each episode is [`pipeline::simulate`], the stage `irsbot run` ends with.
/// `done` reports progress; `cancel` stops the sweep after the episodes in flight (an
/// episode in flight stops at its next physics step, and its line is not written).
pub fn execute(
    world: &World,
    grid: &Grid,
    todo: &[Combination],
    out: &Path,
    opts: &SweepOptions,
    done: &(dyn Fn(usize) + Sync),
    cancel: &CancelToken,
) -> Result<usize, ExperimentError> {
    let ms: Vec<usize> = distinct(todo.iter().map(|c| c.irs_elements));
    let radios: BTreeMap<usize, (World, RadioStage)> = ms
        .par_iter()
        .map(|&m| -> Result<_, ExperimentError> {
            let w = world.with_overrides(&Overrides {
                irs_elements: Some(m as i64),
                ..Default::default()
            })?;
            // What the planner needs (no map nor fit for the LOS-aware one), and the map
            // when the episodes are recorded.
            let radio = RadioStage::build_for(&w, opts.plan.rate_model, opts.record);
            Ok((m, (w, radio)))
        })
        .collect::<Result<_, _>>()?;
    if cancel.is_cancelled() {
        return Ok(0);
    }
    let pairs: Vec<(usize, u64)> = distinct(
        todo.iter()
            .map(|c| (c.irs_elements, c.rate_min_gbps.to_bits())),
    );
    let plans: BTreeMap<(usize, u64), (World, PlanStage)> = pairs
        .par_iter()
        .map(|&(m, r)| -> Result<_, ExperimentError> {
            let (wm, radio) = &radios[&m];
            let w = wm.with_overrides(&Overrides {
                rate_min_gbps: Some(f64::from_bits(r)),
                ..Default::default()
            })?;
            let plan = PlanStage::build(&w, radio, &opts.plan, &opts.qos);
            Ok(((m, r), (w, plan)))
        })
        .collect::<Result<_, _>>()?;
    if cancel.is_cancelled() {
        return Ok(0);
    }
    let job = |c: &Combination| -> Result<EpisodeSummary, ExperimentError> {
        let (w, plan) = &plans[&(c.irs_elements, c.rate_min_gbps.to_bits())];
        let radio = &radios[&c.irs_elements].1;
        let recording = if opts.record {
            let path = pipeline::default_recording_path(w, c.seed);
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir).map_err(|e| ExperimentError::Output {
                    path: path.clone(),
                    reason: format!("cannot create {}: {e}", dir.display()),
                })?;
            }
            Some(path)
        } else {
            None
        };
        let report = pipeline::simulate(
            w,
            radio,
            plan,
            &pipeline::EpisodeConfig {
                seed: Some(c.seed),
                recording,
                gains: TrackerGains::default(),
                replan: opts.replan,
                cancel: cancel.clone(),
            },
        )?;
        Ok(report.summary)
    };
    run(grid, todo, out, job, done, &|| cancel.is_cancelled())
}

/// The distinct values in first-appearance order.
fn distinct<T: PartialEq + Copy>(v: impl Iterator<Item = T>) -> Vec<T> {
    let mut out: Vec<T> = Vec::new();
    for x in v {
        if !out.contains(&x) {
            out.push(x);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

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
}

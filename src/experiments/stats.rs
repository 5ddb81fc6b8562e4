//! Statistics of a sweep's results: per (M, r_min) cell the seeds, the episodes that met r_min
//! and the mean rates and energies; the QoS frontier per M. The rows are the sweep's lines,
//! read back as [`EpisodeSummary`], the type that wrote them. The bounds themselves are in
//! [`stats`](crate::internals::stats).
use std::path::Path;

use serde::Serialize;

use super::ExperimentError;
use crate::pipeline::EpisodeSummary;
use crate::stats::{clopper_pearson_lower_bound, wilson_lower_bound};

/// Reads a sweep's results (JSON lines, one [`EpisodeSummary`] each). A line that does not
/// parse is an error naming the file, the line and the problem.
pub fn read_rows(path: &Path) -> Result<Vec<EpisodeSummary>, ExperimentError> {
    let input = |problem: String| ExperimentError::Input {
        path: path.to_path_buf(),
        problem,
    };
    let text = std::fs::read_to_string(path).map_err(|e| input(format!("cannot read: {e}")))?;
    let mut rows = Vec::new();
    for (n, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let r: EpisodeSummary =
            serde_json::from_str(line).map_err(|e| ExperimentError::InputLine {
                path: path.to_path_buf(),
                line: n + 1,
                problem: format!("not a sweep result: {e}"),
            })?;
        rows.push(r);
    }
    if rows.is_empty() {
        return Err(input("no results".into()));
    }
    Ok(rows)
}

/// The QoS frontier of one M.
#[derive(Debug, Clone, Serialize)]
pub struct FrontierPoint {
    /// M.
    pub irs_elements: usize,
    /// Largest r_min of the sweep that is feasible by the model (Gbit/s).
    pub feasible_max_gbps: Option<f64>,
    /// Largest r_min of the sweep whose one-sided 95% lower bound of the probability of being
    /// met is at least `confidence` (Gbit/s).
    pub met_max_gbps: Option<f64>,
}

/// The distribution of a quantity over a cell's episodes: mean and the 5th, 50th and 95th
/// percentiles (linear interpolation between order statistics, R's type 7), min and max.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Distribution {
    /// Episodes.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// 5th percentile.
    pub p5: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
}

impl Distribution {
    /// The distribution of `values` (`None` when empty; NaNs are not expected: summaries are
    /// finite by construction).
    pub fn of(values: &[f64]) -> Option<Distribution> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let q = |p: f64| {
            let h = p * (v.len() - 1) as f64;
            let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
            v[lo] + (h - lo as f64) * (v[hi] - v[lo])
        };
        Some(Distribution {
            n: v.len(),
            mean: v.iter().sum::<f64>() / v.len() as f64,
            p5: q(0.05),
            p50: q(0.5),
            p95: q(0.95),
            min: v[0],
            max: v[v.len() - 1],
        })
    }
}

/// Per (M, r_min): seeds, episodes run, seeds meeting r_min, mean model/map/realised rate.
#[derive(Debug, Clone, Serialize)]
pub struct CellStats {
    /// M.
    pub irs_elements: usize,
    /// r_min (Gbit/s).
    pub rate_min_gbps: f64,
    /// Number of seeds.
    pub seeds: usize,
    /// Feasible by the model.
    pub feasible: bool,
    /// Seeds whose realised throughput met r_min (an infeasible plan meets nothing).
    pub met: usize,
    /// The one-sided 95% Clopper–Pearson (exact) lower bound of the probability of meeting
    /// r_min, from `met` of `seeds` (DESIGN §8): what the frontier rests on.
    pub met_lower_bound: f64,
    /// The one-sided 95% Wilson lower bound of the same count, shown beside it (approximate;
    /// above the exact bound).
    pub met_lower_bound_wilson: f64,
    /// Model rate of the plan (Gbit/s).
    pub rate_model_gbps: f64,
    /// Exact mean-SNR map rate of the plan (Gbit/s).
    pub rate_map_gbps: Option<f64>,
    /// Mean realised rate over the seeds (Gbit/s).
    pub rate_realised_mean_gbps: Option<f64>,
    /// Smallest realised rate over the seeds (Gbit/s).
    pub rate_realised_min_gbps: Option<f64>,
    /// Mean planned energy (J).
    pub energy_planned_j: f64,
    /// Mean realised energy (J).
    pub energy_realised_j: Option<f64>,
    /// The realised energy over the episodes (J).
    pub energy_realised_dist_j: Option<Distribution>,
    /// The realised throughput over the episodes (Gbit/s).
    pub rate_realised_dist_gbps: Option<Distribution>,
    /// Episodes simulated (an infeasible plan simulates nothing).
    pub episodes: usize,
    /// Episodes without a collision of the robot's (obstacle, wall or blocker; passive contacts
    /// excluded).
    pub collision_free: usize,
    /// The one-sided 95% Clopper–Pearson lower bound of the collision-free probability, from
    /// `collision_free` of `episodes`.
    pub collision_free_lower_bound: f64,
    /// Episodes with a collision with a blocker.
    pub blocker_collision_episodes: usize,
    /// Mean time stopped by the safety layer (s).
    pub stopped_mean_s: Option<f64>,
    /// Episodes whose robot ended within [`GOAL_REACHED_M`] of the goal at the deadline
    /// (rows that do not record it count as arrived: they predate the safety layer, which is
    /// the only thing that holds a robot up).
    pub goal_reached: usize,
}

/// An episode "reached the goal" when it ends this close to it (m): the tracker's settled
/// error is millimetres, a held-up robot is metres away.
pub const GOAL_REACHED_M: f64 = 0.1;

/// Groups sweep rows by (M, r_min), in order of first appearance.
pub fn cell_stats(rows: &[EpisodeSummary]) -> Vec<CellStats> {
    let mut keys: Vec<(usize, u64)> = Vec::new();
    for r in rows {
        let k = (r.setup.irs_elements, r.setup.rate_min_gbps.to_bits());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    keys.iter()
        .map(|&(m, rb)| {
            let g: Vec<&EpisodeSummary> = rows
                .iter()
                .filter(|r| r.setup.irs_elements == m && r.setup.rate_min_gbps.to_bits() == rb)
                .collect();
            let real: Vec<f64> = g
                .iter()
                .filter_map(|r| r.radio.avg_rate_bps_realised)
                .collect();
            let maps: Vec<f64> = g
                .iter()
                .map(|r| r.planned_rates.avg_rate_bps_map_planned)
                .collect();
            let er: Vec<f64> = g
                .iter()
                .filter_map(|r| r.energy.energy_realised_j)
                .collect();
            let ep: Vec<f64> = g.iter().map(|r| r.energy_planned_j).collect();
            let met = g.iter().filter(|r| r.radio.qos_met == Some(true)).count();
            let model: Vec<f64> = g
                .iter()
                .map(|r| r.planned_rates.avg_rate_bps_model)
                .collect();
            let episodes = g.iter().filter(|r| !r.episode_skipped).count();
            let collision_free = g
                .iter()
                .filter(|r| !r.episode_skipped && r.motion.collisions == Some(0))
                .count();
            let stopped: Vec<f64> = g.iter().filter_map(|r| r.scenario.stopped_s).collect();
            let real_gbps: Vec<f64> = real.iter().map(|x| x / 1e9).collect();
            CellStats {
                irs_elements: m,
                rate_min_gbps: f64::from_bits(rb),
                seeds: g.len(),
                feasible: g.iter().any(|r| r.plan.feasible),
                met,
                met_lower_bound: clopper_pearson_lower_bound(met, g.len(), 0.95),
                met_lower_bound_wilson: wilson_lower_bound(met, g.len(), 0.95),
                rate_model_gbps: mean(&model).unwrap_or(0.0) / 1e9,
                rate_map_gbps: mean(&maps).map(|x| x / 1e9),
                rate_realised_mean_gbps: mean(&real).map(|x| x / 1e9),
                rate_realised_min_gbps: real.iter().copied().reduce(f64::min).map(|x| x / 1e9),
                energy_planned_j: mean(&ep).unwrap_or(0.0),
                energy_realised_j: mean(&er),
                energy_realised_dist_j: Distribution::of(&er),
                rate_realised_dist_gbps: Distribution::of(&real_gbps),
                episodes,
                collision_free,
                collision_free_lower_bound: clopper_pearson_lower_bound(
                    collision_free,
                    episodes,
                    0.95,
                ),
                blocker_collision_episodes: g
                    .iter()
                    .filter(|r| r.scenario.blocker_collisions.is_some_and(|c| c > 0))
                    .count(),
                stopped_mean_s: mean(&stopped),
                goal_reached: g
                    .iter()
                    .filter(|r| {
                        !r.episode_skipped
                            && r.scenario.final_error_m.is_none_or(|e| e <= GOAL_REACHED_M)
                    })
                    .count(),
            }
        })
        .collect()
}

/// The QoS frontier per M: the largest swept r_min feasible by the model, and the largest
/// whose probability of being met is at least `confidence` with 95% confidence: the one-sided
/// Clopper–Pearson lower bound of met/seeds is ≥ `confidence` (DESIGN §8; 10 seeds can never
/// show more than 0.05^(1/10) = 0.741, 59 of 59 are the fewest that show 0.95; Wilson's
/// approximate bound would already call 52 of 52 enough, where the exact bound is 0.944).
pub fn frontier(rows: &[EpisodeSummary], confidence: f64) -> Vec<FrontierPoint> {
    let cells = cell_stats(rows);
    let mut ms: Vec<usize> = cells.iter().map(|c| c.irs_elements).collect();
    ms.sort_unstable();
    ms.dedup();
    ms.into_iter()
        .map(|m| {
            let mine: Vec<&CellStats> = cells.iter().filter(|c| c.irs_elements == m).collect();
            let max_of = |f: &dyn Fn(&CellStats) -> bool| {
                mine.iter()
                    .filter(|c| f(c))
                    .map(|c| c.rate_min_gbps)
                    .reduce(f64::max)
            };
            FrontierPoint {
                irs_elements: m,
                feasible_max_gbps: max_of(&|c| c.feasible),
                met_max_gbps: max_of(&|c| c.seeds > 0 && c.met_lower_bound >= confidence),
            }
        })
        .collect()
}

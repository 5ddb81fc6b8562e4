//! The paper's study: Figs. "Init", "Path2", "Path2_5" and "En_it" recomputed on a world.
//! [`compute`] does the work (one exact map and fit per M through the pipeline's
//! [`RadioStage`](crate::pipeline::RadioStage), one plan per (M, r_min), the ME path and one MR path per M on the
//! time-expanded graph); [`super::figures::write_paper_figures`] draws it. Nothing here prints.
use rayon::prelude::*;
use serde::Serialize;

use super::ExperimentError;
use crate::fit::FitReport;
use crate::geometry::Vec2;
use crate::plan::graph::TimeGraph;
use crate::plan::{self, PlanOptions, Problem};
use crate::qos::{self, QosOptions};
use crate::radio::RadioEnv;
use crate::radiomap::RadioMap;
use crate::world::{Overrides, World};

/// What to compute for the paper's figures.
#[derive(Debug, Clone)]
pub struct StudyConfig {
    /// The IRS sizes M (one curve or path per M).
    pub irs_elements: Vec<usize>,
    /// The r_min values (Gbit/s): one "Path" figure each, and the En_it curves.
    pub rate_min_gbps: Vec<f64>,
    /// Planner options.
    pub plan: PlanOptions,
    /// QoS mode of the plans (the paper's: [`QosOptions::default`]).
    pub qos: QosOptions,
}

/// Everything computed for one IRS size M.
#[derive(Debug, Clone)]
pub struct IrsCase {
    /// M.
    pub irs_elements: usize,
    /// The world with this M.
    pub world: World,
    /// Its exact mean radio map.
    pub map: RadioMap,
    /// The fit of eq. snr_max_est to it.
    pub fit: FitReport,
    /// The promise the plans were made on.
    pub promise: plan::Promise,
    /// The MR initial path (largest summed exact map rate on the graph).
    pub mr_path: Option<Vec<Vec2>>,
    /// One plan per r_min of the configuration, in its order.
    pub plans: Vec<(f64, qos::QosPlan)>,
}

/// The computed paper study.
#[derive(Debug, Clone)]
pub struct PaperStudy {
    /// The world as given.
    pub world: World,
    /// The ME initial path (independent of M).
    pub me_path: Option<Vec<Vec2>>,
    /// One entry per M, in the configuration's order.
    pub cases: Vec<IrsCase>,
}

/// Computes the paper study of `world`: per M (in parallel) the exact map, the fit, the MR
/// path, and per r_min the plan (through [`qos::plan_with_qos`]).
pub fn compute(world: &World, cfg: &StudyConfig) -> Result<PaperStudy, ExperimentError> {
    let problem = Problem::from_world(world);
    let mut g = TimeGraph::build(&problem)?;
    let me_path = g.min_energy(&problem);
    // MR needs every edge; build them once, then each M works on its own copy.
    g.build_all_edges();
    let g = g;
    let cases = cfg
        .irs_elements
        .par_iter()
        .map(|&m| -> Result<IrsCase, ExperimentError> {
            let w = world.with_overrides(&Overrides {
                irs_elements: Some(m as i64),
                ..Default::default()
            })?;
            let map = crate::radiomap::build_exact(&w);
            let fit = crate::fit::fit_map(&w, &map, w.radio_map.fit_domain);
            let mut gm = g.clone();
            let pm = Problem::from_world(&w);
            let promise = match cfg.plan.rate_model {
                crate::rate_model::RateModelKind::Paper => plan::Promise::paper(fit.model),
                crate::rate_model::RateModelKind::LosAware => plan::Promise::los_aware_for(&pm),
            };
            let mr_path = gm.max_rate(&plan::node_map_rates(&pm, &gm.nodes));
            let plans = cfg
                .rate_min_gbps
                .par_iter()
                .map(|&r| -> Result<(f64, qos::QosPlan), ExperimentError> {
                    // r_min in bit/s as the world's validation converts it (Gbit/s · 1e9).
                    let pr = pm.with_rate_min_bps(r * 1e9);
                    Ok((r, qos::plan_with_qos(&pr, promise, &cfg.plan, &cfg.qos)))
                })
                .collect::<Result<_, ExperimentError>>()?;
            Ok(IrsCase {
                irs_elements: m,
                world: w,
                map,
                fit,
                promise,
                mr_path,
                plans,
            })
        })
        .collect::<Result<Vec<_>, ExperimentError>>()?;
    Ok(PaperStudy {
        world: world.clone(),
        me_path,
        cases,
    })
}

/// One (M, r_min) line of the study's summary (`summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct CaseSummary {
    /// M.
    pub irs_elements: usize,
    /// r_min (Gbit/s).
    pub rate_min_gbps: f64,
    /// Fit RMS error (dB).
    pub fit_rms_db: f64,
    /// Feasible by the model (after any QoS margin).
    pub feasible: bool,
    /// ME or MR.
    pub initial: Option<plan::Initial>,
    /// Planner status.
    pub status: plan::PlanStatus,
    /// Energy of every iterate (J), the initial path first.
    pub energy_iterates_j: Vec<f64>,
    /// Final energy (J).
    pub energy_j: f64,
    /// Average rate of the final plan by the promise it was made on (Gbit/s): the fitted
    /// model with the paper's rate model, the exact per-class one by default.
    pub rate_model_gbps: f64,
    /// Average rate on the exact map of the mean SNR, B·log2(1+E\[SNR*\]) (Gbit/s).
    pub rate_map_gbps: f64,
    /// Average of the exact mean rate E[B·log2(1+SNR*)] at the waypoints (Gbit/s).
    pub rate_mean_gbps: f64,
    /// QoS margin added to the planner's target (Gbit/s).
    pub qos_margin_gbps: f64,
    /// Mean distance of the final waypoints to the IRS, in the xy plane (m).
    pub mean_distance_to_irs_m: f64,
    /// Smallest distance of the final waypoints to the IRS, in the xy plane (m).
    pub min_distance_to_irs_m: f64,
}

impl PaperStudy {
    /// The per-(M, r_min) numbers behind the figures.
    pub fn summary(&self) -> Vec<CaseSummary> {
        let irs = self.world.irs.site.position_m;
        let mut out = Vec::new();
        for c in &self.cases {
            for (r, qp) in &c.plans {
                let p = &qp.plan;
                let d: Vec<f64> = p.waypoints.iter().map(|q| (q - irs).norm()).collect();
                out.push(CaseSummary {
                    irs_elements: c.irs_elements,
                    rate_min_gbps: *r,
                    fit_rms_db: c.fit.rms_db,
                    feasible: p.feasible(),
                    initial: p.initial,
                    status: p.status.clone(),
                    energy_iterates_j: p.iterations.iter().map(|i| i.energy_j).collect(),
                    energy_j: p.energy_j,
                    rate_model_gbps: p.avg_rate_bps_model / 1e9,
                    rate_map_gbps: p.avg_rate_bps_map / 1e9,
                    rate_mean_gbps: mean_rate_bps(&c.world, &c.promise, &p.waypoints) / 1e9,
                    qos_margin_gbps: qp.margin_bps / 1e9,
                    mean_distance_to_irs_m: d.iter().sum::<f64>() / d.len().max(1) as f64,
                    min_distance_to_irs_m: d.iter().copied().fold(f64::INFINITY, f64::min),
                });
            }
        }
        out
    }
}

/// E\[B·log2(1 + SNR*)\] of `waypoints` over the default QoS fading pool, at the promise's
/// samples and averaged as it averages (bit/s).
fn mean_rate_bps(world: &World, promise: &plan::Promise, waypoints: &[Vec2]) -> f64 {
    qos::mean_rate_like_promise_bps(&RadioEnv::new(world), promise, waypoints)
}

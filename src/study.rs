//! The study: the paper's figures (Fig. "Init", "Path2", "Path2_5", "En_it") recomputed on a
//! world, and the figures beyond the paper drawn from a sweep's results (planned vs realised
//! energy, realised rate vs r_min, the QoS frontier) plus the radio map. Every figure is
//! written as PNG and SVG (plotters), atomically (temporary file beside the target, renamed).
//!
//! [`compute`] does the work (one exact map and fit per M, one plan per (M, r_min), the ME path
//! and one MR path per M on the time-expanded graph); [`write_paper_figures`] and
//! [`write_sweep_figures`] draw. Nothing here prints.
use std::path::{Path, PathBuf};

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::figures::{cell_color, register_font, CLASS_TINT};
use crate::fit::{fit_map, FitReport};
use crate::geometry::Vec2;
use crate::plan::graph::TimeGraph;
use crate::plan::{self, PlanOptions};
use crate::qos::{self, QosOptions};
use crate::radio::{LosClass, RadioEnv};
use crate::radiomap::{build_exact, RadioMap};
use crate::world::{linear_to_db, Overrides, World};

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

/// Everything computed for one M.
#[derive(Debug, Clone)]
pub struct CaseM {
    /// M.
    pub m: usize,
    /// The world with this M.
    pub world: World,
    /// Its exact mean radio map.
    pub map: RadioMap,
    /// The fit of eq. snr_max_est to it.
    pub fit: FitReport,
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
    pub cases: Vec<CaseM>,
}

/// Computes the paper study of `world`: per M (in parallel) the exact map, the fit, the MR
/// path, and per r_min the plan (through [`qos::plan_with_qos`]).
pub fn compute(world: &World, cfg: &StudyConfig) -> anyhow::Result<PaperStudy> {
    let mut g = TimeGraph::build(world).map_err(|e| anyhow::anyhow!("time-expanded graph: {e}"))?;
    let me_path = g.min_energy(world);
    // MR needs every edge; build them once, then each M works on its own copy.
    g.build_all_edges();
    let g = g;
    let cases = cfg
        .irs_elements
        .par_iter()
        .map(|&m| -> anyhow::Result<CaseM> {
            let w = world.with_overrides(&Overrides {
                irs_elements: Some(m as i64),
                ..Default::default()
            })?;
            let map = build_exact(&w);
            let fit = fit_map(&w, &map, w.radio_map.fit_domain);
            let mut gm = g.clone();
            let mr_path = gm.max_rate(&plan::node_map_rates(&w, &gm.nodes));
            let plans = cfg
                .rate_min_gbps
                .par_iter()
                .map(|&r| -> anyhow::Result<(f64, qos::QosPlan)> {
                    let wr = w.with_overrides(&Overrides {
                        rate_min_gbps: Some(r),
                        ..Default::default()
                    })?;
                    Ok((r, qos::plan_with_qos(&wr, &fit.model, &cfg.plan, &cfg.qos)))
                })
                .collect::<anyhow::Result<_>>()?;
            Ok(CaseM {
                m,
                world: w,
                map,
                fit,
                mr_path,
                plans,
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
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
    /// Average rate of the final plan by the fitted model (Gbit/s).
    pub rate_model_gbps: f64,
    /// Average rate on the exact map of the mean SNR, B·log2(1+E[SNR*]) (Gbit/s).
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
                    irs_elements: c.m,
                    rate_min_gbps: *r,
                    fit_rms_db: c.fit.rms_db,
                    feasible: p.feasible,
                    initial: p.initial,
                    status: p.status.clone(),
                    energy_iterates_j: p.iterations.iter().map(|i| i.energy_j).collect(),
                    energy_j: p.energy_j,
                    rate_model_gbps: p.avg_rate_bps_model / 1e9,
                    rate_map_gbps: p.avg_rate_bps_map / 1e9,
                    rate_mean_gbps: qos::mean_rate_average_bps(&c.world, &p.waypoints) / 1e9,
                    qos_margin_gbps: qp.margin_bps / 1e9,
                    mean_distance_to_irs_m: d.iter().sum::<f64>() / d.len().max(1) as f64,
                    min_distance_to_irs_m: d.iter().copied().fold(f64::INFINITY, f64::min),
                });
            }
        }
        out
    }
}

/// One line of a sweep's results file (the fields the figures use; others are ignored).
#[derive(Debug, Clone, Deserialize, Serialize)]
pub struct SweepRow {
    /// M.
    pub irs_elements: usize,
    /// r_min (Gbit/s).
    pub rate_min_gbps: f64,
    /// Fading seed.
    pub seed: u64,
    /// Feasible by the model.
    pub feasible: bool,
    /// Planned energy (J).
    pub energy_planned_j: f64,
    /// Realised energy (J), when an episode ran.
    pub energy_realised_j: Option<f64>,
    /// Model average rate (bit/s).
    pub avg_rate_bps_model: f64,
    /// Exact-map average rate of the plan (bit/s).
    #[serde(default)]
    pub avg_rate_bps_map_planned: Option<f64>,
    /// Realised average rate (bit/s), when an episode ran.
    pub avg_rate_bps_realised: Option<f64>,
    /// Realised average rate ≥ r_min, when an episode ran.
    pub qos_met: Option<bool>,
    /// World name.
    #[serde(default)]
    pub world: String,
    /// QoS mode, when the sweep used one.
    #[serde(default)]
    pub qos: Option<String>,
}

/// Reads a sweep's results (JSON lines). A line that does not parse is an error naming it.
pub fn read_rows(path: &Path) -> anyhow::Result<Vec<SweepRow>> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("{}: cannot read: {e}", path.display()))?;
    let mut rows = Vec::new();
    for (n, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let r: SweepRow = serde_json::from_str(line).map_err(|e| {
            anyhow::anyhow!("{}:{}: not a sweep result: {e}", path.display(), n + 1)
        })?;
        rows.push(r);
    }
    anyhow::ensure!(!rows.is_empty(), "{}: no results", path.display());
    Ok(rows)
}

/// The QoS frontier of one M.
#[derive(Debug, Clone, Serialize)]
pub struct FrontierPoint {
    /// M.
    pub irs_elements: usize,
    /// Largest r_min of the sweep that is feasible by the model (Gbit/s).
    pub feasible_max_gbps: Option<f64>,
    /// Largest r_min of the sweep met in at least `confidence` of the seeds (Gbit/s).
    pub met_max_gbps: Option<f64>,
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
    /// Seeds whose realised average rate met r_min (an infeasible plan meets nothing).
    pub met: usize,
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
}

/// Groups sweep rows by (M, r_min), in order of first appearance.
pub fn cell_stats(rows: &[SweepRow]) -> Vec<CellStats> {
    let mut keys: Vec<(usize, u64)> = Vec::new();
    for r in rows {
        let k = (r.irs_elements, r.rate_min_gbps.to_bits());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    keys.iter()
        .map(|&(m, rb)| {
            let g: Vec<&SweepRow> = rows
                .iter()
                .filter(|r| r.irs_elements == m && r.rate_min_gbps.to_bits() == rb)
                .collect();
            let real: Vec<f64> = g.iter().filter_map(|r| r.avg_rate_bps_realised).collect();
            let maps: Vec<f64> = g
                .iter()
                .filter_map(|r| r.avg_rate_bps_map_planned)
                .collect();
            let er: Vec<f64> = g.iter().filter_map(|r| r.energy_realised_j).collect();
            let ep: Vec<f64> = g.iter().map(|r| r.energy_planned_j).collect();
            let model: Vec<f64> = g.iter().map(|r| r.avg_rate_bps_model).collect();
            CellStats {
                irs_elements: m,
                rate_min_gbps: f64::from_bits(rb),
                seeds: g.len(),
                feasible: g.iter().any(|r| r.feasible),
                met: g.iter().filter(|r| r.qos_met == Some(true)).count(),
                rate_model_gbps: mean(&model).unwrap_or(0.0) / 1e9,
                rate_map_gbps: mean(&maps).map(|x| x / 1e9),
                rate_realised_mean_gbps: mean(&real).map(|x| x / 1e9),
                rate_realised_min_gbps: real.iter().copied().reduce(f64::min).map(|x| x / 1e9),
                energy_planned_j: mean(&ep).unwrap_or(0.0),
                energy_realised_j: mean(&er),
            }
        })
        .collect()
}

/// The QoS frontier per M: the largest swept r_min feasible by the model, and the largest
/// met by at least a fraction `confidence` of the seeds.
pub fn frontier(rows: &[SweepRow], confidence: f64) -> Vec<FrontierPoint> {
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
                met_max_gbps: max_of(&|c| {
                    c.seeds > 0 && c.met as f64 >= confidence * c.seeds as f64 - 1e-9
                }),
            }
        })
        .collect()
}

// ---------------------------------------------------------------------------------------
// Drawing.

/// A labelled curve: label, colour, dashed, points.
type Series = (String, RGBColor, bool, Vec<(f64, f64)>);

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Path colours (dark, to stand out on the light LOS tints), one per M in order.
const PALETTE: [(u8, u8, u8); 7] = [
    (200, 0, 0),
    (110, 0, 170),
    (230, 110, 0),
    (0, 110, 130),
    (150, 80, 30),
    (220, 0, 160),
    (90, 90, 90),
];

fn color(i: usize) -> RGBColor {
    let (r, g, b) = PALETTE[i % PALETTE.len()];
    RGBColor(r, g, b)
}

/// A legend entry drawn beside a map.
enum Mark {
    Line(RGBColor, bool),
    Patch(RGBColor),
}

/// The figures and the data they draw.
enum Fig<'a> {
    Init(&'a PaperStudy),
    Paths(&'a PaperStudy, usize),
    EnIt(&'a PaperStudy),
    Energy(&'a [SweepRow], &'a str),
    Rate(&'a [SweepRow], &'a str),
    Frontier(&'a [SweepRow], &'a str, f64),
    Map(&'a World, &'a RadioMap),
}

fn gbps_label(r: f64) -> String {
    format!("{r}")
}

/// File stem of the "Path" figure of r_min (`path2`, `path2_5`).
pub fn path_stem(r_min_gbps: f64) -> String {
    format!("path{}", gbps_label(r_min_gbps).replace('.', "_"))
}

/// A short description of the world's radio parameters for titles.
fn world_tag(w: &World) -> String {
    format!(
        "world \"{}\" (N={}, K={}, Δt={} s)",
        w.name, w.access_point.antennas, w.mission.timeslots, w.mission.slot_s
    )
}

fn temp_beside(out: &Path, ext: &str) -> PathBuf {
    crate::fsutil::temp_path_beside(out, &format!(".{ext}"))
}

fn finish(rendered: anyhow::Result<()>, tmp: &Path, out: &Path) -> anyhow::Result<()> {
    let err = |reason: String| crate::cli::CliError::Output {
        path: out.to_path_buf(),
        reason,
    };
    if let Err(e) = rendered {
        let _ = std::fs::remove_file(tmp);
        return Err(err(format!("{e:#}")).into());
    }
    std::fs::rename(tmp, out).map_err(|e| {
        let _ = std::fs::remove_file(tmp);
        err(e.to_string())
    })?;
    Ok(())
}

/// Writes `fig` as `<dir>/<stem>.png` and `<dir>/<stem>.svg`.
fn save(fig: &Fig<'_>, dir: &Path, stem: &str, size: (u32, u32)) -> anyhow::Result<Vec<PathBuf>> {
    register_font();
    let png = dir.join(format!("{stem}.png"));
    let tmp = temp_beside(&png, "png");
    let r = (|| -> anyhow::Result<()> {
        // Rendered to memory, then encoded with the best deflate level and adaptive filters
        // (about half the size of plotters' default encoding).
        let mut buf = vec![0u8; size.0 as usize * size.1 as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
            draw(fig, &root)?;
            root.present()?;
        }
        let file = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
        let mut enc = png::Encoder::new(file, size.0, size.1);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Best);
        enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        let mut w = enc.write_header()?;
        w.write_image_data(&buf)?;
        w.finish()?;
        Ok(())
    })();
    finish(r, &tmp, &png)?;
    let svg = dir.join(format!("{stem}.svg"));
    let tmp = temp_beside(&svg, "svg");
    let r = (|| -> anyhow::Result<()> {
        let root = SVGBackend::new(&tmp, size).into_drawing_area();
        draw(fig, &root)?;
        root.present()?;
        Ok(())
    })();
    finish(r, &tmp, &svg)?;
    Ok(vec![png, svg])
}

fn draw<DB: DrawingBackend>(fig: &Fig<'_>, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    match fig {
        Fig::Init(s) => draw_init(s, root),
        Fig::Paths(s, j) => draw_paths(s, *j, root),
        Fig::EnIt(s) => draw_en_it(s, root),
        Fig::Energy(rows, w) => draw_energy(rows, w, root),
        Fig::Rate(rows, w) => draw_rate(rows, w, root),
        Fig::Frontier(rows, w, p) => draw_frontier(rows, w, *p, root),
        Fig::Map(w, m) => draw_radio_map(w, m, root),
    }
}

/// Size of a map figure: the plot keeps the room's aspect ratio, a legend panel on the right.
fn map_size(world: &World) -> (u32, u32) {
    let plot_w = 640.0;
    let plot_h = (plot_w * world.room_m[1] / world.room_m[0]).clamp(200.0, 1000.0);
    (plot_w as u32 + 310, plot_h as u32 + 100)
}

/// The chart of a map figure (room axes in metres) and the legend panel.
fn map_areas<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
) -> anyhow::Result<(DrawingArea<DB, Shift>, DrawingArea<DB, Shift>)>
where
    DB::ErrorType: 'static,
{
    let titled = root.titled(title, ("sans-serif", 16))?;
    let (w, _) = titled.dim_in_pixel();
    Ok(titled.split_horizontally(w - 250))
}

fn map_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    world: &World,
    title: &str,
) -> anyhow::Result<Chart<'a, DB>>
where
    DB::ErrorType: 'static,
{
    let _ = title;
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(48)
        .build_cartesian_2d(0.0..world.room_m[0], 0.0..world.room_m[1])?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()?;
    Ok(chart)
}

/// A light, flat tint of a LOS class (white for LOS to both).
fn light_tint(class: LosClass) -> RGBColor {
    match CLASS_TINT[class as usize] {
        None => RGBColor(250, 250, 250),
        Some((r, g, b)) => {
            let l = |c: u8| (255.0 - 0.45 * (255.0 - c as f64)) as u8;
            RGBColor(l(r), l(g), l(b))
        }
    }
}

/// Draws `color_of(cell)` over a coarse grid of `cell_m` cells, merging equal neighbours
/// along each row (small SVGs).
fn draw_cells<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    world: &World,
    cell_m: f64,
    color_of: &dyn Fn(Vec2) -> RGBColor,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let (w, h) = (world.room_m[0], world.room_m[1]);
    let nx = (w / cell_m).ceil() as usize;
    let ny = (h / cell_m).ceil() as usize;
    let mut rects = Vec::new();
    for j in 0..ny {
        let y0 = j as f64 * cell_m;
        let y1 = (y0 + cell_m).min(h);
        let mut i = 0;
        while i < nx {
            let c = color_of(Vec2::new((i as f64 + 0.5) * cell_m, 0.5 * (y0 + y1)));
            let mut k = i + 1;
            while k < nx && color_of(Vec2::new((k as f64 + 0.5) * cell_m, 0.5 * (y0 + y1))) == c {
                k += 1;
            }
            let x0 = i as f64 * cell_m;
            let x1 = (k as f64 * cell_m).min(w);
            rects.push(Rectangle::new([(x0, y0), (x1, y1)], c.filled()));
            i = k;
        }
    }
    chart.draw_series(rects)?;
    Ok(())
}

/// LOS-class shading from a map (the class of the map cell under each coarse cell).
fn draw_classes<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    world: &World,
    map: &RadioMap,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let f = |q: Vec2| {
        map.index_of(q)
            .map(|i| light_tint(map.class[i]))
            .unwrap_or(WHITE)
    };
    draw_cells(chart, world, 1.0, &f)
}

/// Obstacles (filled outline), AP, IRS, start and goal with text labels.
fn draw_world<DB: DrawingBackend>(chart: &mut Chart<'_, DB>, world: &World) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    for o in &world.obstacles {
        let pts: Vec<(f64, f64)> = (0..=72)
            .map(|k| {
                let p = o.boundary_point(std::f64::consts::TAU * k as f64 / 72.0);
                (p.x, p.y)
            })
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(
            pts.clone(),
            RGBColor(150, 150, 150).filled(),
        )))?;
        chart.draw_series(std::iter::once(PathElement::new(
            pts,
            BLACK.stroke_width(2),
        )))?;
    }
    let ap = world.access_point.site.position_m;
    let irs = world.irs.site.position_m;
    let (start, goal) = (world.robot.start_m, world.robot.goal_m);
    let red = RGBColor(220, 20, 20);
    chart.draw_series(std::iter::once(TriangleMarker::new(
        (ap.x, ap.y),
        10,
        red.filled(),
    )))?;
    chart.draw_series(std::iter::once(Rectangle::new(
        [(irs.x - 0.7, irs.y), (irs.x + 0.7, irs.y + 0.6)],
        RGBColor(200, 0, 200).filled(),
    )))?;
    chart.draw_series(std::iter::once(Circle::new(
        (start.x, start.y),
        7,
        RGBColor(0, 150, 0).filled(),
    )))?;
    chart.draw_series(std::iter::once(Cross::new(
        (goal.x, goal.y),
        8,
        red.stroke_width(3),
    )))?;
    let (w_m, h_m) = (world.room_m[0], world.room_m[1]);
    let style = ("sans-serif", 15).into_font().color(&BLACK);
    for (p, text, dx, dy) in [
        (ap, "AP", 0.8, -1.4),
        (irs, "IRS", 0.9, 0.8),
        (start, "start", -1.0, 1.0),
        (goal, "goal", -1.0, 1.0),
    ] {
        let x = (p.x + dx).clamp(0.0, w_m - 2.5);
        let y = (p.y + dy).clamp(0.8, h_m);
        chart.draw_series(std::iter::once(Text::new(
            text.to_string(),
            (x, y),
            style.clone(),
        )))?;
    }
    Ok(())
}

/// Line width of path `i` of `n`: the first is the widest, so that coinciding paths all show.
fn path_width(i: usize, n: usize) -> u32 {
    (2 + 4 * (n.saturating_sub(1 + i))) as u32
}

fn draw_path<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    points: &[Vec2],
    color: RGBColor,
    dashed: bool,
    width: u32,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let pts: Vec<(f64, f64)> = points.iter().map(|p| (p.x, p.y)).collect();
    if dashed {
        chart.draw_series(DashedLineSeries::new(
            pts.clone(),
            9,
            6,
            color.stroke_width(width),
        ))?;
    } else {
        chart.draw_series(LineSeries::new(pts.clone(), color.stroke_width(width)))?;
    }
    chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
    Ok(())
}

/// The legend panel of a map figure: the LOS classes, the sites, then `entries`.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(Mark, String)],
    with_classes: bool,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let mut all: Vec<(Mark, String)> = Vec::new();
    if with_classes {
        all.push((
            Mark::Patch(light_tint(LosClass::Los)),
            "LOS to AP and IRS".into(),
        ));
        all.push((
            Mark::Patch(light_tint(LosClass::NlosAp)),
            "NLOS to AP".into(),
        ));
        all.push((
            Mark::Patch(light_tint(LosClass::NlosIrs)),
            "NLOS to IRS".into(),
        ));
        all.push((
            Mark::Patch(light_tint(LosClass::NlosBoth)),
            "NLOS to both".into(),
        ));
    }
    all.push((Mark::Patch(RGBColor(150, 150, 150)), "obstacle".into()));
    let font = ("sans-serif", 14).into_font().color(&BLACK);
    let (x0, mut y) = (8i32, 50i32);
    for (mark, text) in all.iter().chain(entries.iter()) {
        match mark {
            Mark::Patch(c) => {
                area.draw(&Rectangle::new([(x0, y - 7), (x0 + 24, y + 7)], c.filled()))?;
                area.draw(&Rectangle::new([(x0, y - 7), (x0 + 24, y + 7)], BLACK))?;
            }
            Mark::Line(c, dashed) => {
                if *dashed {
                    for s in 0..3 {
                        let a = x0 + s * 9;
                        area.draw(&PathElement::new(
                            vec![(a, y), (a + 6, y)],
                            c.stroke_width(3),
                        ))?;
                    }
                } else {
                    area.draw(&PathElement::new(
                        vec![(x0, y), (x0 + 24, y)],
                        c.stroke_width(3),
                    ))?;
                }
            }
        }
        area.draw(&Text::new(text.clone(), (x0 + 32, y - 8), font.clone()))?;
        y += 24;
    }
    let small = ("sans-serif", 13).into_font().color(&BLACK);
    area.draw(&Text::new(
        "▲ AP   ■ IRS   ● start   × goal".to_string(),
        (x0, y + 4),
        small,
    ))?;
    Ok(())
}

fn draw_init<DB: DrawingBackend>(
    s: &PaperStudy,
    root: &DrawingArea<DB, Shift>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let title = format!(
        "Init: ME and MR initial paths for M ∈ {{{}}}, {}",
        s.cases
            .iter()
            .map(|c| c.m.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        world_tag(&s.world)
    );
    let (main, side) = map_areas(root, &title)?;
    let mut chart = map_chart(&main, &s.world, &title)?;
    if let Some(c) = s.cases.first() {
        draw_classes(&mut chart, &s.world, &c.map)?;
    }
    draw_world(&mut chart, &s.world)?;
    let mut legend = Vec::new();
    for (i, c) in s.cases.iter().enumerate() {
        if let Some(p) = &c.mr_path {
            draw_path(&mut chart, p, color(i), false, path_width(i, s.cases.len()))?;
            legend.push((Mark::Line(color(i), false), format!("MR, M = {}", c.m)));
        }
    }
    if let Some(p) = &s.me_path {
        draw_path(&mut chart, p, BLACK, true, 3)?;
        legend.push((Mark::Line(BLACK, true), "ME (any M)".into()));
    }
    draw_legend(&side, &legend, true)
}

fn draw_paths<DB: DrawingBackend>(
    s: &PaperStudy,
    j: usize,
    root: &DrawingArea<DB, Shift>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let r = s
        .cases
        .first()
        .and_then(|c| c.plans.get(j))
        .map(|p| p.0)
        .unwrap_or(0.0);
    let infeasible: Vec<String> = s
        .cases
        .iter()
        .filter(|c| c.plans.get(j).is_some_and(|p| !p.1.plan.feasible))
        .map(|c| c.m.to_string())
        .collect();
    let note = if infeasible.is_empty() {
        String::new()
    } else if infeasible.len() == s.cases.len() {
        " — INFEASIBLE for all M (dashed: best initial path)".into()
    } else {
        format!(" — infeasible for M = {} (dashed)", infeasible.join(", "))
    };
    let title = format!(
        "Final trajectories, r_min = {} Gbit/s, {}{}",
        gbps_label(r),
        world_tag(&s.world),
        note
    );
    let (main, side) = map_areas(root, &title)?;
    let mut chart = map_chart(&main, &s.world, &title)?;
    if let Some(c) = s.cases.first() {
        draw_classes(&mut chart, &s.world, &c.map)?;
    }
    draw_world(&mut chart, &s.world)?;
    let mut legend = Vec::new();
    for (i, c) in s.cases.iter().enumerate() {
        let Some((_, qp)) = c.plans.get(j) else {
            continue;
        };
        let p = &qp.plan;
        if p.waypoints.is_empty() {
            continue;
        }
        draw_path(
            &mut chart,
            &p.waypoints,
            color(i),
            !p.feasible,
            path_width(i, s.cases.len()),
        )?;
        let init = match p.initial {
            Some(plan::Initial::Me) => "from ME",
            Some(plan::Initial::Mr) => "from MR",
            None => "infeasible",
        };
        legend.push((
            Mark::Line(color(i), !p.feasible),
            format!("M = {} ({init}), {:.0} J", c.m, p.energy_j),
        ));
    }
    draw_legend(&side, &legend, true)
}

fn draw_en_it<DB: DrawingBackend>(
    s: &PaperStudy,
    root: &DrawingArea<DB, Shift>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let mut series: Vec<Series> = Vec::new();
    let n_r = s.cases.first().map_or(0, |c| c.plans.len());
    for (i, c) in s.cases.iter().enumerate() {
        for (j, (r, qp)) in c.plans.iter().enumerate() {
            if !qp.plan.feasible {
                continue;
            }
            let pts: Vec<(f64, f64)> = qp
                .plan
                .iterations
                .iter()
                .enumerate()
                .map(|(k, it)| (k as f64, it.energy_j))
                .collect();
            let init = match qp.plan.initial {
                Some(plan::Initial::Me) => "ME",
                _ => "MR",
            };
            series.push((
                format!("M = {}, r_min = {} Gbit/s ({init})", c.m, gbps_label(*r)),
                color(i),
                n_r > 1 && j % 2 == 1,
                pts,
            ));
        }
    }
    let x_max = series
        .iter()
        .map(|s| s.3.len() as f64 - 1.0)
        .fold(1.0, f64::max);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &series {
        for p in &s.3 {
            lo = lo.min(p.1);
            hi = hi.max(p.1);
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1.0);
    let infeasible = if series.is_empty() {
        " (no feasible case)"
    } else {
        ""
    };
    let title = format!(
        "En_it: energy of the SCO iterates, {}{}",
        world_tag(&s.world),
        infeasible
    );
    let mut chart = xy_chart(
        root,
        title,
        0.0..x_max + 0.2,
        (lo - pad)..(hi + pad),
        "iteration j (0 = initial path)",
        "energy E_j (J)",
    )?;
    for (label, c, dashed, pts) in series {
        let style = c.stroke_width(2);
        if dashed {
            chart.draw_series(DashedLineSeries::new(pts.clone(), 8, 5, style))?;
        } else {
            chart.draw_series(LineSeries::new(pts.clone(), style))?;
        }
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))?
            .label(label)
            .legend(move |(x, y)| {
                plotters::element::DashedPathElement::new(
                    vec![(x, y), (x + 22, y)],
                    if dashed { 5 } else { 22 },
                    if dashed { 3 } else { 1 },
                    c.stroke_width(2),
                )
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()?;
    Ok(())
}

/// The distinct M of the rows, sorted.
/// An x–y chart in the study's style: caption, margins, label areas, a light mesh and the
/// axis descriptions (with units).
fn xy_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    title: String,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    x_desc: &str,
    y_desc: &str,
) -> anyhow::Result<Chart<'a, DB>>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 17))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(62)
        .build_cartesian_2d(x, y)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .max_light_lines(0)
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()?;
    Ok(chart)
}

fn ms_of(rows: &[SweepRow]) -> Vec<usize> {
    let mut ms: Vec<usize> = rows.iter().map(|r| r.irs_elements).collect();
    ms.sort_unstable();
    ms.dedup();
    ms
}

fn range_of(v: impl Iterator<Item = f64>, pad_frac: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * pad_frac).max(1e-3 * hi.abs().max(1.0));
    (lo - pad, hi + pad)
}

fn draw_energy<DB: DrawingBackend>(
    rows: &[SweepRow],
    world: &str,
    root: &DrawingArea<DB, Shift>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let ran: Vec<&SweepRow> = rows
        .iter()
        .filter(|r| r.energy_realised_j.is_some())
        .collect();
    let (lo, hi) = range_of(
        ran.iter()
            .flat_map(|r| [r.energy_planned_j, r.energy_realised_j.unwrap_or(0.0)]),
        0.05,
    );
    let title = format!(
        "Planned vs realised energy, world \"{world}\", {} episodes (r_min ∈ {{{}}} Gbit/s){}",
        ran.len(),
        rmins_of(rows),
        qos_tag(rows)
    );
    let mut chart = xy_chart(
        root,
        title,
        lo..hi,
        lo..hi,
        "planned energy, eq. en_mot (J)",
        "realised energy ∫V·i dt (J)",
    )?;
    chart
        .draw_series(LineSeries::new(
            vec![(lo, lo), (hi, hi)],
            BLACK.stroke_width(1),
        ))?
        .label("realised = planned")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    for (i, m) in ms_of(rows).into_iter().enumerate() {
        let c = color(i);
        let pts: Vec<(f64, f64)> = ran
            .iter()
            .filter(|r| r.irs_elements == m)
            .filter_map(|r| r.energy_realised_j.map(|e| (r.energy_planned_j, e)))
            .collect();
        if pts.is_empty() {
            continue;
        }
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))?
            .label(format!("M = {m}"))
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()?;
    Ok(())
}

/// `, QoS <mode>` of the rows (the paper's `model` when the sweep did not record one).
fn qos_tag(rows: &[SweepRow]) -> String {
    let q = rows
        .first()
        .and_then(|r| r.qos.clone())
        .unwrap_or_else(|| "model".into());
    format!(", QoS {q}")
}

fn rmins_of(rows: &[SweepRow]) -> String {
    let mut r: Vec<f64> = rows.iter().map(|r| r.rate_min_gbps).collect();
    r.sort_by(f64::total_cmp);
    r.dedup();
    r.iter()
        .map(|x| gbps_label(*x))
        .collect::<Vec<_>>()
        .join(", ")
}

fn draw_rate<DB: DrawingBackend>(
    rows: &[SweepRow],
    world: &str,
    root: &DrawingArea<DB, Shift>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let ms = ms_of(rows);
    let (rlo, rhi) = range_of(rows.iter().map(|r| r.rate_min_gbps), 0.15);
    let (ylo, yhi) = range_of(
        rows.iter()
            .filter_map(|r| r.avg_rate_bps_realised.map(|x| x / 1e9))
            .chain(rows.iter().map(|r| r.rate_min_gbps)),
        0.08,
    );
    let seeds = {
        let mut s: Vec<u64> = rows.iter().map(|r| r.seed).collect();
        s.sort_unstable();
        s.dedup();
        s.len()
    };
    let title = format!(
        "Realised average rate vs r_min, world \"{world}\", {seeds} seeds per (M, r_min){}",
        qos_tag(rows)
    );
    let mut chart = xy_chart(
        root,
        title,
        rlo..rhi,
        ylo..yhi,
        "r_min (Gbit/s)",
        "realised average rate (Gbit/s)",
    )?;
    let lo = rlo.max(ylo);
    let hi = rhi.min(yhi);
    chart
        .draw_series(LineSeries::new(
            vec![(lo, lo), (hi, hi)],
            BLACK.stroke_width(2),
        ))?
        .label("realised = r_min")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    let span = rhi - rlo;
    let step = span * 0.025;
    let nm = ms.len() as f64;
    for (i, &m) in ms.iter().enumerate() {
        let c = color(i);
        let dx = (i as f64 - 0.5 * (nm - 1.0)) * step;
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.irs_elements == m)
            .filter_map(|r| {
                r.avg_rate_bps_realised
                    .map(|x| (r.rate_min_gbps + dx, x / 1e9))
            })
            .collect();
        if pts.is_empty() {
            continue;
        }
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.mix(0.6).filled())))?
            .label(format!("M = {m} (one dot per seed)"))
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
        // Mean over seeds per r_min.
        let mut means = Vec::new();
        for cs in cell_stats(rows).iter().filter(|cs| cs.irs_elements == m) {
            if let Some(v) = cs.rate_realised_mean_gbps {
                means.push((cs.rate_min_gbps + dx, v));
            }
        }
        chart.draw_series(
            means
                .iter()
                .map(|&p| Rectangle::new([p, p], c.stroke_width(1))),
        )?;
        chart.draw_series(means.iter().map(|&(x, y)| {
            PathElement::new(
                vec![(x - step * 0.45, y), (x + step * 0.45, y)],
                c.stroke_width(3),
            )
        }))?;
    }
    // Infeasible (M, r_min) have no episode: say so in the plot.
    let skipped = rows
        .iter()
        .filter(|r| r.avg_rate_bps_realised.is_none())
        .count();
    if skipped > 0 {
        chart.draw_series(std::iter::once(Text::new(
            format!("{skipped} infeasible combinations: no episode (not shown); bars: seed means"),
            (rlo + 0.02 * span, ylo + 0.04 * (yhi - ylo)),
            ("sans-serif", 13).into_font(),
        )))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()?;
    Ok(())
}

fn draw_frontier<DB: DrawingBackend>(
    rows: &[SweepRow],
    world: &str,
    confidence: f64,
    root: &DrawingArea<DB, Shift>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let f = frontier(rows, confidence);
    let n = f.len().max(1) as f64;
    let (rlo, rhi) = range_of(rows.iter().map(|r| r.rate_min_gbps), 0.1);
    let title = format!(
        "QoS frontier, world \"{world}\", swept r_min ∈ {{{}}} Gbit/s{}",
        rmins_of(rows),
        qos_tag(rows)
    );
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 17))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(62)
        .build_cartesian_2d(-0.5..n - 0.5, (rlo.min(0.0))..rhi)?;
    let labels: Vec<String> = f.iter().map(|p| p.irs_elements.to_string()).collect();
    chart
        .configure_mesh()
        .x_desc("IRS elements M")
        .y_desc("largest r_min (Gbit/s)")
        .x_labels(f.len().max(2))
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < labels.len() {
                labels[i as usize].clone()
            } else {
                String::new()
            }
        })
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .max_light_lines(0)
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()?;
    let blue = RGBColor(30, 90, 200);
    let red = RGBColor(200, 30, 30);
    let feas: Vec<(f64, f64)> = f
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.feasible_max_gbps.map(|r| (i as f64, r)))
        .collect();
    let met: Vec<(f64, f64)> = f
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.met_max_gbps.map(|r| (i as f64, r)))
        .collect();
    chart.draw_series(LineSeries::new(feas.clone(), blue.stroke_width(2)))?;
    chart
        .draw_series(feas.iter().map(|&p| Circle::new(p, 6, blue.filled())))?
        .label("largest r_min feasible by the fitted model")
        .legend(move |(x, y)| Circle::new((x + 10, y), 5, blue.filled()));
    chart.draw_series(DashedLineSeries::new(
        met.clone(),
        8,
        5,
        red.stroke_width(2),
    ))?;
    chart
        .draw_series(met.iter().map(|&p| TriangleMarker::new(p, 7, red.filled())))?
        .label(format!(
            "largest r_min met in ≥ {:.0}% of the seeds (closed loop)",
            100.0 * confidence
        ))
        .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 6, red.filled()));
    let none: Vec<String> = f
        .iter()
        .filter(|p| p.met_max_gbps.is_none())
        .map(|p| p.irs_elements.to_string())
        .collect();
    if !none.is_empty() {
        chart.draw_series(std::iter::once(Text::new(
            format!("no swept r_min met for M = {}", none.join(", ")),
            (-0.4, rlo.min(0.0) + 0.05 * (rhi - rlo.min(0.0))),
            ("sans-serif", 13).into_font(),
        )))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()?;
    Ok(())
}

fn draw_radio_map<DB: DrawingBackend>(
    world: &World,
    map: &RadioMap,
    root: &DrawingArea<DB, Shift>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let db: Vec<f64> = map.snr_mean.iter().map(|&s| linear_to_db(s)).collect();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (v, f) in db.iter().zip(&map.free) {
        if *f && v.is_finite() {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
    }
    if !(lo.is_finite() && hi.is_finite()) || hi - lo < 1e-9 {
        (lo, hi) = (0.0, 1.0);
    }
    let levels = 20.0;
    let quant = |t: f64| ((t * levels).floor().min(levels - 1.0) + 0.5) / levels;
    let title = format!(
        "Radio map: mean SNR* (dB) with LOS shading, {}, M = {}",
        world_tag(world),
        map.irs_elements
    );
    let (main, side) = map_areas(root, &title)?;
    let mut chart = map_chart(&main, world, &title)?;
    let f = |q: Vec2| match map.index_of(q) {
        Some(i) => cell_color(quant((db[i] - lo) / (hi - lo)), map.class[i]),
        None => WHITE,
    };
    draw_cells(&mut chart, world, 0.5, &f)?;
    draw_world(&mut chart, world)?;
    // Legend: class tints at a bright SNR, then a stepped colour bar.
    let entries = vec![
        (
            Mark::Patch(cell_color(0.8, LosClass::Los)),
            "LOS to AP and IRS".to_string(),
        ),
        (
            Mark::Patch(cell_color(0.8, LosClass::NlosAp)),
            "NLOS to AP".to_string(),
        ),
        (
            Mark::Patch(cell_color(0.8, LosClass::NlosIrs)),
            "NLOS to IRS".to_string(),
        ),
        (
            Mark::Patch(cell_color(0.8, LosClass::NlosBoth)),
            "NLOS to both".to_string(),
        ),
    ];
    draw_legend(&side, &entries, false)?;
    let (_, h) = side.dim_in_pixel();
    let bar = side.margin(220, 30, 60, 110);
    let mut cb = ChartBuilder::on(&bar)
        .caption("mean SNR* (dB), LOS", ("sans-serif", 13))
        .y_label_area_size(44)
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .label_style(("sans-serif", 12))
        .draw()?;
    let _ = h;
    let steps = levels as usize;
    cb.draw_series((0..steps).map(|k| {
        let a = lo + (hi - lo) * k as f64 / steps as f64;
        let b = lo + (hi - lo) * (k + 1) as f64 / steps as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            cell_color((k as f64 + 0.5) / steps as f64, LosClass::Los).filled(),
        )
    }))?;
    Ok(())
}

/// Writes the paper's figures of `study` to `dir`: `init`, one `path<r>` per r_min (`path2`,
/// `path2_5`), `en_it`, and `radio_map` (the map of the largest M), each `.png` and `.svg`.
/// Returns the files written.
pub fn write_paper_figures(study: &PaperStudy, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let size = map_size(&study.world);
    let mut out = save(&Fig::Init(study), dir, "init", size)?;
    let n_r = study.cases.first().map_or(0, |c| c.plans.len());
    for j in 0..n_r {
        let r = study.cases[0].plans[j].0;
        out.extend(save(&Fig::Paths(study, j), dir, &path_stem(r), size)?);
    }
    out.extend(save(&Fig::EnIt(study), dir, "en_it", (1000, 620))?);
    if let Some(c) = study.cases.iter().max_by_key(|c| c.m) {
        out.extend(save(&Fig::Map(&c.world, &c.map), dir, "radio_map", size)?);
    }
    Ok(out)
}

/// Writes the figures drawn from a sweep's rows to `dir`: `energy_planned_realised`,
/// `rate_vs_rmin`, `qos_frontier` (with the `confidence` level, e.g. 0.95). Returns the files.
pub fn write_sweep_figures(
    rows: &[SweepRow],
    world: &str,
    confidence: f64,
    dir: &Path,
) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = save(
        &Fig::Energy(rows, world),
        dir,
        "energy_planned_realised",
        (1000, 700),
    )?;
    out.extend(save(
        &Fig::Rate(rows, world),
        dir,
        "rate_vs_rmin",
        (1000, 700),
    )?);
    out.extend(save(
        &Fig::Frontier(rows, world, confidence),
        dir,
        "qos_frontier",
        (1000, 620),
    )?);
    Ok(out)
}

/// Mean exact-map rate along a path for a world (used in summaries): the paper's average of
/// B·log2(1 + E[SNR*]) at the waypoints (bit/s).
pub fn map_rate_bps(world: &World, waypoints: &[Vec2]) -> f64 {
    let env = RadioEnv::new(world);
    let r: Vec<f64> = waypoints
        .iter()
        .map(|&q| env.mean_map_rate_bps(q))
        .collect();
    crate::radio::paper_average_rate_bps(&r)
}

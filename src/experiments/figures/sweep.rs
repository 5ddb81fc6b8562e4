//! The figures drawn from a sweep's results: planned vs realised energy, realised rate vs
//! r_min, the QoS frontier.
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{color, gbps_label, xy_chart, Chart, DrawResult};
use crate::experiments::stats::{cell_stats, frontier};
use crate::pipeline::EpisodeSummary;

/// The distinct M of the rows, sorted.
pub(super) fn irs_sizes_of(rows: &[EpisodeSummary]) -> Vec<usize> {
    let mut ms: Vec<usize> = rows.iter().map(|r| r.setup.irs_elements).collect();
    ms.sort_unstable();
    ms.dedup();
    ms
}

/// The span [lo, hi] of the values widened on each side by `pad_frac` of its width, at least
/// by 1e-3 · max(|hi|, 1) (so that one value still spans something); (0, 1) for no value.
pub(super) fn range_of(v: impl Iterator<Item = f64>, pad_frac: f64) -> (f64, f64) {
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

pub(super) fn draw_energy<DB: DrawingBackend>(
    rows: &[EpisodeSummary],
    world: &str,
    root: &DrawingArea<DB, Shift>,
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    let ran: Vec<&EpisodeSummary> = rows
        .iter()
        .filter(|r| r.energy.energy_realised_j.is_some())
        .collect();
    let (lo, hi) = range_of(
        ran.iter().flat_map(|r| {
            [
                r.energy_planned_j,
                r.energy.energy_realised_j.unwrap_or(0.0),
            ]
        }),
        0.05,
    );
    let title = format!(
        "Planned vs realised energy, world \"{world}\", {} episodes (r_min ∈ {{{}}} Gbit/s){}",
        ran.len(),
        rate_mins_label(rows),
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
    for (i, m) in irs_sizes_of(rows).into_iter().enumerate() {
        let c = color(i);
        let pts: Vec<(f64, f64)> = ran
            .iter()
            .filter(|r| r.setup.irs_elements == m)
            .filter_map(|r| r.energy.energy_realised_j.map(|e| (r.energy_planned_j, e)))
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
pub(super) fn qos_tag(rows: &[EpisodeSummary]) -> String {
    let q = rows.first().map_or("model", |r| r.setup.qos.as_str());
    format!(", QoS {q}")
}

/// The distinct r_min of the rows, sorted, as a comma-separated label (Gbit/s).
pub(super) fn rate_mins_label(rows: &[EpisodeSummary]) -> String {
    let mut r: Vec<f64> = rows.iter().map(|r| r.setup.rate_min_gbps).collect();
    r.sort_by(f64::total_cmp);
    r.dedup();
    r.iter()
        .map(|x| gbps_label(*x))
        .collect::<Vec<_>>()
        .join(", ")
}

pub(super) fn draw_rate<DB: DrawingBackend>(
    rows: &[EpisodeSummary],
    world: &str,
    root: &DrawingArea<DB, Shift>,
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    let ms = irs_sizes_of(rows);
    let (rlo, rhi) = range_of(rows.iter().map(|r| r.setup.rate_min_gbps), 0.15);
    let (ylo, yhi) = range_of(
        rows.iter()
            .filter_map(|r| r.radio.avg_rate_bps_realised.map(|x| x / 1e9))
            .chain(rows.iter().map(|r| r.setup.rate_min_gbps)),
        0.08,
    );
    let seeds = {
        let mut s: Vec<u64> = rows.iter().map(|r| r.setup.seed).collect();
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
        let dx = (i as f64 - 0.5 * (nm - 1.0)) * step;
        draw_rate_of_m(&mut chart, rows, m, color(i), dx, step)?;
    }
    // Infeasible (M, r_min) have no episode: say so in the plot.
    let skipped = rows
        .iter()
        .filter(|r| r.radio.avg_rate_bps_realised.is_none())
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

/// The realised-rate figure's series of one M: a dot per seed and a bar at the seeds' mean,
/// shifted by `dx` (Gbit/s) so that the M sit side by side; `step` is the bars' spacing.
fn draw_rate_of_m<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    rows: &[EpisodeSummary],
    m: usize,
    c: RGBColor,
    dx: f64,
    step: f64,
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.setup.irs_elements == m)
        .filter_map(|r| {
            r.radio
                .avg_rate_bps_realised
                .map(|x| (r.setup.rate_min_gbps + dx, x / 1e9))
        })
        .collect();
    if pts.is_empty() {
        return Ok(());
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
    Ok(())
}

pub(super) fn draw_frontier<DB: DrawingBackend>(
    rows: &[EpisodeSummary],
    world: &str,
    confidence: f64,
    root: &DrawingArea<DB, Shift>,
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    let f = frontier(rows, confidence);
    let n = f.len().max(1) as f64;
    let (rlo, rhi) = range_of(rows.iter().map(|r| r.setup.rate_min_gbps), 0.1);
    let title = format!(
        "QoS frontier, world \"{world}\", swept r_min ∈ {{{}}} Gbit/s{}",
        rate_mins_label(rows),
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
            "largest r_min met with P ≥ {:.0}% (95% Clopper–Pearson lower bound over the seeds, closed loop)",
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

//! The paper's figures: Init (ME and MR initial paths), Path (the plans per M at one r_min),
//! En_it (energy per SCO iteration).
use plotters::coord::Shift;
use plotters::prelude::*;

use super::map::{
    draw_classes, draw_legend, draw_path, draw_world, map_areas, map_chart, path_width,
};
use super::{color, gbps_label, world_tag, xy_chart, DrawResult, Mark, Series};
use crate::experiments::paper::PaperStudy;

pub(super) fn draw_init<DB: DrawingBackend>(
    s: &PaperStudy,
    root: &DrawingArea<DB, Shift>,
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    let title = format!(
        "Init: ME and MR initial paths for M ∈ {{{}}}, {}",
        s.cases
            .iter()
            .map(|c| c.irs_elements.to_string())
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
            legend.push((
                Mark::Line(color(i), false),
                format!("MR, M = {}", c.irs_elements),
            ));
        }
    }
    if let Some(p) = &s.me_path {
        draw_path(&mut chart, p, BLACK, true, 3)?;
        legend.push((Mark::Line(BLACK, true), "ME (any M)".into()));
    }
    draw_legend(&side, &legend, true)
}

pub(super) fn draw_paths<DB: DrawingBackend>(
    s: &PaperStudy,
    j: usize,
    root: &DrawingArea<DB, Shift>,
) -> DrawResult<()>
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
        .filter(|c| c.plans.get(j).is_some_and(|p| !p.1.plan.feasible()))
        .map(|c| c.irs_elements.to_string())
        .collect();
    let note = if infeasible.is_empty() {
        String::new()
    } else {
        // "INFEASIBLE" only where the rate certificate proves it.
        let certified = s.cases.iter().all(|c| {
            c.plans.get(j).is_none_or(|p| {
                p.1.plan.feasible() || p.1.plan.status == crate::plan::PlanStatus::Infeasible
            })
        });
        let what = if certified {
            "INFEASIBLE (certified)"
        } else {
            "no plan meets r_min"
        };
        if infeasible.len() == s.cases.len() {
            format!(" — {what} for all M (dashed: best path found)")
        } else {
            format!(" — {what} for M = {} (dashed)", infeasible.join(", "))
        }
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
            !p.feasible(),
            path_width(i, s.cases.len()),
        )?;
        let init = p.initial.map_or_else(
            || p.status.name().replace('_', " "),
            |i| format!("from {}", i.name()),
        );
        legend.push((
            Mark::Line(color(i), !p.feasible()),
            format!("M = {} ({init}), {:.0} J", c.irs_elements, p.energy_j),
        ));
    }
    draw_legend(&side, &legend, true)
}

pub(super) fn draw_en_it<DB: DrawingBackend>(
    s: &PaperStudy,
    root: &DrawingArea<DB, Shift>,
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    let mut series: Vec<Series> = Vec::new();
    let n_r = s.cases.first().map_or(0, |c| c.plans.len());
    for (i, c) in s.cases.iter().enumerate() {
        for (j, (r, qp)) in c.plans.iter().enumerate() {
            if !qp.plan.feasible() {
                continue;
            }
            let pts: Vec<(f64, f64)> = qp
                .plan
                .iterations
                .iter()
                .enumerate()
                .map(|(k, it)| (k as f64, it.energy_j))
                .collect();
            let init = qp.plan.initial.map_or("none", |i| i.name());
            series.push((
                format!(
                    "M = {}, r_min = {} Gbit/s ({init})",
                    c.irs_elements,
                    gbps_label(*r)
                ),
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

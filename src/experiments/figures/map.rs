//! The one map-drawing module: the room in metres, radio-map cells (grey scale of the mean SNR
//! in dB, tinted by LOS class in the paper's colours: yellow NLOS to the AP, blue NLOS to the
//! IRS, green NLOS to both, untinted LOS to both), obstacles, AP, IRS, start and goal, paths,
//! the obstacles' shadows (`irsbot plan --png`: translucent, yellow for the AP, blue for the
//! IRS), and the legend panel with a colour bar.
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{world_tag, Chart, DrawResult, Mark, PathOverlay};
use crate::geometry::shadow::shadows_of;
use crate::geometry::{Vec2, Vec3};
use crate::radio::LosClass;
use crate::radiomap::RadioMap;
use crate::world::{linear_to_db, World};

/// The tint of each LOS class (paper's colours), in [`LosClass::ALL`] order; `None` is
/// untinted.
pub const CLASS_TINT: [Option<(u8, u8, u8)>; 4] = [
    None,
    Some(LosClass::NlosAp.rgb()),
    Some(LosClass::NlosIrs.rgb()),
    Some(LosClass::NlosBoth.rgb()),
];

/// Strength of the class tint over the grey scale (0: none, 1: flat colour).
const TINT_ALPHA: f64 = 0.45;

/// The colour of one map cell: grey level from the SNR (`t` ∈ [0, 1]), tinted by its class.
pub fn cell_color(t: f64, class: LosClass) -> RGBColor {
    let g = 35.0 + 215.0 * t.clamp(0.0, 1.0);
    let (r, gg, b) = match CLASS_TINT[class as usize] {
        None => (g, g, g),
        Some((tr, tg, tb)) => {
            let mix = |c: u8| (1.0 - TINT_ALPHA) * g + TINT_ALPHA * (c as f64) * (0.35 + 0.65 * t);
            (mix(tr), mix(tg), mix(tb))
        }
    };
    RGBColor(r as u8, gg as u8, b as u8)
}

/// Size of a map figure: the plot keeps the room's aspect ratio, a legend panel on the right.
pub(super) fn map_size(world: &World) -> (u32, u32) {
    let plot_w = 640.0;
    let plot_h = (plot_w * world.room_m[1] / world.room_m[0]).clamp(200.0, 1000.0);
    (plot_w as u32 + 310, plot_h as u32 + 100)
}

/// The chart of a map figure (room axes in metres) and the legend panel.
pub(super) fn map_areas<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
) -> DrawResult<(DrawingArea<DB, Shift>, DrawingArea<DB, Shift>)>
where
    DB::ErrorType: 'static,
{
    let titled = root.titled(title, ("sans-serif", 16))?;
    let (w, _) = titled.dim_in_pixel();
    Ok(titled.split_horizontally(w - 250))
}

pub(super) fn map_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    world: &World,
    title: &str,
) -> DrawResult<Chart<'a, DB>>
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
pub(super) fn light_tint(class: LosClass) -> RGBColor {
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
pub(super) fn draw_cells<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    world: &World,
    cell_m: f64,
    color_of: &dyn Fn(Vec2) -> RGBColor,
) -> DrawResult<()>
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
pub(super) fn draw_classes<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    world: &World,
    map: &RadioMap,
) -> DrawResult<()>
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

/// Opacity of a drawn shadow.
const SHADOW_ALPHA: f64 = 0.3;

/// The shadow colour of each site (AP, IRS): the colour of its NLOS class.
pub const SHADOW_RGB: [(u8, u8, u8); 2] = [LosClass::NlosAp.rgb(), LosClass::NlosIrs.rgb()];

/// A shadow's translucent fill as it looks over white (the legend patch).
pub fn shadow_patch((r, g, b): (u8, u8, u8)) -> RGBColor {
    let l = |c: u8| (255.0 - SHADOW_ALPHA * (255.0 - c as f64)).round() as u8;
    RGBColor(l(r), l(g), l(b))
}

/// The shadows of every obstacle for the AP and for the IRS (DESIGN §6.2; robot antenna
/// height), clipped to the room: translucent fills with a 1 px outline in the site's NLOS
/// colour ([`SHADOW_RGB`]). Their legend entries, for [`draw_legend`].
pub(super) fn draw_shadows<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    world: &World,
) -> DrawResult<Vec<(Mark, String)>>
where
    DB::ErrorType: 'static,
{
    let room = Vec2::new(world.room_m[0], world.room_m[1]);
    let sites = [world.access_point.site, world.irs.site];
    for (site, (r, g, b)) in sites.iter().zip(SHADOW_RGB) {
        let c = RGBColor(r, g, b);
        let at = Vec3::new(site.position_m.x, site.position_m.y, site.height_m);
        for (_, sh) in shadows_of(&world.obstacles, at, world.robot.antenna_height_m) {
            let poly = sh.boundary_polygon(Vec2::zeros(), room, 144);
            if poly.len() < 3 {
                continue;
            }
            let pts: Vec<(f64, f64)> = poly.iter().map(|p| (p.x, p.y)).collect();
            chart.draw_series(std::iter::once(Polygon::new(
                pts.clone(),
                c.mix(SHADOW_ALPHA).filled(),
            )))?;
            let mut closed = pts;
            closed.push(closed[0]);
            chart.draw_series(std::iter::once(PathElement::new(closed, c.stroke_width(1))))?;
        }
    }
    Ok(vec![
        (
            Mark::Patch(shadow_patch(SHADOW_RGB[0])),
            "shadow of the AP".to_string(),
        ),
        (
            Mark::Patch(shadow_patch(SHADOW_RGB[1])),
            "shadow of the IRS".to_string(),
        ),
    ])
}

/// Obstacles (filled outline), AP, IRS, start and goal with text labels.
pub(super) fn draw_world<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    world: &World,
) -> DrawResult<()>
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
pub(super) fn path_width(i: usize, n: usize) -> u32 {
    (2 + 4 * (n.saturating_sub(1 + i))) as u32
}

pub(super) fn draw_path<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    points: &[Vec2],
    color: RGBColor,
    dashed: bool,
    width: u32,
) -> DrawResult<()>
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
pub(super) fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(Mark, String)],
    with_classes: bool,
) -> DrawResult<()>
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

/// The radio map figure: cells, the shadows when `shadows`, world, `overlays` (paths with
/// legend entries) and the colour bar; `title` replaces the default caption.
pub(super) fn draw_radio_map<DB: DrawingBackend>(
    world: &World,
    map: &RadioMap,
    overlays: &[PathOverlay<'_>],
    title: Option<&str>,
    shadows: bool,
    root: &DrawingArea<DB, Shift>,
) -> DrawResult<()>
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
    let title = title.map(str::to_string).unwrap_or_else(|| {
        format!(
            "Radio map: mean SNR* (dB) with LOS shading, {}, M = {}",
            world_tag(world),
            map.irs_elements
        )
    });
    let (main, side) = map_areas(root, &title)?;
    let mut chart = map_chart(&main, world, &title)?;
    let f = |q: Vec2| match map.index_of(q) {
        Some(i) => cell_color(quant((db[i] - lo) / (hi - lo)), map.class[i]),
        None => WHITE,
    };
    draw_cells(&mut chart, world, 0.5, &f)?;
    let mut entries = if shadows {
        draw_shadows(&mut chart, world)?
    } else {
        Vec::new()
    };
    draw_world(&mut chart, world)?;
    for (i, ov) in overlays.iter().enumerate() {
        let c = RGBColor(ov.color.0, ov.color.1, ov.color.2);
        draw_path(
            &mut chart,
            ov.points,
            c,
            false,
            path_width(i, overlays.len()),
        )?;
        entries.push((Mark::Line(c, false), ov.label.to_string()));
    }
    // Legend: class tints at a bright SNR, the paths, then a stepped colour bar.
    let classes = [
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
    let paths = entries.len() as u32; // shadow and path rows
    let entries: Vec<(Mark, String)> = classes.into_iter().chain(entries).collect();
    draw_legend(&side, &entries, false)?;
    // The colour bar sits below the legend's rows (24 px each).
    let bar = side.margin(220 + 24 * paths, 30, 60, 110);
    let mut cb = ChartBuilder::on(&bar)
        .caption("mean SNR* (dB), LOS", ("sans-serif", 13))
        .y_label_area_size(44)
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .label_style(("sans-serif", 12))
        .draw()?;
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

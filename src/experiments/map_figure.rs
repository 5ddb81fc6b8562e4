//! Figures (plotters): radio maps with LOS shading, obstacles and paths.
//!
//! The map is drawn as a grey scale of the mean SNR in dB (dark = low), tinted by the LOS
//! class in the paper's colours (yellow: NLOS to the AP, blue: NLOS to the IRS, green: NLOS
//! to both; untinted: LOS to both), with the obstacle outlines, the AP, IRS, start and goal,
//! and any number of paths with a legend. PNG files are written atomically: rendered to a
//! temporary file beside the target and renamed into place.
use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::cli::CliError;
use crate::geometry::Vec2;
use crate::radio::LosClass;
use crate::radiomap::RadioMap;
use crate::world::{linear_to_db, World};

/// A path drawn over a map.
#[derive(Debug, Clone, Copy)]
pub struct PathOverlay<'a> {
    /// Legend label.
    pub label: &'a str,
    /// Waypoints (m).
    pub points: &'a [Vec2],
    /// RGB colour.
    pub color: (u8, u8, u8),
}

/// The tint of each LOS class (paper's colours), in [`LosClass::ALL`] order; `None` is
/// untinted.
pub const CLASS_TINT: [Option<(u8, u8, u8)>; 4] = [
    None,
    Some((255, 200, 0)),
    Some((40, 110, 255)),
    Some((0, 190, 70)),
];

/// Strength of the class tint over the grey scale (0: none, 1: flat colour).
const TINT_ALPHA: f64 = 0.45;

static FONT: Once = Once::new();

/// Registers the bundled DejaVu Sans as plotters' "sans-serif" (once per process).
pub(crate) fn register_font() {
    FONT.call_once(|| {
        // The bundled font is valid; if registering ever failed, text would be missing but
        // the figure would still be drawn.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../assets/DejaVuSans.ttf"),
        );
    });
}

/// The colour of one map cell: grey level from the SNR (`t` ∈ [0, 1]), tinted by its class.
pub(crate) fn cell_color(t: f64, class: LosClass) -> RGBColor {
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

/// The temporary file a figure is rendered to before it is renamed to `out`: beside it, with a
/// `.png` extension (plotters picks the encoder from the extension).
fn temp_png_path(out: &Path) -> PathBuf {
    crate::fsutil::temp_path_beside(out, ".png")
}

/// Draws `map` (mean SNR in dB, LOS-class shading), the obstacles, AP, IRS, start and goal,
/// and `overlays` to a PNG file at `out`, titled `title`. The file is written atomically; a
/// failure to write it is a [`CliError::Output`] naming `out`.
pub fn draw_map_png(
    world: &World,
    map: &RadioMap,
    overlays: &[PathOverlay<'_>],
    title: &str,
    out: &Path,
) -> anyhow::Result<()> {
    let tmp = temp_png_path(out);
    let output_error = |reason: String| CliError::Output {
        path: out.to_path_buf(),
        reason,
    };
    let rendered = render(world, map, overlays, title, &tmp);
    if let Err(e) = rendered {
        let _ = std::fs::remove_file(&tmp);
        return Err(output_error(format!("{e:#}")).into());
    }
    std::fs::rename(&tmp, out).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        output_error(e.to_string())
    })?;
    Ok(())
}

/// Renders the figure to `path` (a `.png` name).
fn render(
    world: &World,
    map: &RadioMap,
    overlays: &[PathOverlay<'_>],
    title: &str,
    path: &Path,
) -> anyhow::Result<()> {
    register_font();
    let (w_m, h_m) = (world.room_m[0], world.room_m[1]);
    // Plot area about 1000 px wide, keeping the room's aspect ratio.
    let plot_w = 1000u32;
    let plot_h = ((plot_w as f64) * h_m / w_m).round().clamp(200.0, 1400.0) as u32;
    let (width, height) = (plot_w + 330, plot_h + 140);
    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let (main, side) = root.split_horizontally(width - 150);

    // SNR range (dB) over the free cells, for the grey scale.
    let db: Vec<f64> = map.snr_mean.iter().map(|&s| linear_to_db(s)).collect();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (v, f) in db.iter().zip(&map.free) {
        if *f && v.is_finite() {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = (0.0, 1.0);
    }
    if hi - lo < 1e-9 {
        hi = lo + 1.0;
    }

    let mut chart = ChartBuilder::on(&main)
        .caption(title, ("sans-serif", 26))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..w_m, 0.0..h_m)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .draw()?;

    // Cells.
    let r = map.resolution_m;
    chart.draw_series((0..map.len()).map(|i| {
        let c = map.cell_center(i);
        let t = (db[i] - lo) / (hi - lo);
        Rectangle::new(
            [
                (c.x - 0.5 * r, c.y - 0.5 * r),
                ((c.x + 0.5 * r).min(w_m), (c.y + 0.5 * r).min(h_m)),
            ],
            cell_color(t, map.class[i]).filled(),
        )
    }))?;

    // Obstacles: light fill and outline.
    for o in &world.obstacles {
        let pts: Vec<(f64, f64)> = (0..=96)
            .map(|k| {
                let p = o.boundary_point(std::f64::consts::TAU * k as f64 / 96.0);
                (p.x, p.y)
            })
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(
            pts.clone(),
            RGBColor(200, 200, 200).mix(0.55).filled(),
        )))?;
        chart.draw_series(std::iter::once(PathElement::new(
            pts,
            BLACK.stroke_width(2),
        )))?;
    }

    // LOS class legend entries.
    for (class, name) in [
        (LosClass::NlosAp, "NLOS to AP"),
        (LosClass::NlosIrs, "NLOS to IRS"),
        (LosClass::NlosBoth, "NLOS to both"),
    ] {
        let c = cell_color(0.8, class);
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
            .label(name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 16, y + 6)], c.filled()));
    }

    // Paths.
    for ov in overlays {
        let color = RGBColor(ov.color.0, ov.color.1, ov.color.2);
        let pts: Vec<(f64, f64)> = ov.points.iter().map(|p| (p.x, p.y)).collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(3)))?
            .label(ov.label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], color.stroke_width(3)));
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
    }

    // Sites.
    let ap = world.access_point.site.position_m;
    let irs = world.irs.site.position_m;
    let (start, goal) = (world.robot.start_m, world.robot.goal_m);
    let label_style = ("sans-serif", 18).into_font().color(&BLACK);
    let red = RGBColor(220, 20, 20);
    let magenta = RGBColor(200, 0, 200);
    chart
        .draw_series(std::iter::once(TriangleMarker::new(
            (ap.x, ap.y),
            11,
            red.filled(),
        )))?
        .label("AP")
        .legend(move |(x, y)| TriangleMarker::new((x + 8, y), 7, red.filled()));
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(irs.x - 0.7, irs.y), (irs.x + 0.7, irs.y + 0.6)],
            magenta.filled(),
        )))?
        .label("IRS")
        .legend(move |(x, y)| Rectangle::new([(x + 2, y - 4), (x + 14, y + 4)], magenta.filled()));
    let green = RGBColor(0, 150, 0);
    chart
        .draw_series(std::iter::once(Circle::new(
            (start.x, start.y),
            8,
            green.filled(),
        )))?
        .label("start")
        .legend(move |(x, y)| Circle::new((x + 8, y), 6, green.filled()));
    chart
        .draw_series(std::iter::once(Cross::new(
            (goal.x, goal.y),
            9,
            red.stroke_width(4),
        )))?
        .label("goal")
        .legend(move |(x, y)| Cross::new((x + 8, y), 6, red.stroke_width(3)));
    for (p, text, dx, dy) in [
        (ap, "AP", 0.8, -1.6),
        (irs, "IRS", 0.9, 0.8),
        (start, "start", -1.0, 1.0),
        (goal, "goal", -1.0, 1.0),
    ] {
        let x = (p.x + dx).clamp(0.0, w_m - 2.5);
        let y = (p.y + dy).clamp(0.8, h_m);
        chart.draw_series(std::iter::once(Text::new(
            text.to_string(),
            (x, y),
            label_style.clone(),
        )))?;
    }

    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()?;

    // Colour bar: grey scale of the mean SNR (dB) over the free cells.
    let bar = side.margin(60, 60, 20, 40);
    let mut cb = ChartBuilder::on(&bar)
        .caption("mean SNR (dB)", ("sans-serif", 16))
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .label_style(("sans-serif", 14))
        .draw()?;
    let steps = 200;
    cb.draw_series((0..steps).map(|k| {
        let a = lo + (hi - lo) * k as f64 / steps as f64;
        let b = lo + (hi - lo) * (k + 1) as f64 / steps as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            cell_color(k as f64 / (steps - 1) as f64, LosClass::Los).filled(),
        )
    }))?;
    root.present()?;
    Ok(())
}

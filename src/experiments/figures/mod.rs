//! Figures (plotters), PNG and SVG: the paper's (Init, Path2, Path2_5, En_it, the radio map),
//! the sweep's (planned vs realised energy, realised rate vs r_min, the QoS frontier) and the
//! map of `irsbot plan --png` / `radiomap --png`. Every map is drawn by [`map`], the one
//! map-drawing module. Files are written atomically (temporary file beside the target,
//! renamed); nothing here prints.
use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use super::paper::PaperStudy;
use crate::geometry::Vec2;
use crate::pipeline::EpisodeSummary;
use crate::radiomap::RadioMap;
use crate::world::World;

pub mod map;
mod paper;
mod sweep;

pub use map::{cell_color, CLASS_TINT};

/// A figure that could not be written: its file and why. Nothing is left under its name.
#[derive(Debug, thiserror::Error)]
#[error("{}: cannot write: {reason}", path.display())]
pub struct FigureError {
    /// The figure's file.
    pub path: PathBuf,
    /// Why.
    pub reason: String,
}

/// A drawing failure of plotters' backends (any of them), as text.
#[derive(Debug)]
pub struct DrawError(String);

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for DrawError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        DrawError(e.to_string())
    }
}

impl From<std::io::Error> for DrawError {
    fn from(e: std::io::Error) -> Self {
        DrawError(e.to_string())
    }
}

impl From<png::EncodingError> for DrawError {
    fn from(e: png::EncodingError) -> Self {
        DrawError(e.to_string())
    }
}

/// The result of a drawing step.
type DrawResult<T = ()> = Result<T, DrawError>;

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

static FONT: Once = Once::new();

/// Registers the bundled DejaVu Sans as plotters' "sans-serif" (once per process).
fn register_font() {
    FONT.call_once(|| {
        // The bundled font is valid; if registering ever failed, text would be missing but
        // the figure would still be drawn.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../../../assets/DejaVuSans.ttf"),
        );
    });
}

/// Renders with `render` to a temporary file beside `out` and renames it into place; on any
/// failure the temporary file is removed and the error names `out`.
fn write_atomically(
    out: &Path,
    ext: &str,
    render: impl FnOnce(&Path) -> DrawResult,
) -> Result<(), FigureError> {
    let tmp = crate::fsutil::temp_path_beside(out, &format!(".{ext}"));
    let err = |reason: String| FigureError {
        path: out.to_path_buf(),
        reason,
    };
    if let Err(DrawError(e)) = render(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(err(e));
    }
    std::fs::rename(&tmp, out).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        err(e.to_string())
    })
}

/// Renders `fig` to memory and encodes it as PNG at `out` with the best deflate level and
/// adaptive filters (about half the size of plotters' default encoding; the `png` crate, so
/// plotters' own `image`-based encoder is not needed).
fn save_png(fig: &Figure<'_>, out: &Path, size: (u32, u32)) -> Result<(), FigureError> {
    register_font();
    write_atomically(out, "png", |tmp| {
        let mut buf = vec![0u8; size.0 as usize * size.1 as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
            draw(fig, &root)?;
            root.present()?;
        }
        let file = std::io::BufWriter::new(std::fs::File::create(tmp)?);
        let mut enc = png::Encoder::new(file, size.0, size.1);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Best);
        enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        let mut w = enc.write_header()?;
        w.write_image_data(&buf)?;
        w.finish()?;
        Ok(())
    })
}

/// Writes `fig` as `<dir>/<stem>.png` and `<dir>/<stem>.svg`.
fn save(
    fig: &Figure<'_>,
    dir: &Path,
    stem: &str,
    size: (u32, u32),
) -> Result<Vec<PathBuf>, FigureError> {
    let png = dir.join(format!("{stem}.png"));
    save_png(fig, &png, size)?;
    let svg = dir.join(format!("{stem}.svg"));
    write_atomically(&svg, "svg", |tmp| {
        let root = SVGBackend::new(tmp, size).into_drawing_area();
        draw(fig, &root)?;
        root.present()?;
        Ok(())
    })?;
    Ok(vec![png, svg])
}

/// Draws `map` (mean SNR in dB with LOS-class shading), the obstacles, AP, IRS, start and goal,
/// and `overlays` to a PNG file at `out`, titled `title` (`irsbot plan --png`,
/// `irsbot radiomap --png`). Written atomically.
pub fn draw_map_png(
    world: &World,
    map: &RadioMap,
    overlays: &[PathOverlay<'_>],
    title: &str,
    out: &Path,
) -> Result<(), FigureError> {
    map_png(world, map, overlays, title, out, false)
}

/// [`draw_map_png`] with the shadows of every obstacle for the AP and for the IRS drawn
/// beneath the paths (translucent, in the NLOS-to-AP and NLOS-to-IRS colours; DESIGN §6.2):
/// the map of `irsbot plan --png`.
pub fn draw_plan_png(
    world: &World,
    map: &RadioMap,
    overlays: &[PathOverlay<'_>],
    title: &str,
    out: &Path,
) -> Result<(), FigureError> {
    map_png(world, map, overlays, title, out, true)
}

/// The map figure as a PNG, with the shadows drawn or not.
fn map_png(
    world: &World,
    map: &RadioMap,
    overlays: &[PathOverlay<'_>],
    title: &str,
    out: &Path,
    shadows: bool,
) -> Result<(), FigureError> {
    save_png(
        &Figure::Map(world, map, overlays, Some(title), shadows),
        out,
        map::map_size(world),
    )
}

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
enum Figure<'a> {
    Init(&'a PaperStudy),
    Paths(&'a PaperStudy, usize),
    EnIt(&'a PaperStudy),
    Energy(&'a [EpisodeSummary], &'a str),
    Rate(&'a [EpisodeSummary], &'a str),
    Frontier(&'a [EpisodeSummary], &'a str, f64),
    Map(
        &'a World,
        &'a RadioMap,
        &'a [PathOverlay<'a>],
        Option<&'a str>,
        bool,
    ),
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

fn draw<DB: DrawingBackend>(fig: &Figure<'_>, root: &DrawingArea<DB, Shift>) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    match fig {
        Figure::Init(s) => paper::draw_init(s, root),
        Figure::Paths(s, j) => paper::draw_paths(s, *j, root),
        Figure::EnIt(s) => paper::draw_en_it(s, root),
        Figure::Energy(rows, w) => sweep::draw_energy(rows, w, root),
        Figure::Rate(rows, w) => sweep::draw_rate(rows, w, root),
        Figure::Frontier(rows, w, p) => sweep::draw_frontier(rows, w, *p, root),
        Figure::Map(w, m, o, t, sh) => map::draw_radio_map(w, m, o, *t, *sh, root),
    }
}

/// An x–y chart in the study's style: caption, margins, label areas, a light mesh and the
/// axis descriptions (with units).
fn xy_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    title: String,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    x_desc: &str,
    y_desc: &str,
) -> DrawResult<Chart<'a, DB>>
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

/// Writes the paper's figures of `study` to `dir`: `init`, one `path<r>` per r_min (`path2`,
/// `path2_5`), `en_it`, and `radio_map` (the map of the largest M), each `.png` and `.svg`.
/// Returns the files written.
pub fn write_paper_figures(study: &PaperStudy, dir: &Path) -> Result<Vec<PathBuf>, FigureError> {
    let size = map::map_size(&study.world);
    let mut out = save(&Figure::Init(study), dir, "init", size)?;
    let n_r = study.cases.first().map_or(0, |c| c.plans.len());
    for j in 0..n_r {
        let r = study.cases[0].plans[j].0;
        out.extend(save(&Figure::Paths(study, j), dir, &path_stem(r), size)?);
    }
    out.extend(save(&Figure::EnIt(study), dir, "en_it", (1000, 620))?);
    if let Some(c) = study.cases.iter().max_by_key(|c| c.irs_elements) {
        out.extend(save(
            &Figure::Map(&c.world, &c.map, &[], None, false),
            dir,
            "radio_map",
            size,
        )?);
    }
    Ok(out)
}

/// Writes the figures drawn from a sweep's rows to `dir`: `energy_planned_realised`,
/// `rate_vs_rmin`, `qos_frontier` (with the `confidence` level, e.g. 0.95). Returns the files.
pub fn write_sweep_figures(
    rows: &[EpisodeSummary],
    world: &str,
    confidence: f64,
    dir: &Path,
) -> Result<Vec<PathBuf>, FigureError> {
    let mut out = save(
        &Figure::Energy(rows, world),
        dir,
        "energy_planned_realised",
        (1000, 700),
    )?;
    out.extend(save(
        &Figure::Rate(rows, world),
        dir,
        "rate_vs_rmin",
        (1000, 700),
    )?);
    out.extend(save(
        &Figure::Frontier(rows, world, confidence),
        dir,
        "qos_frontier",
        (1000, 620),
    )?);
    Ok(out)
}

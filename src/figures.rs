//! Figures (plotters): radio maps with LOS shading, obstacles and paths.
use std::path::Path;

use crate::geometry::Vec2;
use crate::radiomap::RadioMap;
use crate::world::World;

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

/// Draws `map` (mean SNR in dB, LOS-class shading), the obstacles, AP, IRS, start and goal,
/// and `overlays` to a PNG file at `out`, titled `title`.
pub fn draw_map_png(
    world: &World,
    map: &RadioMap,
    overlays: &[PathOverlay<'_>],
    title: &str,
    out: &Path,
) -> anyhow::Result<()> {
    let _ = (world, map, overlays, title, out);
    anyhow::bail!("figures::draw_map_png is not implemented yet")
}

//! Radio maps: per cell of a grid over the room, the LOS class and the mean optimal SNR*
//! (exactly, by the closed-form expectation, or by Monte Carlo as in the paper).
//!
//! Cell (ix, iy) covers [ix·r, (ix+1)·r) × [iy·r, (iy+1)·r) and is evaluated at its centre;
//! cells are stored row-major, index = iy·nx + ix.

use crate::geometry::Vec2;
use crate::radio::LosClass;
use crate::world::World;

/// How a map's SNR values were obtained.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MapMethod {
    /// Closed-form E[SNR*].
    Exact,
    /// Sample mean of `realizations` fading draws per cell, seeded by `seed`.
    MonteCarlo {
        /// Draws per cell.
        realizations: usize,
        /// Seed.
        seed: u64,
    },
}

/// A radio map of one world and one number of IRS elements.
#[derive(Debug, Clone)]
pub struct RadioMap {
    /// Cell size (m).
    pub resolution_m: f64,
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// M the map was built for.
    pub irs_elements: usize,
    /// How the SNR values were obtained.
    pub method: MapMethod,
    /// LOS class per cell.
    pub class: Vec<LosClass>,
    /// Mean SNR* per cell (linear).
    pub snr_mean: Vec<f64>,
    /// Standard error of `snr_mean` per cell (Monte Carlo only).
    pub snr_std_err: Option<Vec<f64>>,
    /// True where the cell centre lies outside every obstacle footprint.
    pub free: Vec<bool>,
    /// 3D distances (d_i, d_a) from the cell centre to the IRS and the AP (m).
    pub distances_m: Vec<(f64, f64)>,
}

impl RadioMap {
    /// Centre of cell `idx` (m).
    pub fn cell_center(&self, idx: usize) -> Vec2 {
        let ix = idx % self.nx;
        let iy = idx / self.nx;
        Vec2::new(
            (ix as f64 + 0.5) * self.resolution_m,
            (iy as f64 + 0.5) * self.resolution_m,
        )
    }

    /// The cell containing `q`, if `q` is in the room.
    pub fn index_of(&self, q: Vec2) -> Option<usize> {
        if !(q.x >= 0.0 && q.y >= 0.0) {
            return None;
        }
        let ix = (q.x / self.resolution_m).floor() as usize;
        let iy = (q.y / self.resolution_m).floor() as usize;
        // A point on the far wall belongs to the last cell.
        let ix = if ix == self.nx && q.x <= self.nx as f64 * self.resolution_m + 1e-9 {
            ix - 1
        } else {
            ix
        };
        let iy = if iy == self.ny && q.y <= self.ny as f64 * self.resolution_m + 1e-9 {
            iy - 1
        } else {
            iy
        };
        (ix < self.nx && iy < self.ny).then_some(iy * self.nx + ix)
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.nx * self.ny
    }

    /// True when the map has no cells.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The exact map of `world` (with its own number of IRS elements): LOS class and closed-form
/// E[SNR*] per cell, in parallel (rayon), identical whatever the thread count.
pub fn build_exact(world: &World) -> RadioMap {
    let _ = world;
    todo!("radiomap::build_exact")
}

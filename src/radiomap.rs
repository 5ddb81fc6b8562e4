//! Radio maps: per cell of a grid over the room, the LOS class and the mean optimal SNR*
//! (exactly, by the closed-form expectation, or by Monte Carlo as in the paper).
//!
//! Cell (ix, iy) covers [ix·r, (ix+1)·r) × [iy·r, (iy+1)·r) and is evaluated at its centre;
//! cells are stored row-major, index = iy·nx + ix.

use std::sync::atomic::{AtomicUsize, Ordering};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::geometry::{EllipticCylinder, Vec2, Vec3};
use crate::radio::{FadingStats, Link, LosClass, LosState, RadioEnv};
use crate::world::World;

/// How a map's SNR values were obtained.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MapMethod {
    /// Closed-form E\[SNR*\].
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

/// The LOS test of one map, made cheap, with exactly the answers of
/// [`crate::geometry::line_of_sight`]. Per obstacle:
/// 1. a ray whose floor projection misses the (slightly enlarged) footprint AABB, or that runs
///    above the obstacle's height over the whole box, is skipped (exact: the chord lies inside
///    the box and the ray height is affine along it);
/// 2. otherwise the footprint chord is solved in closed form in the ellipse's unit-circle frame;
///    when the answer is clear by a margin (1e-7 in the unit frame and in height, far above
///    rounding), it is taken;
/// 3. only near a tangent, a chord end at the segment ends, or a chord end at the height of
///    the top, does it call the exact [`EllipticCylinder::blocks`] (parry2d's ray cast).
#[derive(Debug, Clone)]
pub struct FastLos {
    prepared: Vec<Prepared>,
}

/// One obstacle, prepared for [`FastLos`].
#[derive(Debug, Clone)]
struct Prepared {
    lo: Vec2,
    hi: Vec2,
    /// (cos ψ, sin ψ) of the yaw.
    cs: (f64, f64),
    /// (1/a, 1/b).
    inv_axes: (f64, f64),
    obstacle: EllipticCylinder,
}

/// The decision margin of [`FastLos`] (unit-frame distance and metres of height).
const FAST_LOS_MARGIN: f64 = 1e-7;

impl Prepared {
    fn to_unit(&self, x: f64, y: f64) -> (f64, f64) {
        let (c, s) = self.cs;
        let (ex, ey) = (x - self.obstacle.center.x, y - self.obstacle.center.y);
        (
            (c * ex + s * ey) * self.inv_axes.0,
            (-s * ex + c * ey) * self.inv_axes.1,
        )
    }

    /// Some(blocked) when the closed form decides by the margin, None when it is too close.
    fn decide(&self, a: Vec3, b: Vec3) -> Option<bool> {
        let h = self.obstacle.height_m;
        let horizontal = ((b.x - a.x).powi(2) + (b.y - a.y).powi(2)).sqrt();
        if horizontal < 1e-6 {
            return None;
        }
        let u0 = self.to_unit(a.x, a.y);
        let u1 = self.to_unit(b.x, b.y);
        let d = (u1.0 - u0.0, u1.1 - u0.1);
        let aa = d.0 * d.0 + d.1 * d.1;
        let bb = u0.0 * d.0 + u0.1 * d.1;
        let cc = u0.0 * u0.0 + u0.1 * u0.1 - 1.0;
        let disc = bb * bb - aa * cc;
        // min over the line of |u|² is 1 − disc/aa.
        let gap = -disc / aa;
        if gap > 4.0 * FAST_LOS_MARGIN {
            return Some(false);
        }
        if gap > -4.0 * FAST_LOS_MARGIN {
            return None;
        }
        let sq = disc.sqrt();
        let (t1, t2) = ((-bb - sq) / aa, (-bb + sq) / aa);
        let e = FAST_LOS_MARGIN / aa.sqrt();
        if t2 < -e || t1 > 1.0 + e {
            return Some(false);
        }
        if (t1 - 0.0).abs() <= e || (t1 - 1.0).abs() <= e || t2.abs() <= e || (t2 - 1.0).abs() <= e
        {
            return None;
        }
        let (ti, to) = (t1.max(0.0), t2.min(1.0));
        if (to - ti) * horizontal <= 1e-9 + 2.0 * e * horizontal {
            return None;
        }
        let dz = b.z - a.z;
        let zmin = (a.z + ti * dz).min(a.z + to * dz);
        let mz = FAST_LOS_MARGIN + dz.abs() * e;
        if zmin >= h + mz {
            Some(false)
        } else if zmin < h - mz {
            Some(true)
        } else {
            None
        }
    }
}

impl FastLos {
    /// The LOS test of `obstacles`.
    pub fn new(obstacles: &[EllipticCylinder]) -> FastLos {
        let margin = Vec2::new(1e-6, 1e-6);
        FastLos {
            prepared: obstacles
                .iter()
                .map(|o| {
                    let (lo, hi) = o.aabb();
                    let (s, c) = o.yaw_rad.sin_cos();
                    Prepared {
                        lo: lo - margin,
                        hi: hi + margin,
                        cs: (c, s),
                        inv_axes: (1.0 / o.semi_axes[0], 1.0 / o.semi_axes[1]),
                        obstacle: *o,
                    }
                })
                .collect(),
        }
    }

    /// True when no obstacle blocks the 3D segment a→b: the same answer as
    /// [`crate::geometry::line_of_sight`].
    pub fn clear(&self, a: Vec3, b: Vec3) -> bool {
        let inv = |d: f64| if d == 0.0 { f64::INFINITY } else { 1.0 / d };
        let inv = (inv(b.x - a.x), inv(b.y - a.y));
        for p in &self.prepared {
            let h = p.obstacle.height_m;
            if a.z >= h && b.z >= h {
                continue;
            }
            let Some((t0, t1)) = clip_segment_to_box(a, inv, p.lo, p.hi) else {
                continue;
            };
            let z0 = a.z + t0 * (b.z - a.z);
            let z1 = a.z + t1 * (b.z - a.z);
            if z0.min(z1) >= h {
                continue;
            }
            let blocked = match p.decide(a, b) {
                Some(v) => v,
                None => p.obstacle.blocks(a, b),
            };
            if blocked {
                return false;
            }
        }
        true
    }

    /// LOS state of a robot antenna at `r` towards the AP at `ap` and the IRS at `irs`.
    pub fn state(&self, r: Vec3, ap: Vec3, irs: Vec3) -> LosState {
        LosState {
            ap: self.clear(r, ap),
            irs: self.clear(r, irs),
        }
    }
}

/// Liang–Barsky clip of the floor projection of a→b to the box [lo, hi]: the parameter range
/// (t0, t1) ⊂ [0, 1] inside the box, or `None`. `inv` holds 1/(b.x − a.x), 1/(b.y − a.y)
/// (infinite for a zero component).
fn clip_segment_to_box(a: Vec3, inv: (f64, f64), lo: Vec2, hi: Vec2) -> Option<(f64, f64)> {
    let mut t0 = 0.0f64;
    let mut t1 = 1.0f64;
    for (p, inv_d, l, h) in [(a.x, inv.0, lo.x, hi.x), (a.y, inv.1, lo.y, hi.y)] {
        if inv_d.is_infinite() {
            if p < l || p > h {
                return None;
            }
        } else {
            let (mut ta, mut tb) = ((l - p) * inv_d, (h - p) * inv_d);
            if ta > tb {
                std::mem::swap(&mut ta, &mut tb);
            }
            t0 = t0.max(ta);
            t1 = t1.min(tb);
            if t0 > t1 {
                return None;
            }
        }
    }
    Some((t0, t1))
}

/// The per-cell arrays of a map: LOS class, free flag, distances, SNR and its standard error.
struct Cells {
    class: Vec<LosClass>,
    free: Vec<bool>,
    distances_m: Vec<(f64, f64)>,
    snr: Vec<f64>,
    std_err: Vec<f64>,
}

/// Fills the per-cell arrays in parallel, one row per task: the LOS state of the cell centre
/// (by [`FastLos`]), its link ([`RadioEnv::link_with`]), whether it is outside every obstacle
/// footprint, and `(snr, std_err) = value(cell index, link)`. Each cell is computed on its own,
/// so the result does not depend on the thread count. `row_done(cells)` is called after each
/// row.
fn fill_cells(
    world: &World,
    env: &RadioEnv,
    value: impl Fn(usize, &Link) -> (f64, f64) + Sync,
    row_done: impl Fn(usize) + Sync,
) -> Cells {
    let (nx, ny) = world.map_cells();
    let r = world.radio_map.resolution_m;
    let fast = FastLos::new(env.obstacles());
    let n = nx * ny;
    let mut c = Cells {
        class: vec![LosClass::Los; n],
        free: vec![false; n],
        distances_m: vec![(0.0, 0.0); n],
        snr: vec![0.0; n],
        std_err: vec![0.0; n],
    };
    c.class
        .par_chunks_mut(nx)
        .zip(c.free.par_chunks_mut(nx))
        .zip(c.distances_m.par_chunks_mut(nx))
        .zip(c.snr.par_chunks_mut(nx))
        .zip(c.std_err.par_chunks_mut(nx))
        .enumerate()
        .for_each(|(iy, ((((class, free), dist), snr), se))| {
            let y = (iy as f64 + 0.5) * r;
            for ix in 0..nx {
                let q = Vec2::new((ix as f64 + 0.5) * r, y);
                let los = fast.state(Vec3::new(q.x, q.y, env.z_r), env.ap, env.irs);
                let link = env.link_with(q, los);
                class[ix] = LosClass::of(los);
                free[ix] = env.obstacles().iter().all(|o| o.quad_form(q) >= 1.0);
                dist[ix] = (link.d_i_m, link.d_a_m);
                (snr[ix], se[ix]) = value(iy * nx + ix, &link);
            }
            row_done(nx);
        });
    c
}

/// The exact map of `world` (with its own number of IRS elements): LOS class and closed-form
/// E\[SNR*\] per cell (DESIGN §2, the mean of eq. snr_max), in parallel over rows (rayon),
/// identical whatever the thread count (each cell is computed on its own).
pub fn build_exact(world: &World) -> RadioMap {
    let env = RadioEnv::new(world);
    let (nx, ny) = world.map_cells();
    let c = fill_cells(world, &env, |_, l| (env.mean_snr(l), 0.0), |_| {});
    RadioMap {
        resolution_m: world.radio_map.resolution_m,
        nx,
        ny,
        irs_elements: env.m,
        method: MapMethod::Exact,
        class: c.class,
        snr_mean: c.snr,
        snr_std_err: None,
        free: c.free,
        distances_m: c.distances_m,
    }
}

/// A progress observer: called with (cells done, cells in all) from any worker thread.
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// The Monte Carlo map of `world` (the paper's method): per cell, the sample mean of SNR*
/// (eq. snr_max) over `realizations` fading draws and its standard error. Each draw samples
/// only the statistics SNR* depends on ([`FadingStats::draw`]). Cell `i` draws from
/// `ChaCha8Rng::seed_from_u64(seed)` on stream `i`, so the map is bit-identical whatever the
/// number of threads. `realizations = 0` is treated as 1. `progress`, if given, is called
/// after each row.
pub fn build_monte_carlo(
    world: &World,
    realizations: usize,
    seed: u64,
    progress: Option<Progress<'_>>,
) -> RadioMap {
    let realizations = realizations.max(1);
    let env = RadioEnv::new(world);
    let (nx, ny) = world.map_cells();
    let done = AtomicUsize::new(0);
    let total = nx * ny;
    let c = fill_cells(
        world,
        &env,
        |cell, link| monte_carlo_cell(&env, link, realizations, seed, cell as u64),
        |cells| {
            let d = done.fetch_add(cells, Ordering::Relaxed) + cells;
            if let Some(p) = progress {
                p(d, total);
            }
        },
    );
    RadioMap {
        resolution_m: world.radio_map.resolution_m,
        nx,
        ny,
        irs_elements: env.m,
        method: MapMethod::MonteCarlo { realizations, seed },
        class: c.class,
        snr_mean: c.snr,
        snr_std_err: Some(c.std_err),
        free: c.free,
        distances_m: c.distances_m,
    }
}

/// The random generator of cell `cell` of a Monte Carlo map seeded by `seed`.
pub fn cell_rng(seed: u64, cell: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(cell);
    rng
}

/// Sample mean of SNR* over `n` draws at one link, and its standard error (Welford).
fn monte_carlo_cell(env: &RadioEnv, link: &Link, n: usize, seed: u64, cell: u64) -> (f64, f64) {
    let mut rng = cell_rng(seed, cell);
    // SNR* is linear in (‖h̃_r‖₁², ‖h̃_r‖₁·|b̃ᵀh̃_d|, ‖h̃_d‖²): take its three coefficients once.
    let k = snr_coefficients(env, link);
    let (mut mean, mut m2) = (0.0f64, 0.0f64);
    for j in 0..n {
        let f = FadingStats::draw(&mut rng, env.m, env.n);
        let s = k[0] * f.hr_l1 * f.hr_l1 + k[1] * f.hr_l1 * f.proj_abs + k[2] * f.hd_norm2;
        let delta = s - mean;
        mean += delta / (j + 1) as f64;
        m2 += delta * (s - mean);
    }
    let var = if n > 1 { m2 / (n - 1) as f64 } else { 0.0 };
    (mean, (var / n as f64).sqrt())
}

/// The coefficients (k₁, k₂, k₃) with SNR* = k₁‖h̃_r‖₁² + k₂‖h̃_r‖₁|b̃ᵀh̃_d| + k₃‖h̃_d‖² at a
/// link (eq. snr_max), read off [`RadioEnv::snr`], which is linear in these statistics.
pub fn snr_coefficients(env: &RadioEnv, link: &Link) -> [f64; 3] {
    let at = |hr_l1: f64, proj_abs: f64, hd_norm2: f64| {
        env.snr(
            link,
            &FadingStats {
                hr_l1,
                proj_abs,
                hd_norm2,
            },
        )
    };
    let k1 = at(1.0, 0.0, 0.0);
    [k1, at(1.0, 1.0, 0.0) - k1, at(0.0, 0.0, 1.0)]
}

impl RadioMap {
    /// Fraction of the free cells in each LOS class, in [`LosClass::ALL`] order.
    pub fn los_fraction(&self) -> [f64; 4] {
        let mut counts = [0usize; 4];
        for (c, f) in self.class.iter().zip(&self.free) {
            if *f {
                counts[*c as usize] += 1;
            }
        }
        let n = counts.iter().sum::<usize>().max(1) as f64;
        counts.map(|c| c as f64 / n)
    }

    /// Number of free cells.
    pub fn free_cells(&self) -> usize {
        self.free.iter().filter(|f| **f).count()
    }
}

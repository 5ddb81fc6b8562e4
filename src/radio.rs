//! The radio: per-link LOS/NLOS and path loss, the IRS-assisted channel, and the optimal SNR
//! after closed-form beamforming (paper §III.A, DESIGN §2).
//!
//! With the rank-one IRS→AP channel G = √(NM)·γ·ã·b̃ᵀ and the closed-form α*, Φ*, w*
//! (eqs. sol_alpha, sol_phi, sol_w; α* = −arg(b̃ᵀh̃_d), DESIGN §3.5), the optimal SNR of one
//! slot depends on the fading only through three statistics ([`FadingStats`]):
//!
//! SNR* = (p_t/σ²)·[N ρ γ² ‖h̃_r‖₁² d_i^−ν + 2√N ρ γ ‖h̃_r‖₁ |b̃ᵀh̃_d| d_i^−ν/2 d_a^−μ/2
//!                  + ρ ‖h̃_d‖² d_a^−μ]                                     (eq. snr_max)
//!
//! and its mean over h̃ ~ CN(0, I) is closed form: E‖h̃_r‖₁² = M + M(M−1)π/4,
//! E[‖h̃_r‖₁ |b̃ᵀh̃_d|] = Mπ/4, E‖h̃_d‖² = N. The explicit vector form, used to check all this,
//! is in [`beamforming`](crate::internals::beamforming).

use std::f64::consts::PI;

use crate::geometry::{line_of_sight, Vec2, Vec3};
use crate::world::World;

/// LOS state of the two robot links at one position.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct LosState {
    /// The robot→AP ray is clear.
    pub ap: bool,
    /// The robot→IRS ray is clear.
    pub irs: bool,
}

/// The four LOS classes of the paper's Fig. "Init".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LosClass {
    /// LOS to both the AP and the IRS.
    Los = 0,
    /// NLOS to the AP, LOS to the IRS.
    NlosAp = 1,
    /// LOS to the AP, NLOS to the IRS.
    NlosIrs = 2,
    /// NLOS to both.
    NlosBoth = 3,
}

impl LosClass {
    /// All classes, in index order.
    pub const ALL: [LosClass; 4] = [
        LosClass::Los,
        LosClass::NlosAp,
        LosClass::NlosIrs,
        LosClass::NlosBoth,
    ];

    /// The class's colour in the figures and the recording (the paper's Fig. "Init": yellow
    /// NLOS to the AP, blue NLOS to the IRS, green NLOS to both; light grey for LOS to both).
    pub const fn rgb(self) -> (u8, u8, u8) {
        match self {
            LosClass::Los => (235, 235, 235),
            LosClass::NlosAp => (255, 200, 0),
            LosClass::NlosIrs => (40, 110, 255),
            LosClass::NlosBoth => (0, 190, 70),
        }
    }

    /// The class of a LOS state.
    pub fn of(s: LosState) -> LosClass {
        match (s.ap, s.irs) {
            (true, true) => LosClass::Los,
            (false, true) => LosClass::NlosAp,
            (true, false) => LosClass::NlosIrs,
            (false, false) => LosClass::NlosBoth,
        }
    }

    /// The LOS state of the class (the inverse of [`LosClass::of`]).
    pub const fn state(self) -> LosState {
        let (ap, irs) = match self {
            LosClass::Los => (true, true),
            LosClass::NlosAp => (false, true),
            LosClass::NlosIrs => (true, false),
            LosClass::NlosBoth => (false, false),
        };
        LosState { ap, irs }
    }

    /// Short name (`los`, `nlos_ap`, `nlos_irs`, `nlos_both`).
    pub fn name(self) -> &'static str {
        match self {
            LosClass::Los => "los",
            LosClass::NlosAp => "nlos_ap",
            LosClass::NlosIrs => "nlos_irs",
            LosClass::NlosBoth => "nlos_both",
        }
    }
}

/// Geometry of the two robot links at one position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// 3D robot→AP distance d_a (m).
    pub d_a_m: f64,
    /// 3D robot→IRS distance d_i (m).
    pub d_i_m: f64,
    /// Exponent μ of the direct link (LOS or NLOS value).
    pub mu: f64,
    /// Exponent ν of the robot→IRS link.
    pub nu: f64,
    /// LOS state.
    pub los: LosState,
}

/// The fading statistics that SNR* depends on (DESIGN §2): ‖h̃_r‖₁, |b̃ᵀh̃_d| and ‖h̃_d‖².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FadingStats {
    /// ‖h̃_r‖₁, the sum of the M element magnitudes of the robot→IRS fading.
    pub hr_l1: f64,
    /// |b̃ᵀh̃_d|, the magnitude of the direct fading projected on the AP array response.
    pub proj_abs: f64,
    /// ‖h̃_d‖², the squared norm of the direct fading (N antennas).
    pub hd_norm2: f64,
}

/// The fading block of time `t_s` (s from the start of the episode) with blocks of
/// `coherence_s`: b = ⌊t/coherence_s + 10⁻⁹⌋, so that a time a rounding error short of a
/// block boundary already opens the later block. The simulation draws
/// one fading realisation per block (`sim/radio_meter.rs`); the planner's chance rows, its
/// time-integral check and the verification of a chance-constrained plan assign their samples
/// with the same rule (`plan::promise::FadingBlocks`).
pub fn fading_block(t_s: f64, coherence_s: f64) -> usize {
    (t_s / coherence_s + 1e-9).floor().max(0.0) as usize
}

/// The value kept under `key` in `cache`, else `make()`'s, kept there (the oldest dropped
/// beyond `keep` entries): the fading pools a process draws once for each (M, N)
/// (`plan::chance::Chance::for_problem`, `qos::estimate`'s default pool). `make` runs under
/// the cache's lock, so a pool is drawn once even when threads ask for it together.
pub fn kept<K: PartialEq + Copy, V: Clone>(
    cache: &std::sync::Mutex<Vec<(K, V)>>,
    key: K,
    keep: usize,
    make: impl FnOnce() -> V,
) -> V {
    let mut entries = cache
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some((_, v)) = entries.iter().find(|(k, _)| *k == key) {
        return v.clone();
    }
    let v = make();
    if entries.len() >= keep.max(1) {
        entries.remove(0);
    }
    entries.push((key, v.clone()));
    v
}

/// A pool of `count` fading draws for M IRS elements and N antennas, from ChaCha8 seeded with
/// `seed`.
pub fn fading_pool(m: usize, n: usize, count: usize, seed: u64) -> Vec<FadingStats> {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| FadingStats::draw(&mut rng, m, n))
        .collect()
}

impl FadingStats {
    /// Draws the statistics of h̃_r ~ CN(0, I_M), h̃_d ~ CN(0, I_N) without drawing whole
    /// vectors: |h̃_r,m| = √Exp(1) each; b̃ᵀh̃_d ~ CN(0, 1) since b̃ is unit-norm; the rest of
    /// ‖h̃_d‖² is Gamma(N−1, 1), independent of the projection.
    pub fn draw<R: rand::Rng + ?Sized>(rng: &mut R, m: usize, n: usize) -> FadingStats {
        use rand_distr::{Distribution, Exp1, Gamma, StandardNormal};
        let mut hr_l1 = 0.0;
        for _ in 0..m {
            let e: f64 = Exp1.sample(rng);
            hr_l1 += e.sqrt();
        }
        let re: f64 = StandardNormal.sample(rng);
        let im: f64 = StandardNormal.sample(rng);
        let proj2 = 0.5 * (re * re + im * im);
        let rest = if n > 1 {
            Gamma::new((n - 1) as f64, 1.0)
                .expect("shape n-1 >= 1 and scale 1 are valid")
                .sample(rng)
        } else {
            0.0
        };
        FadingStats {
            hr_l1,
            proj_abs: proj2.sqrt(),
            hd_norm2: proj2 + rest,
        }
    }
}

/// Rate of an SNR over bandwidth `bandwidth_hz`: B·log2(1 + SNR) (bit/s).
pub fn rate_bps(bandwidth_hz: f64, snr: f64) -> f64 {
    bandwidth_hz * snr.ln_1p() / std::f64::consts::LN_2
}

/// The radio environment of one world with a given number of IRS elements.
#[derive(Debug, Clone)]
pub struct RadioEnv {
    /// N.
    pub n: usize,
    /// M.
    pub m: usize,
    /// ρ.
    pub rho: f64,
    /// γ² = ρ_ia·d_ia^−exponent of the IRS→AP link.
    pub gamma2: f64,
    /// p_t/σ².
    pub snr_scale: f64,
    /// B_w (Hz).
    pub bandwidth_hz: f64,
    /// LOS and NLOS exponents.
    pub exponent_los: f64,
    /// NLOS exponent.
    pub exponent_nlos: f64,
    /// AP antenna position (m).
    pub ap: Vec3,
    /// IRS position (m).
    pub irs: Vec3,
    /// Robot antenna height z_r (m).
    pub z_r: f64,
    obstacles: Vec<crate::geometry::EllipticCylinder>,
}

impl RadioEnv {
    /// The radio environment of `world` with its own number of IRS elements.
    pub fn new(world: &World) -> RadioEnv {
        let ap = world.access_point.site;
        let irs = world.irs.site;
        let ap3 = Vec3::new(ap.position_m.x, ap.position_m.y, ap.height_m);
        let irs3 = Vec3::new(irs.position_m.x, irs.position_m.y, irs.height_m);
        let d_ia = (ap3 - irs3).norm();
        RadioEnv {
            n: world.access_point.antennas,
            m: world.irs.elements,
            rho: world.radio.rho,
            gamma2: world.radio.rho_irs_ap * d_ia.powf(-world.radio.irs_ap_exponent),
            snr_scale: world.radio.snr_scale(),
            bandwidth_hz: world.radio.bandwidth_hz,
            exponent_los: world.radio.exponent_los,
            exponent_nlos: world.radio.exponent_nlos,
            ap: ap3,
            irs: irs3,
            z_r: world.robot.antenna_height_m,
            obstacles: world.obstacles.clone(),
        }
    }

    /// LOS state of the robot at `q`: each 3D ray antenna→AP and antenna→IRS is tested
    /// against every cylinder.
    pub fn los(&self, q: Vec2) -> LosState {
        let r = Vec3::new(q.x, q.y, self.z_r);
        LosState {
            ap: line_of_sight(&self.obstacles, r, self.ap),
            irs: line_of_sight(&self.obstacles, r, self.irs),
        }
    }

    /// Link geometry at `q`: 3D distances and the exponents chosen by the LOS test.
    pub fn link(&self, q: Vec2) -> Link {
        let los = self.los(q);
        self.link_with(q, los)
    }

    /// Link geometry at `q` with LOS decided against the obstacles and `blockers` (both hops,
    /// the same exact 3D test), and which rays the blockers alone leave clear.
    pub fn link_among(
        &self,
        q: Vec2,
        blockers: &[crate::geometry::EllipticCylinder],
    ) -> (Link, LosState) {
        let fixed = self.los(q);
        if blockers.is_empty() {
            return (
                self.link_with(q, fixed),
                LosState {
                    ap: true,
                    irs: true,
                },
            );
        }
        let r = Vec3::new(q.x, q.y, self.z_r);
        let clear = LosState {
            ap: line_of_sight(blockers, r, self.ap),
            irs: line_of_sight(blockers, r, self.irs),
        };
        let los = LosState {
            ap: fixed.ap && clear.ap,
            irs: fixed.irs && clear.irs,
        };
        (self.link_with(q, los), clear)
    }

    /// Link geometry at `q` with a LOS state decided elsewhere.
    pub fn link_with(&self, q: Vec2, los: LosState) -> Link {
        let r = Vec3::new(q.x, q.y, self.z_r);
        let e = |clear: bool| {
            if clear {
                self.exponent_los
            } else {
                self.exponent_nlos
            }
        };
        Link {
            d_a_m: (r - self.ap).norm(),
            d_i_m: (r - self.irs).norm(),
            mu: e(los.ap),
            nu: e(los.irs),
            los,
        }
    }

    /// The three path terms (IRS, cross, direct) of eq. snr_max without the fading
    /// statistics and p_t/σ²: (N ρ γ² d_i^−ν, 2√N ρ γ d_i^−ν/2 d_a^−μ/2, ρ d_a^−μ).
    pub fn terms(&self, l: &Link) -> (f64, f64, f64) {
        let n = self.n as f64;
        let gi = l.d_i_m.powf(-l.nu);
        let ga = l.d_a_m.powf(-l.mu);
        (
            n * self.rho * self.gamma2 * gi,
            2.0 * n.sqrt() * self.rho * self.gamma2.sqrt() * (gi * ga).sqrt(),
            self.rho * ga,
        )
    }

    /// SNR* of one fading draw at a link (eq. snr_max), linear.
    pub fn snr(&self, l: &Link, f: &FadingStats) -> f64 {
        self.snr_of_terms(self.terms(l), f)
    }

    /// [`RadioEnv::snr`] from a link's [`RadioEnv::terms`], computed once for many draws.
    pub fn snr_of_terms(&self, (ti, tc, td): (f64, f64, f64), f: &FadingStats) -> f64 {
        self.snr_scale * (ti * f.hr_l1 * f.hr_l1 + tc * f.hr_l1 * f.proj_abs + td * f.hd_norm2)
    }

    /// E\[SNR*\] over fading, in closed form (DESIGN §2), linear.
    pub fn mean_snr(&self, l: &Link) -> f64 {
        let m = self.m as f64;
        let (ti, tc, td) = self.terms(l);
        let e_l1_sq = m + m * (m - 1.0) * PI / 4.0;
        let e_cross = m * PI / 4.0;
        self.snr_scale * (ti * e_l1_sq + tc * e_cross + td * self.n as f64)
    }

    /// The IRS (and cross) share of E\[SNR*\] against the direct term at a link:
    /// (IRS term, cross term, direct term), linear SNR each.
    pub fn mean_snr_terms(&self, l: &Link) -> (f64, f64, f64) {
        let m = self.m as f64;
        let (ti, tc, td) = self.terms(l);
        (
            self.snr_scale * ti * (m + m * (m - 1.0) * PI / 4.0),
            self.snr_scale * tc * m * PI / 4.0,
            self.snr_scale * td * self.n as f64,
        )
    }

    /// E\[B·log2(1 + SNR*(q))\] over the draws of `pool` (bit/s) and its standard error, at
    /// `q` with exact LOS: the mean is the sum of the draws' rates in pool order over
    /// max(|pool|, 1). The link's path terms are taken once, and the logarithms a chunk of
    /// draws at a time by the vectorised [`ln_1p_into`](crate::internals::ln1p::ln_1p_into).
    pub fn pool_mean_rate_bps(&self, q: Vec2, pool: &[FadingStats]) -> (f64, f64) {
        const CHUNK: usize = 256;
        let terms = self.terms(&self.link(q));
        let n = pool.len().max(1) as f64;
        let (mut s, mut s2) = (0.0, 0.0);
        let (mut snr, mut ln) = ([0.0; CHUNK], [0.0; CHUNK]);
        for fs in pool.chunks(CHUNK) {
            let (snr, ln) = (&mut snr[..fs.len()], &mut ln[..fs.len()]);
            for (v, f) in snr.iter_mut().zip(fs) {
                *v = self.snr_of_terms(terms, f);
            }
            crate::ln1p::ln_1p_into(snr, ln);
            for l in ln.iter() {
                // rate_bps's B·ln(1 + SNR)/ln 2, in its order.
                let r = self.bandwidth_hz * l / std::f64::consts::LN_2;
                s += r;
                s2 += r * r;
            }
        }
        let mean = s / n;
        let var = (s2 / n - mean * mean).max(0.0);
        (mean, (var / n).sqrt())
    }

    /// B·log2(1 + SNR) (bit/s).
    pub fn rate_bps(&self, snr: f64) -> f64 {
        rate_bps(self.bandwidth_hz, snr)
    }

    /// Rate of the mean SNR at `q`, B·log2(1 + E\[SNR*\]) (bit/s): the "exact mean map" rate.
    pub fn mean_map_rate_bps(&self, q: Vec2) -> f64 {
        self.rate_bps(self.mean_snr(&self.link(q)))
    }

    /// The obstacles the LOS tests use.
    pub fn obstacles(&self) -> &[crate::geometry::EllipticCylinder] {
        &self.obstacles
    }
}

/// The paper's average rate of a path, eq. avg_rate: (1/K)·Σ_{k=0..K} r_k, with K = number of
/// slots = `rates.len() − 1` (the paper sums K+1 terms and divides by K; kept as written).
pub fn paper_average_rate_bps(rates: &[f64]) -> f64 {
    if rates.len() < 2 {
        return rates.first().copied().unwrap_or(0.0);
    }
    rates.iter().sum::<f64>() / (rates.len() - 1) as f64
}

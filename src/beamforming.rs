//! Explicit IRS/AP beamforming with complex vectors (eqs. sol_alpha, sol_phi, sol_w), used to
//! check the closed form of [`radio`](crate::internals::radio).
//!
//! The uplink of one slot (paper eqs. rec_sig, snr): the AP receives
//! (h_rᴴ Φ G + h_dᴴ) w √p_t s + η, with h_r = √(ρ d_i^−ν) h̃_r ∈ C^M (eq. cha_r),
//! h_d = √(ρ d_a^−μ) h̃_d ∈ C^N (eq. cha_d; the paper's C^M is a typo), the rank-one IRS→AP
//! channel G = √(NM)·γ·ã·b̃ᵀ ∈ C^{M×N} with unit-norm uniform-linear-array responses ã, b̃,
//! the IRS phases Φ = diag(e^{jθ_m}) and a unit-norm AP combiner w ∈ C^N. The closed form:
//!
//! - g = γ (h̃_r* ∘ ã) and Φ̂* = diag(e^{−j arg g_m}) (eq. sol_phi): every reflected path
//!   arrives with the same phase, so h̃_rᴴ Φ̂* ã = ‖h̃_r‖₁/√M;
//! - Φ* = e^{jα*} Φ̂* with α* = −arg(b̃ᵀ h̃_d) (eq. sol_alpha, corrected: DESIGN §3.5; the
//!   literal −arg(b̃ᴴ h̃_d) misaligns the IRS and direct paths whenever b̃ is not real);
//! - w* = cᴴ/‖c‖ with c = h_rᴴ Φ* G + h_dᴴ (eq. sol_w, maximum-ratio combining);
//!
//! and then SNR* = ‖c‖²·p_t/σ², which is eq. snr_max ([`crate::radio::RadioEnv::snr`]).
use nalgebra::{Complex, DMatrix, DVector, RowDVector};
use rand_distr::{Distribution, StandardNormal};

use crate::geometry::Vec3;
use crate::radio::{FadingStats, Link, RadioEnv};

/// A complex column vector.
pub type CVec = DVector<Complex<f64>>;

/// The unit-norm response of an `n`-element uniform linear array with half-wavelength spacing
/// towards a direction at angle θ from broadside: a_k = e^{jπ k sin θ}/√n, k = 0..n−1.
pub fn ula_response(n: usize, sin_theta: f64) -> CVec {
    let norm = if n > 0 { 1.0 / (n as f64).sqrt() } else { 0.0 };
    CVec::from_fn(n, |k, _| {
        Complex::from_polar(norm, std::f64::consts::PI * k as f64 * sin_theta)
    })
}

/// sin θ of the direction `from → to` seen by an array along `axis`: the cosine of the angle
/// between the direction and the array axis (θ measured from broadside).
pub fn sin_angle(from: Vec3, to: Vec3, axis: Vec3) -> f64 {
    let d = to - from;
    let (nd, na) = (d.norm(), axis.norm());
    if nd == 0.0 || na == 0.0 {
        0.0
    } else {
        (d.dot(&axis) / (nd * na)).clamp(-1.0, 1.0)
    }
}

/// A CN(0, I_n) vector: independent real and imaginary parts N(0, 1/2).
pub fn draw_cn<R: rand::Rng + ?Sized>(rng: &mut R, n: usize) -> CVec {
    let s = std::f64::consts::FRAC_1_SQRT_2;
    CVec::from_fn(n, |_, _| {
        let re: f64 = StandardNormal.sample(rng);
        let im: f64 = StandardNormal.sample(rng);
        Complex::new(s * re, s * im)
    })
}

/// The explicit channel of one slot at one link.
#[derive(Debug, Clone)]
pub struct Channel {
    /// h̃_r ∈ C^M, robot→IRS small-scale fading.
    pub h_r_tilde: CVec,
    /// h̃_d ∈ C^N, robot→AP small-scale fading.
    pub h_d_tilde: CVec,
    /// ã ∈ C^M, unit-norm IRS array response towards the AP.
    pub a: CVec,
    /// b̃ ∈ C^N, unit-norm AP array response towards the IRS.
    pub b: CVec,
    /// ρ, the path gain at 1 m of the robot links.
    pub rho: f64,
    /// γ = √(ρ_ia d_ia^−2), the IRS→AP amplitude gain.
    pub gamma: f64,
    /// d_i^−ν.
    pub gain_irs: f64,
    /// d_a^−μ.
    pub gain_ap: f64,
    /// p_t/σ².
    pub snr_scale: f64,
}

/// A beamforming choice and the SNR it gives.
#[derive(Debug, Clone)]
pub struct Beamforming {
    /// The common IRS phase α.
    pub alpha: f64,
    /// The diagonal of Φ.
    pub phi: CVec,
    /// The AP combiner w (unit norm).
    pub w: CVec,
    /// |(h_rᴴ Φ G + h_dᴴ) w|²·p_t/σ² (linear).
    pub snr: f64,
}

impl Channel {
    /// The channel at `link` of `env` with the given fading and array responses.
    pub fn new(
        env: &RadioEnv,
        link: &Link,
        h_r_tilde: CVec,
        h_d_tilde: CVec,
        a: CVec,
        b: CVec,
    ) -> Self {
        Channel {
            h_r_tilde,
            h_d_tilde,
            a,
            b,
            rho: env.rho,
            gamma: env.gamma2.sqrt(),
            gain_irs: link.d_i_m.powf(-link.nu),
            gain_ap: link.d_a_m.powf(-link.mu),
            snr_scale: env.snr_scale,
        }
    }

    /// Draws h̃_r ~ CN(0, I_M) and h̃_d ~ CN(0, I_N) at `link`, with ULA responses whose
    /// angles come from the geometry: the IRS array lies along `irs_axis` and the AP array
    /// along `ap_axis`.
    pub fn draw<R: rand::Rng + ?Sized>(
        rng: &mut R,
        env: &RadioEnv,
        link: &Link,
        irs_axis: Vec3,
        ap_axis: Vec3,
    ) -> Channel {
        let a = ula_response(env.m, sin_angle(env.irs, env.ap, irs_axis));
        let b = ula_response(env.n, sin_angle(env.ap, env.irs, ap_axis));
        let h_r = draw_cn(rng, env.m);
        let h_d = draw_cn(rng, env.n);
        Channel::new(env, link, h_r, h_d, a, b)
    }

    /// M.
    pub fn m(&self) -> usize {
        self.h_r_tilde.len()
    }

    /// N.
    pub fn n(&self) -> usize {
        self.h_d_tilde.len()
    }

    /// h_r = √(ρ d_i^−ν) h̃_r (eq. cha_r).
    pub fn h_r(&self) -> CVec {
        self.h_r_tilde
            .map(|x| x * (self.rho * self.gain_irs).sqrt())
    }

    /// h_d = √(ρ d_a^−μ) h̃_d (eq. cha_d).
    pub fn h_d(&self) -> CVec {
        self.h_d_tilde.map(|x| x * (self.rho * self.gain_ap).sqrt())
    }

    /// G = √(NM)·γ·ã·b̃ᵀ ∈ C^{M×N}, the rank-one IRS→AP channel.
    pub fn g_matrix(&self) -> DMatrix<Complex<f64>> {
        let s = ((self.n() * self.m()) as f64).sqrt() * self.gamma;
        (&self.a * self.b.transpose()).map(|x| x * s)
    }

    /// The fading statistics SNR* depends on: ‖h̃_r‖₁, |b̃ᵀh̃_d|, ‖h̃_d‖².
    pub fn stats(&self) -> FadingStats {
        FadingStats {
            hr_l1: self.h_r_tilde.iter().map(|x| x.norm()).sum(),
            proj_abs: (self.b.transpose() * &self.h_d_tilde)[0].norm(),
            hd_norm2: self.h_d_tilde.norm_squared(),
        }
    }

    /// α* = −arg(b̃ᵀh̃_d) (eq. sol_alpha as corrected in DESIGN §3.5).
    pub fn alpha_opt(&self) -> f64 {
        -(self.b.transpose() * &self.h_d_tilde)[0].arg()
    }

    /// The paper's literal α = −arg(b̃ᴴh̃_d) (erratum 5), kept to show what it loses.
    pub fn alpha_paper_literal(&self) -> f64 {
        -(self.b.adjoint() * &self.h_d_tilde)[0].arg()
    }

    /// The diagonal of Φ̂* = diag(e^{−j arg g_m}), g = γ (h̃_r* ∘ ã) (eq. sol_phi).
    pub fn phi_hat(&self) -> CVec {
        CVec::from_fn(self.m(), |k, _| {
            let g = self.h_r_tilde[k].conj() * self.a[k] * self.gamma;
            Complex::from_polar(1.0, -g.arg())
        })
    }

    /// The diagonal of Φ = e^{jα} Φ̂*.
    pub fn phi(&self, alpha: f64) -> CVec {
        let e = Complex::from_polar(1.0, alpha);
        self.phi_hat().map(|x| x * e)
    }

    /// The effective row channel c = h_rᴴ Φ G + h_dᴴ ∈ C^{1×N} for IRS phases `phi` (the
    /// diagonal of Φ), by explicit matrix products.
    pub fn effective(&self, phi: &CVec) -> RowDVector<Complex<f64>> {
        let phi_m = DMatrix::from_diagonal(phi);
        let h_r = self.h_r();
        let h_d = self.h_d();
        let reflected = h_r.adjoint() * phi_m * self.g_matrix();
        reflected + h_d.adjoint()
    }

    /// w = cᴴ/‖c‖ for IRS phases `phi` (eq. sol_w): the best unit-norm combiner given Φ.
    pub fn w_for(&self, phi: &CVec) -> CVec {
        let c = self.effective(phi);
        let norm = c.norm();
        let w = c.adjoint();
        if norm > 0.0 {
            CVec::from_iterator(w.len(), w.iter().map(|x| x / norm))
        } else {
            let mut e = CVec::zeros(self.n());
            if self.n() > 0 {
                e[0] = Complex::new(1.0, 0.0);
            }
            e
        }
    }

    /// The explicit SNR |(h_rᴴ Φ G + h_dᴴ) w|²·p_t/σ² (eq. snr) for IRS phases `phi` and
    /// combiner `w`.
    pub fn snr(&self, phi: &CVec, w: &CVec) -> f64 {
        let c = self.effective(phi);
        let y = (c * w)[0];
        y.norm_sqr() * self.snr_scale
    }

    /// Beamforming with common phase `alpha`: Φ = e^{jα} Φ̂*, w by eq. sol_w, and its SNR.
    pub fn with_alpha(&self, alpha: f64) -> Beamforming {
        let phi = self.phi(alpha);
        let w = self.w_for(&phi);
        let snr = self.snr(&phi, &w);
        Beamforming { alpha, phi, w, snr }
    }

    /// The closed-form optimum α*, Φ*, w* (eqs. sol_alpha, sol_phi, sol_w) and its explicit
    /// SNR.
    pub fn optimum(&self) -> Beamforming {
        self.with_alpha(self.alpha_opt())
    }

    /// SNR* by eq. snr_max from this draw's statistics (independent of the vectors' phases).
    pub fn snr_closed_form(&self) -> f64 {
        let f = self.stats();
        let n = self.n() as f64;
        let (gi, ga) = (self.gain_irs, self.gain_ap);
        self.snr_scale
            * self.rho
            * (n * self.gamma * self.gamma * f.hr_l1 * f.hr_l1 * gi
                + 2.0 * n.sqrt() * self.gamma * f.hr_l1 * f.proj_abs * (gi * ga).sqrt()
                + f.hd_norm2 * ga)
    }
}

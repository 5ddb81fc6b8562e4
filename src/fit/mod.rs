//! The fit of eq. snr_max_est to a radio map (DESIGN §2): nonlinear least squares by variable
//! projection, over the whole map ([`fit_map`]) or per LOS class ([`fit_map_per_class`]).
//!
//! SNR̂*(d_i, d_a) = (p_t/σ²)·(Â d_i^−ν̂ + B̂ d_i^−ν̂/2 d_a^−μ̂/2 + Ĉ d_a^−μ̂), with
//! Â, B̂, Ĉ, ν̂, μ̂ ≥ 0: the model itself is [`SnrModel`](crate::rate_model::SnrModel), in
//! [`rate_model`](crate::internals::rate_model); this module only estimates it.
//!
//! - `driver`: [`fit_map`], [`fit_points`] (the whole-map fit: grid, refinement, report);
//! - `per_class`: [`fit_map_per_class`], [`ClassFit`] (the segmented regression of DESIGN §6.1);
//! - `variable_projection`: the least-squares problem, its (ν, μ) grid with the inner problem
//!   in (A, B, C), and the joint Levenberg–Marquardt refinement;
//! - `box_qp`: the damped, box-constrained quadratic subproblem of each step;
//! - `metrics`: [`FitReport`], the fit errors of a model against samples.

mod box_qp;
mod driver;
mod metrics;
mod per_class;
mod variable_projection;

pub use driver::{fit_map, fit_points};
pub use metrics::FitReport;
pub use per_class::{fit_map_per_class, ClassFit, MIN_CLASS_CELLS};

/// Bounds of the exponents ν̂, μ̂ during the fit (DESIGN §2: with M small the IRS terms are
/// unidentifiable, and an unbounded fit runs off to huge exponents).
pub const EXPONENT_BOUNDS: (f64, f64) = (0.0, 10.0);

/// 10/ln 10: dB per neper of power.
const DB_PER_LN: f64 = 10.0 / std::f64::consts::LN_10;

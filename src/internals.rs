//! The building blocks under the [`crate::pipeline`], one module each, for the benches, the
//! integration tests and the command line.
//!
//! Each module here is the crate's own module of that name, re-exported whole. They are
//! documented, tested and used by the binary, but they are not the crate's stable surface:
//! start from the re-exports of the crate root, and reach in here for a part the pipeline
//! does not expose. The layering they keep (each imports only from the layers below it) is
//! in `docs/architecture.md` and checked by the `architecture` integration test.

/// The beamforming module: explicit AP/IRS beamforming vectors (eqs. sol_alpha, sol_phi, sol_w), to check the closed form.
pub mod beamforming {
    pub use crate::beamforming::*;
}

/// The cancel module: the cancellation token checked between stages and at every physics step.
pub mod cancel {
    pub use crate::cancel::*;
}

/// The fit module: the estimation of eq. snr_max_est from a radio map (variable projection).
pub mod fit {
    pub use crate::fit::*;
}

/// The fsutil module: atomic file writes.
pub mod fsutil {
    pub use crate::fsutil::*;
}

/// The geometry module: elliptic cylinders, exact distances, 3D line of sight, shadows.
pub mod geometry {
    pub use crate::geometry::*;
}

/// The ln1p module: fdlibm's ln(1 + x) over a slice, vectorised.
pub mod ln1p {
    pub use crate::ln1p::*;
}

/// The plan module: the planner: the time-expanded graph, Algorithm 1 (SCO) and P4 on clarabel.
pub mod plan {
    pub use crate::plan::*;
}

/// The qos module: the QoS promise: the margin search of the paper model, the chance plan and its verification.
pub mod qos {
    pub use crate::qos::*;
}

/// The radio module: the channel, the closed-form SNR*, fading draws.
pub mod radio {
    pub use crate::radio::*;
}

/// The radiomap module: exact-mean and Monte Carlo radio maps.
pub mod radiomap {
    pub use crate::radiomap::*;
}

/// The rate_model module: the rate models a plan can promise on (`SnrModel`, the exact per-class models).
pub mod rate_model {
    pub use crate::rate_model::*;
}

/// The record module: the MCAP recorder (Foxglove).
pub mod record {
    pub use crate::record::*;
}

/// The sim module: the rapier2d DC-motor robot, its tracker and the episode runner.
pub mod sim {
    pub use crate::sim::*;
}

/// The stats module: the binomial tail, the normal distribution and the bounds of a success probability.
pub mod stats {
    pub use crate::stats::*;
}

/// The trajectory module: the plan as a reference trajectory (linear or velocity-blended), and its affine form.
pub mod trajectory {
    pub use crate::trajectory::*;
}

/// The world module: world files: parsing, validation, SI units.
pub mod world {
    pub use crate::world::*;
}

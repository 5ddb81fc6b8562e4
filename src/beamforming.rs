//! Explicit IRS/AP beamforming with complex vectors (eqs. sol_alpha, sol_phi, sol_w), used to
//! check the closed form of [`crate::radio`].

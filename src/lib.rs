//! irsbot: a physics-in-the-loop harness for robots that must move energy-efficiently while
//! keeping an IRS-assisted mm-wave uplink alive.
//!
//! It implements Tatino, Pappas and Yuan, "Robot Trajectory Planning With QoS Constrained
//! IRS-assisted Millimeter-Wave Communications" (with the errata of `DESIGN.md` corrected),
//! and then tracks the plan with a simulated DC-motor robot and judges it by what happened.
//!
//! The pipeline, one module per stage:
//! [`world`] → [`geometry`] → [`radio`] / [`beamforming`] → [`radiomap`] → [`fit`] →
//! [`plan`] → [`sim`] → [`record`]; [`figures`] draws, [`cli`] is the command line.
#![warn(missing_docs)]

pub mod beamforming;
pub mod cli;
pub mod figures;
pub mod fit;
pub mod fsutil;
pub mod geometry;
pub mod plan;
pub mod qos;
pub mod radio;
pub mod radiomap;
pub mod record;
pub mod sim;
pub mod study;
pub mod sweep;
pub mod world;

//! Closed-loop episodes: a DC-motor robot in rapier2d tracks a plan; realised energy, rates,
//! LOS state and collisions are measured (DESIGN §4).
//!
//! - [`motor`]: the DC-motor drive whose steady-state power is the paper's c1·v² + c2·v + c3.
//! - [`physics`]: the rapier2d scene (obstacle polygons, walls, the robot disc) and contacts.
//! - [`tracker`]: the feed-forward + PD controller that follows a
//!   [`crate::trajectory::Reference`].
//! - [`episode`]: [`run_episode`], which steps all of it and reports to an
//!   [`EpisodeObserver`] (the recorder is one; the simulator itself prints nothing).
//!
//! The determinism contract is in [`physics`].

pub mod episode;
pub mod motor;
pub mod physics;
pub mod tracker;

pub use episode::{
    run_episode, run_episode_replanning, CollisionRecord, EnergyBreakdown, Episode,
    EpisodeObserver, EpisodeOptions, EpisodeStart, RampCost, Replanned, Replanner, SimError,
    SlotSample, SlotState, Telemetry,
};
pub use motor::{DcDrive, DriveError, DriveOutput};
pub use physics::{Contact, PhysicsScene};
pub use tracker::{Tracker, TrackerGains};

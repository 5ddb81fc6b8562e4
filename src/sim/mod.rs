//! Closed-loop episodes: a DC-motor robot in rapier2d tracks a plan; realised energy, rates,
//! LOS state and collisions are measured (DESIGN §4).
//!
//! - [`motor`]: the DC-motor drive whose steady-state power is the paper's c1·v² + c2·v + c3.
//! - [`physics`]: the rapier2d scene (obstacle polygons, walls, the robot disc) and contacts.
//! - [`tracker`]: the feed-forward + PD controller that follows a
//!   [`crate::trajectory::Reference`].
//! - [`episode`]: [`run_episode`], which steps all of it and reports to an
//!   [`EpisodeObserver`] (the recorder is one; the simulator itself prints nothing); the
//!   loop is an episode runner whose parts each own their state: the radio
//!   (`radio_meter`), the energy drawn and planned ([`energy`]), contacts and clearance
//!   ([`contacts`]), the plan in force and its replans ([`replanning`]).
//!
//! The determinism contract is in [`physics`].

pub mod blockers;
pub mod contacts;
pub mod disturbance;
pub mod energy;
pub mod episode;
pub mod motor;
pub mod observer;
pub mod physics;
mod radio_meter;
pub mod replanning;
mod runner;
pub mod safety;
mod scenario;
pub mod tracker;

pub use contacts::CollisionRecord;
pub use energy::{EnergyBreakdown, RampCost};
pub use episode::{
    run_episode, run_episode_replanning, Episode, EpisodeOptions, SafetyMode, SimError,
    STICTION_SPEED_MPS, WAITING_SLOT_M,
};
pub use motor::{DcDrive, DriveError, DriveOutput};
pub use observer::{slot_los, BlockerSample, EpisodeObserver, EpisodeStart, SlotSample, Telemetry};
pub use physics::{Contact, PhysicsScene};
pub use replanning::{Replanned, Replanner, SlotState};
pub use tracker::{Tracker, TrackerGains};

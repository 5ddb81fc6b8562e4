//! What an episode tells its observer: the start, telemetry samples, slot samples, contacts,
//! replans and the end ([`EpisodeObserver`]).

use serde::Serialize;

use super::contacts::CollisionRecord;
use super::episode::Episode;
use super::motor::DcDrive;
use crate::geometry::Vec2;
use crate::radio::LosState;
use crate::world::World;

/// What an observer learns before the first step.
#[derive(Debug, Clone, Copy)]
pub struct EpisodeStart<'a> {
    /// The world.
    pub world: &'a World,
    /// The waypoints being tracked.
    pub waypoints: &'a [Vec2],
    /// The drive derived from the energy model.
    pub drive: &'a DcDrive,
    /// The obstacle polygons the physics uses.
    pub polygons: &'a [Vec<Vec2>],
    /// Physics steps of the episode.
    pub steps: usize,
}

/// A telemetry sample (at `sim.telemetry_hz`, and at every slot time).
#[derive(Debug, Clone, Copy, Serialize, schemars::JsonSchema)]
pub struct Telemetry {
    /// Simulation time (s).
    pub t_s: f64,
    /// Current slot k.
    pub slot: usize,
    /// Current fading block b = ⌊t/`radio.coherence_s`⌋ (the slot, by default).
    pub fading_block: usize,
    /// Robot position x (m).
    pub x_m: f64,
    /// Robot position y (m).
    pub y_m: f64,
    /// Reference position x (m).
    pub ref_x_m: f64,
    /// Reference position y (m).
    pub ref_y_m: f64,
    /// Speed (m/s).
    pub speed_mps: f64,
    /// Reference speed (m/s).
    pub ref_speed_mps: f64,
    /// Heading of the velocity, held while the robot is at rest (rad).
    pub heading_rad: f64,
    /// Heading of the reference velocity, held while the reference is at rest (rad).
    pub ref_heading_rad: f64,
    /// Motor voltage (V).
    pub voltage_v: f64,
    /// Motor current (A).
    pub current_a: f64,
    /// Electrical input power V·i + P0 (W).
    pub power_w: f64,
    /// The planned power (W): eq. en_mot of the current slot, plus the planned acceleration
    /// term spread over its ramps (`--energy-model drive`).
    pub power_planned_w: f64,
    /// Realised energy so far (J).
    pub energy_j: f64,
    /// Planned energy so far (J): eq. en_mot linear within a slot, plus the acceleration term
    /// linear over each ramp.
    pub energy_planned_j: f64,
    /// Realised SNR* with the fading draw of the current block (dB).
    pub snr_db: f64,
    /// Realised rate (bit/s).
    pub rate_bps: f64,
    /// Running paper average of the slot rates so far (bit/s).
    pub avg_rate_bps: f64,
    /// Running time average of the realised rate, bits delivered so far over the time so far
    /// (bit/s; the verdict is this at t = K·Δt).
    pub throughput_bps: f64,
    /// r_min (bit/s).
    pub rate_min_bps: f64,
    /// LOS robot→AP.
    pub los_ap: bool,
    /// LOS robot→IRS.
    pub los_irs: bool,
    /// Clearance to the nearest true ellipse minus the robot radius (m; NaN-free: the room
    /// diagonal when there are no obstacles).
    pub clearance_m: f64,
    /// Distance to the reference position (m).
    pub tracking_error_m: f64,
    /// True when the drive limits cut the commanded force.
    pub saturated: bool,
    /// The robot's estimate of its position, x (m; the true one without localisation noise).
    pub est_x_m: f64,
    /// … and y (m).
    pub est_y_m: f64,
    /// The rate s of the reference clock the safety layer sets (1: the plan's pace, 0: stopped).
    pub speed_scale: f64,
    /// True while the safety layer brakes.
    pub braking: bool,
    /// True when a moving blocker blocks the robot→AP ray.
    pub ap_blocked_by_blocker: bool,
    /// True when a moving blocker blocks the robot→IRS ray.
    pub irs_blocked_by_blocker: bool,
}

/// A moving blocker at a telemetry sample (worlds with `[[blocker]]` only).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct BlockerSample<'a> {
    /// Index in the world's blockers.
    pub index: usize,
    /// `person`, `forklift` or the world's label.
    pub kind: &'a str,
    /// Centre (m).
    pub center: [f64; 2],
    /// Heading of the first semi-axis (rad).
    pub heading_rad: f64,
    /// Velocity (m/s).
    pub velocity: [f64; 2],
    /// Semi-axes (m).
    pub semi_axes_m: [f64; 2],
    /// Height (m).
    pub height_m: f64,
    /// In the sensor's last scan.
    pub sensed: bool,
}

/// The realised radio at a slot time k·slot_s.
#[derive(Debug, Clone, Copy, Serialize, schemars::JsonSchema)]
pub struct SlotSample {
    /// k.
    pub k: usize,
    /// k·slot_s (s).
    pub t_s: f64,
    /// Robot position (m).
    pub position: [f64; 2],
    /// Waypoint q_k (m).
    pub waypoint: [f64; 2],
    /// LOS state from the simulated position.
    pub los_ap: bool,
    /// LOS robot→IRS.
    pub los_irs: bool,
    /// SNR* of the fading draw in force at the slot time, linear.
    pub snr: f64,
    /// Rate of this slot's draw (bit/s).
    pub rate_bps: f64,
    /// Rate of the exact mean map at the position (bit/s).
    pub map_rate_bps: f64,
    /// Realised energy of slot k−1→k (J; 0 for k = 0).
    pub energy_j: f64,
    /// Planned energy of slot k−1→k (J; 0 for k = 0): eq. en_mot, plus the part of the
    /// acceleration term whose ramps fall in it.
    pub energy_planned_j: f64,
    /// True when the plan does not move in slot k−1→k.
    pub waiting: bool,
}

/// The LOS state of a slot sample.
pub fn slot_los(s: &SlotSample) -> LosState {
    LosState {
        ap: s.los_ap,
        irs: s.los_irs,
    }
}

/// Receives what an episode does, as it happens. All methods default to doing nothing. `R` is
/// the replanner's record ([`crate::sim::Replanner::Record`]; `()` without replanning).
pub trait EpisodeObserver<R = ()> {
    /// Before the first step.
    fn start(&mut self, _start: &EpisodeStart<'_>) {}
    /// A telemetry sample.
    fn telemetry(&mut self, _t: &Telemetry) {}
    /// A slot sample (after the telemetry sample of the same time).
    fn slot(&mut self, _s: &SlotSample) {}
    /// A contact began (`end_s` is None) or ended.
    fn collision(&mut self, _c: &CollisionRecord, _t_s: f64) {}
    /// The remaining plan was replaced: `waypoints` is q_0..q_K now in force.
    fn replan(&mut self, _r: &R, _waypoints: &[Vec2]) {}
    /// The blockers at a telemetry sample (after its [`EpisodeObserver::telemetry`]; worlds
    /// with blockers only).
    fn blockers(&mut self, _t_s: f64, _blockers: &[BlockerSample<'_>]) {}
    /// The safety layer began to brake at `t_s` for `threat`.
    fn intervention(&mut self, _t_s: f64, _threat: &super::safety::Threat) {}
    /// After the last step.
    fn finish(&mut self, _e: &Episode<R>) {}
}

/// An observer that ignores everything.
impl<R> EpisodeObserver<R> for () {}

//! The episode's energy: what the drive draws (`EnergyMeter`), what the plan in force
//! charges over time (`PlannedEnergy`: eq. en_mot per slot plus the [`RampCost`] of the
//! velocity changes, if any), and where the two part ([`EnergyBreakdown`]).

use std::sync::Arc;

use serde::Serialize;

use super::episode::STICTION_SPEED_MPS;
use super::motor::{DcDrive, DriveOutput};
use crate::geometry::Vec2;
use crate::trajectory::ramp_window_s;
use crate::world::EnergyModel;

/// The energy a plan charges for the velocity changes of the blended reference
/// ([`crate::trajectory::Reference::blended`]), beyond eq. en_mot. The simulator spreads each
/// change's energy evenly over its ramp window ([`crate::trajectory::ramp_window_s`]) to plan
/// energy over time; it knows nothing else of how the energy is modelled.
pub trait RampCost: std::fmt::Debug + Send + Sync {
    /// The energy of each of the K′ + 1 velocity changes of the reference through `tail` =
    /// q_k..q_K (K′ = K − k slots of `slot_s`) from start velocity `v0`, in time order (J;
    /// empty for fewer than two waypoints).
    fn ramp_energies_j(&self, tail: &[Vec2], v0: Vec2, slot_s: f64) -> Vec<f64>;
}

/// Where the realised energy departs from eq. en_mot, step by step (J; the five parts sum to
/// realised − en_mot of the slots as executed, exactly up to rounding; with
/// `--energy-model drive` the planned acceleration term predicts copper + work + braking). In a moving slot the step's power is
/// P0 + α·F² + F·v∥ (+ the braking power not credited), and the plan's is P_plan = eq. en_mot
/// of the slot per second; with F_ss(v) = f_c + b·v the force that holds speed v (0 at rest)
/// and P_ss(v) = P0 + α·F_ss² + F_ss·v the steady power at v (= c1v² + c2v + c3 for v > 0):
///
/// P − P_plan = [P_ss(|v|) − P_plan] + α(F² − F_ss²) + (F·v∥ − F_ss·|v|) + braking.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct EnergyBreakdown {
    /// ∫ P_ss(|v|) − P_plan over the moving slots: the speed profile actually driven against
    /// the plan's constant speeds (a varying speed costs more than its mean: c1·v² is convex;
    /// a longer path costs more).
    pub speed_profile_j: f64,
    /// ∫ α(F² − F_ss²): copper loss of the forces beyond steady motion (accelerating,
    /// correcting tracking errors).
    pub copper_j: f64,
    /// ∫ F·v∥ − F_ss·|v|: mechanical work beyond friction, the kinetic energy the drive puts
    /// in (negative where friction alone would brake harder than the drive does).
    pub work_j: f64,
    /// ∫ (1 − η)·|V·i| over braking steps: braking energy not credited back.
    pub braking_j: f64,
    /// Realised minus planned energy of the waiting slots (the drive draws P0 at rest, the
    /// plan charges c3).
    pub waiting_j: f64,
}

impl EnergyBreakdown {
    /// The sum of the parts: realised energy − eq. en_mot of the plan (J); with the drive
    /// energy model, the planned acceleration term is part of it.
    pub fn total_j(&self) -> f64 {
        self.speed_profile_j + self.copper_j + self.work_j + self.braking_j + self.waiting_j
    }
}

/// The planned ramp energy over an episode's time (`EpisodeOptions::ramp_cost`):
/// each velocity change's β‖Δu‖² spread evenly over its ramp window, on top of `base` (what
/// was planned before the last replan).
#[derive(Debug, Clone, Default)]
struct PlannedRamps {
    base: f64,
    /// (start, end, energy) of each ramp.
    windows: Vec<(f64, f64, f64)>,
    total: f64,
}

impl PlannedRamps {
    /// The ramps of `tail` (q_k..q_K from time `t0_s`, starting at velocity `v0`; blends of
    /// 2·`tau_s`).
    fn of(
        cost: Option<&dyn RampCost>,
        tail: &[Vec2],
        t0_s: f64,
        v0: Vec2,
        (slot_s, tau_s): (f64, f64),
        base: f64,
    ) -> PlannedRamps {
        let Some(cost) = cost else {
            return PlannedRamps {
                base,
                windows: Vec::new(),
                total: base,
            };
        };
        let e = cost.ramp_energies_j(tail, v0, slot_s);
        let k = tail.len().saturating_sub(1);
        let windows: Vec<(f64, f64, f64)> = e
            .iter()
            .enumerate()
            .map(|(j, &ej)| {
                let (s, t) = ramp_window_s(j, k, t0_s, slot_s, tau_s);
                (s, t, ej)
            })
            .collect();
        PlannedRamps {
            base,
            total: base + e.iter().sum::<f64>(),
            windows,
        }
    }

    /// Planned acceleration energy up to time `t` (J).
    fn cum(&self, t: f64) -> f64 {
        self.windows.iter().fold(self.base, |acc, &(s, e, ej)| {
            acc + ej * ((t - s) / (e - s)).clamp(0.0, 1.0)
        })
    }

    /// Planned acceleration power at time `t` (W).
    fn power(&self, t: f64) -> f64 {
        self.windows
            .iter()
            .filter(|&&(s, e, _)| t >= s && t < e)
            .map(|&(s, e, ej)| ej / (e - s))
            .sum()
    }
}

/// The planned energy of the plan in force over the episode's time: eq. en_mot of each slot
/// (linear within the slot) and the planned ramp energy (linear over each ramp).
#[derive(Debug, Clone)]
pub(super) struct PlannedEnergy {
    model: EnergyModel,
    ramp_cost: Option<Arc<dyn RampCost>>,
    /// (Δt, τ): the slot length and half the blend width.
    ramp_times: (f64, f64),
    /// Eq. en_mot of each slot k → k + 1 by the plan in force when it began (J).
    slot_j: Vec<f64>,
    ramps: PlannedRamps,
    /// The planned ramp energy up to the last slot sample (J).
    ramps_at_slot: f64,
    /// Planned energy of the initial waypoints (J).
    pub initial_j: f64,
}

impl PlannedEnergy {
    /// The planned energy of `waypoints` from rest, with slots of `slot_s` and blends of
    /// `blend_s`.
    pub fn new(
        model: EnergyModel,
        ramp_cost: Option<Arc<dyn RampCost>>,
        waypoints: &[Vec2],
        slot_s: f64,
        blend_s: f64,
    ) -> PlannedEnergy {
        let ramp_times = (slot_s, 0.5 * blend_s);
        let slot_j = Self::slot_energies(model, waypoints, slot_s);
        let ramps = PlannedRamps::of(
            ramp_cost.as_deref(),
            waypoints,
            0.0,
            Vec2::zeros(),
            ramp_times,
            0.0,
        );
        let initial_j: f64 = slot_j.iter().sum::<f64>() + ramps.total;
        PlannedEnergy {
            model,
            ramp_cost,
            ramp_times,
            slot_j,
            ramps,
            ramps_at_slot: 0.0,
            initial_j,
        }
    }

    fn slot_energies(model: EnergyModel, w: &[Vec2], slot_s: f64) -> Vec<f64> {
        w.windows(2)
            .map(|w| model.slot_energy_j((w[1] - w[0]).norm(), slot_s))
            .collect()
    }

    /// The planned energy of slot k − 1 → k at its end `t_s` (J; 0 for k = 0): eq. en_mot and
    /// the part of the ramp energy since the previous slot sample.
    pub fn close_slot(&mut self, k: usize, t_s: f64) -> f64 {
        let e = if k == 0 {
            0.0
        } else {
            self.slot_j[k - 1] + (self.ramps.cum(t_s) - self.ramps_at_slot)
        };
        self.ramps_at_slot = self.ramps.cum(t_s);
        e
    }

    /// (Planned energy up to `t_s` (J), planned power at `t_s` (W)).
    pub fn so_far(&self, t_s: f64) -> (f64, f64) {
        let (slot_s, k_slots) = (self.ramp_times.0, self.slot_j.len());
        let cur = (t_s / slot_s).floor() as usize;
        let full: f64 = self.slot_j[..cur.min(k_slots)].iter().sum();
        let (partial, p_plan) = if cur < k_slots {
            let u = t_s / slot_s - cur as f64;
            (self.slot_j[cur] * u, self.slot_j[cur] / slot_s)
        } else {
            (0.0, 0.0)
        };
        (
            full + partial + self.ramps.cum(t_s),
            p_plan + self.ramps.power(t_s),
        )
    }

    /// The slot the physics step from `t_s` lies in, and eq. en_mot's power there (W).
    pub fn step_slot(&self, t_s: f64) -> (usize, f64) {
        let (slot_s, k_slots) = (self.ramp_times.0, self.slot_j.len());
        let cur = ((t_s / slot_s + 1e-9).floor() as usize).min(k_slots - 1);
        (cur, self.slot_j[cur] / slot_s)
    }

    /// The plan from slot `k` on is now `tail` = q_k..q_K from time `t_s` and velocity `v`;
    /// what was planned before is kept.
    pub fn replan(&mut self, k: usize, tail: &[Vec2], t_s: f64, v: Vec2) {
        self.ramps = PlannedRamps::of(
            self.ramp_cost.as_deref(),
            tail,
            t_s,
            v,
            self.ramp_times,
            self.ramps.cum(t_s),
        );
        let rest = Self::slot_energies(self.model, tail, self.ramp_times.0);
        self.slot_j.truncate(k);
        self.slot_j.extend(rest);
    }

    /// The planned energy of the slots as executed (J).
    pub fn total_j(&self) -> f64 {
        self.slot_j.iter().sum::<f64>() + self.ramps.total
    }

    /// The ramp energy in [`PlannedEnergy::total_j`] (J).
    pub fn ramps_j(&self) -> f64 {
        self.ramps.total
    }
}

/// The drive between the tracker and the physics: the force it delivers, its output held over
/// the step, and how often its limits cut the command.
#[derive(Debug, Clone)]
pub(super) struct DriveControl {
    /// The drive.
    pub drive: DcDrive,
    mass_kg: f64,
    /// The output of the last step (telemetry shows it).
    pub last_out: DriveOutput,
    /// Steps in which the drive limits cut the force.
    pub saturated_steps: usize,
    /// Share of the traction force lost to wheel slip.
    slip: f64,
}

/// What the drive does in one step.
#[derive(Debug, Clone, Copy)]
pub(super) struct DriveStep {
    /// The drive's output.
    pub out: DriveOutput,
    /// The unit direction of the force (zero without one).
    pub dir: Vec2,
    /// The force on the robot, drive plus friction (N).
    pub force: Vec2,
}

impl DriveControl {
    /// `drive` on a robot of `mass_kg` whose wheels lose the share `slip` of the traction
    /// force, at rest.
    pub fn new(drive: DcDrive, mass_kg: f64, slip: f64) -> DriveControl {
        DriveControl {
            last_out: DriveOutput {
                power_w: drive.electronics_power_w,
                ..DriveOutput::default()
            },
            drive,
            mass_kg,
            saturated_steps: 0,
            slip,
        }
    }

    /// The drive's answer to the commanded force `f_cmd` at velocity `v` over a step of `dt`.
    pub fn command(&mut self, f_cmd: Vec2, v: Vec2, dt: f64) -> DriveStep {
        let (drive, mass) = (&self.drive, self.mass_kg);
        let mut f_mag = f_cmd.norm();
        // Nearly at rest, a force near or below the Coulomb friction moves the robot only by a
        // creep toward the breakaway point; the drive does not spend current on it (a 10%
        // margin keeps the PD loop from hovering at f_c), so a settled robot draws only P0.
        if v.norm() < STICTION_SPEED_MPS && f_mag <= 1.1 * drive.coulomb_friction_n {
            f_mag = 0.0;
        }
        let dir = if f_cmd.norm() > 1e-12 {
            f_cmd / f_cmd.norm()
        } else {
            Vec2::zeros()
        };
        let out = drive.command(f_mag, v.dot(&dir));
        if out.saturated {
            self.saturated_steps += 1;
        }
        let f_drive = if self.slip > 0.0 {
            dir * (out.force_n * (1.0 - self.slip))
        } else {
            dir * out.force_n
        };
        // Friction (Coulomb + viscous) opposes the motion; discretised so that it can stop the
        // robot but never push it backwards (stiction at rest, exact at constant speed).
        let v_pred = v + f_drive * (dt / mass);
        let sp = v_pred.norm();
        let f_fric = if sp > 1e-12 {
            let mag = drive.friction_n(v.norm()).min(mass * sp / dt);
            -v_pred * (mag / sp)
        } else {
            Vec2::zeros()
        };
        DriveStep {
            out,
            dir,
            force: f_drive + f_fric,
        }
    }
}

/// The realised energy ∫(V·i + P0) dt, what braking credited back, and the breakdown against
/// the plan.
#[derive(Debug, Clone, Default)]
pub(super) struct EnergyMeter {
    alpha: f64,
    eta: f64,
    /// Realised energy so far (J).
    pub energy_j: f64,
    /// Energy credited back while braking (J, ≤ 0).
    pub regenerated_j: f64,
    /// The realised energy at the last slot sample (J).
    energy_at_slot_j: f64,
    /// Realised − planned energy by cause.
    pub breakdown: EnergyBreakdown,
}

impl EnergyMeter {
    /// For a drive of copper coefficient `alpha` crediting braking at `eta`.
    pub fn new(alpha: f64, eta: f64) -> EnergyMeter {
        EnergyMeter {
            alpha,
            eta,
            ..EnergyMeter::default()
        }
    }

    /// The realised energy since the previous slot sample (J).
    pub fn close_slot(&mut self) -> f64 {
        let e = self.energy_j - self.energy_at_slot_j;
        self.energy_at_slot_j = self.energy_j;
        e
    }

    /// Adds a step of `dt` of `drive` giving `step` at velocity `v`, against the planned power
    /// `p_plan` of its slot (`waiting`: the plan does not move in it).
    pub fn add_step(
        &mut self,
        drive: &DcDrive,
        step: &DriveStep,
        v: Vec2,
        dt: f64,
        (p_plan, waiting): (f64, bool),
    ) {
        let (out, dir, alpha, breakdown) = (step.out, step.dir, self.alpha, &mut self.breakdown);
        // ∫(V·i + P0) dt with the drive's output held over the step (the current follows the
        // voltage at once, the force is constant over the step); braking power V·i < 0 is
        // credited at robot.drive.regen_efficiency.
        let p_motor = out.power_w - drive.electronics_power_w;
        let credited = if p_motor < 0.0 {
            self.eta * p_motor
        } else {
            p_motor
        };
        self.energy_j += (drive.electronics_power_w + credited) * dt;
        self.regenerated_j += credited.min(0.0) * dt;
        // The step's part of realised − planned energy, by cause (EnergyBreakdown).
        if waiting {
            breakdown.waiting_j += (drive.electronics_power_w + credited - p_plan) * dt;
        } else {
            let speed = v.norm();
            let f_ss = if speed > STICTION_SPEED_MPS {
                drive.friction_n(speed)
            } else {
                0.0
            };
            let p_ss = drive.electronics_power_w + alpha * f_ss * f_ss + f_ss * speed;
            breakdown.speed_profile_j += (p_ss - p_plan) * dt;
            breakdown.copper_j += alpha * (out.force_n * out.force_n - f_ss * f_ss) * dt;
            breakdown.work_j += (out.force_n * v.dot(&dir) - f_ss * speed) * dt;
            breakdown.braking_j += (credited - p_motor) * dt;
        }
    }
}

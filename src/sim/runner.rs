//! The episode runner: the parts of a closed-loop episode, each owning its state, and a
//! [`EpisodeRunner::step`] that hands each phase of a physics step exactly the parts it
//! touches.

use super::contacts::{ClearanceMeter, ContactLog};
use super::energy::{DriveControl, EnergyMeter, PlannedEnergy};
use super::episode::{Episode, EpisodeOptions, SimError, STICTION_SPEED_MPS, WAITING_SLOT_M};
use super::motor::DcDrive;
use super::observer::{EpisodeObserver, EpisodeStart, SlotSample, Telemetry};
use super::physics::{Contact, PhysicsScene};
use super::radio_meter::RadioMeter;
use super::replanning::{PlanInForce, Replanner, SlotState};
use super::scenario::ScenarioState;
use super::tracker::Tracker;
use crate::geometry::Vec2;
use crate::radio::{paper_average_rate_bps, Link, RadioEnv};
use crate::world::World;

/// The fixed timing of an episode.
#[derive(Debug, Clone, Copy)]
pub(super) struct Clock {
    /// Physics step (s).
    pub dt: f64,
    /// Slot length Δt (s).
    pub slot_s: f64,
    /// K.
    pub k_slots: usize,
    /// Physics steps of the episode.
    pub steps: usize,
    /// Physics steps per telemetry sample.
    tel_every: usize,
}

impl Clock {
    /// The time after `n` steps (s).
    fn time(&self, n: usize) -> f64 {
        n as f64 * self.dt
    }

    /// The step of slot time k·Δt.
    fn slot_step(&self, k: usize) -> usize {
        ((k as f64 * self.slot_s) / self.dt).round() as usize
    }
}

/// The tracking error of the robot against its reference.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct TrackingError {
    sum_sq: f64,
    max_m: f64,
    max_at_waypoint_m: f64,
}

impl TrackingError {
    /// Adds the error of position `q` against the reference `q_ref` (m, returned).
    fn measure(&mut self, q: Vec2, q_ref: Vec2) -> f64 {
        let err = (q - q_ref).norm();
        self.sum_sq += err * err;
        self.max_m = self.max_m.max(err);
        err
    }
}

/// The slot samples taken so far, the next slot time, and the headings telemetry holds while
/// at rest.
#[derive(Debug, Clone)]
pub(super) struct SlotSampler {
    next_slot: usize,
    slots: Vec<SlotSample>,
    heading_rad: f64,
    ref_heading_rad: f64,
}

impl SlotSampler {
    /// True when step `n` is the next slot time.
    fn is_slot_step(&self, clock: &Clock, n: usize) -> bool {
        self.next_slot <= clock.k_slots && n == clock.slot_step(self.next_slot)
    }

    /// Updates the held headings from the velocities `v` and `v_ref`.
    fn headings(&mut self, v: Vec2, v_ref: Vec2) -> (f64, f64) {
        if v.norm() > STICTION_SPEED_MPS {
            self.heading_rad = v.y.atan2(v.x);
        }
        if v_ref.norm() > STICTION_SPEED_MPS {
            self.ref_heading_rad = v_ref.y.atan2(v_ref.x);
        }
        (self.heading_rad, self.ref_heading_rad)
    }
}

/// What a step measured of the state after n steps.
#[derive(Debug, Clone, Copy)]
struct Measured {
    t: f64,
    q: Vec2,
    v: Vec2,
    q_ref: Vec2,
    v_ref: Vec2,
    err: f64,
    clearance: Option<f64>,
    block: usize,
    link: Link,
    /// The robot's estimate of its position.
    q_est: Vec2,
    /// The reference time τ (t without the safety layer).
    tau: f64,
    /// Which rays the blockers leave clear.
    blocker_clear: crate::radio::LosState,
    /// The reference clock's rate (the safety layer's s).
    scale: f64,
}

/// A closed-loop episode in progress (module docs).
pub(super) struct EpisodeRunner<'w, R> {
    world: &'w World,
    opts: &'w EpisodeOptions,
    clock: Clock,
    scene: PhysicsScene,
    tracker: Tracker,
    drive: DriveControl,
    plan: PlanInForce,
    planned: PlannedEnergy,
    radio: RadioMeter,
    energy: EnergyMeter,
    contacts: ContactLog,
    clearance: ClearanceMeter,
    tracking: TrackingError,
    sampler: SlotSampler,
    replans: Vec<R>,
    scenario: ScenarioState,
}

impl<'w, R> EpisodeRunner<'w, R> {
    /// The episode of `world` tracking `waypoints` (checked by the caller: at least two, all
    /// finite) from rest at q_0.
    pub fn new(
        world: &'w World,
        waypoints: &[Vec2],
        opts: &'w EpisodeOptions,
    ) -> Result<Self, SimError> {
        let (slot_s, dt, blend_s) = (world.mission.slot_s, world.sim.step_s, world.sim.blend_s);
        let drive = DcDrive::from_energy_model(&world.robot.energy, &world.robot.drive)?;
        let plan = PlanInForce::new(waypoints, slot_s, blend_s);
        let k_slots = plan.reference.slots();
        let clock = Clock {
            dt,
            slot_s,
            k_slots,
            steps: (plan.reference.duration_s() / dt).round() as usize,
            tel_every: ((1.0 / (world.sim.telemetry_hz * dt)).round() as usize).max(1),
        };
        let scenario = ScenarioState::new(world, opts.seed, opts.safety.is_on());
        let mut scene = PhysicsScene::new(world, waypoints[0] + scenario.drawn.initial_error());
        scenario.place(&mut scene);
        // Headings are held while the robot (or its reference) is at rest: it starts facing
        // its first move, and a stop does not snap it to 0.
        let first_move = waypoints
            .windows(2)
            .map(|w| w[1] - w[0])
            .find(|d| d.norm() > WAITING_SLOT_M);
        let heading_rad = first_move.map_or(0.0, |d| d.y.atan2(d.x));
        // The tracker is built on the model (nominal mass and friction); the body and the
        // drive are this episode's robot.
        let tracker = Tracker::new(
            opts.gains,
            scene.mass_kg(),
            drive.coulomb_friction_n,
            drive.viscous_friction_nspm,
        );
        scene.add_payload(scenario.drawn.payload_kg);
        let mass = scene.mass_kg();
        let drive = scenario.drawn.apply(&drive);
        let energy_model = world.robot.energy;
        let ramp_cost = opts.ramp_cost.clone();
        Ok(EpisodeRunner {
            world,
            opts,
            clock,
            tracker,
            planned: PlannedEnergy::new(energy_model, ramp_cost, waypoints, slot_s, blend_s),
            radio: RadioMeter::new(
                RadioEnv::new(world),
                opts.seed,
                world.radio.coherence_s,
                k_slots,
            ),
            energy: EnergyMeter::new(drive.alpha(), world.robot.drive.regen_efficiency),
            drive: DriveControl::new(drive, mass, scenario.drawn.wheel_slip),
            contacts: ContactLog::default(),
            clearance: ClearanceMeter::new(world.robot.radius_m),
            tracking: TrackingError::default(),
            sampler: SlotSampler {
                next_slot: 0,
                slots: Vec::with_capacity(k_slots + 1),
                heading_rad,
                ref_heading_rad: heading_rad,
            },
            replans: Vec::new(),
            scene,
            plan,
            scenario,
        })
    }

    /// Runs every step, then summarises.
    pub fn run<P>(
        mut self,
        waypoints: &[Vec2],
        observer: &mut dyn EpisodeObserver<R>,
        replanner: &mut P,
    ) -> Result<Episode<R>, SimError>
    where
        P: Replanner<Record = R> + ?Sized,
    {
        observer.start(&EpisodeStart {
            world: self.world,
            waypoints,
            drive: &self.drive.drive,
            polygons: self.scene.polygons(),
            steps: self.clock.steps,
        });
        for n in 0..=self.clock.steps {
            self.step(n, observer, replanner)?;
        }
        let episode = self.finish();
        observer.finish(&episode);
        Ok(episode)
    }

    /// Physics step `n`: measures the state after n steps (samples, slot sample, replan), then,
    /// unless it is the last, integrates the radio and moves the robot over [t_n, t_n+1).
    fn step<P>(
        &mut self,
        n: usize,
        observer: &mut dyn EpisodeObserver<R>,
        replanner: &mut P,
    ) -> Result<(), SimError>
    where
        P: Replanner<Record = R> + ?Sized,
    {
        let clock = self.clock;
        let t = clock.time(n);
        let (q, v) = (self.scene.position(), self.scene.velocity());
        let q_est = self.scenario.estimator.observe(t, q);
        let (tau, scale) = self.scenario.safety.update(
            t,
            (q_est, v),
            &self.plan.reference,
            &self.scenario.blockers,
            clock.dt,
        );
        if let Some(threat) = self.scenario.safety.take_intervention() {
            observer.intervention(t, &threat);
        }
        let (q_ref, v_ref) = self.plan.reference.at(tau);
        let v_ref = if scale == 1.0 { v_ref } else { v_ref * scale };
        let err = self.tracking.measure(q, q_ref);
        let is_slot = self.sampler.is_slot_step(&clock, n);
        let sampled = is_slot || n.is_multiple_of(clock.tel_every) || n == clock.steps;
        let clearance = self.clearance.measure(&self.world.obstacles, q, t, sampled);
        let block = self.radio.enter_block(t);
        // The links at the state after n steps: for the throughput integral (every step but
        // the last) and the samples; the blockers block rays like the obstacles.
        let (link, blocker_clear) = self
            .radio
            .env
            .link_among(q, self.scenario.blockers.cylinders());
        self.scenario
            .measure_clearance(q, self.world.robot.radius_m, t);
        let mut m = Measured {
            t,
            q,
            v,
            q_ref,
            v_ref,
            err,
            clearance,
            block,
            link,
            q_est,
            tau,
            blocker_clear,
            scale,
        };
        if sampled {
            self.sample(&m, is_slot, observer);
        }
        if is_slot {
            let k = self.sampler.next_slot;
            self.sampler.next_slot += 1;
            if k >= 1 && k < clock.k_slots {
                if let Some((q_ref, v_ref)) = self.replan_at(k, &m, observer, replanner)? {
                    (m.q_ref, m.v_ref) = (q_ref, v_ref);
                }
            }
        }
        if n == clock.steps {
            return Ok(());
        }
        // Throughput over [t_n, t_n + dt): the rate at the state after n steps with the fading
        // of the coherence block containing t_n (rectangle rule; the position moves < 2 cm per
        // 5 ms step at 3 m/s).
        self.radio.integrate(&link, clock.dt);
        if !blocker_clear.ap {
            self.scenario.blockage_s += clock.dt;
        }
        if self.opts.cancel.is_cancelled() {
            return Err(SimError::Interrupted { t_s: t });
        }
        self.move_robot(n, &m, observer);
        Ok(())
    }

    /// The telemetry sample of `m`, and at a slot time the slot sample, to `observer`.
    fn sample(&mut self, m: &Measured, is_slot: bool, observer: &mut dyn EpisodeObserver<R>) {
        let (snr, rate) = self.radio.realised(&m.link);
        if is_slot {
            let slot = self.slot_sample(m, snr, rate);
            self.sampler.slots.push(slot);
        }
        let (heading_rad, ref_heading_rad) = self.sampler.headings(m.v, m.v_ref);
        let (energy_planned_j, power_planned_w) = self.planned.so_far(m.t);
        let (clock, radio, out) = (&self.clock, &self.radio, &self.drive.last_out);
        let room = self.world.room_m;
        let tel = Telemetry {
            t_s: m.t,
            slot: ((m.t / clock.slot_s + 1e-9).floor() as usize).min(clock.k_slots),
            fading_block: m.block,
            x_m: m.q.x,
            y_m: m.q.y,
            ref_x_m: m.q_ref.x,
            ref_y_m: m.q_ref.y,
            speed_mps: m.v.norm(),
            ref_speed_mps: m.v_ref.norm(),
            heading_rad,
            ref_heading_rad,
            voltage_v: out.voltage_v,
            current_a: out.current_a,
            power_w: out.power_w,
            power_planned_w,
            energy_j: self.energy.energy_j,
            energy_planned_j,
            snr_db: 10.0 * snr.max(1e-30).log10(),
            rate_bps: rate,
            avg_rate_bps: paper_average_rate_bps(&radio.slot_rates),
            throughput_bps: if m.t > 0.0 { radio.bits / m.t } else { rate },
            rate_min_bps: self.world.mission.rate_min_bps,
            los_ap: m.link.los.ap,
            los_irs: m.link.los.irs,
            clearance_m: m
                .clearance
                .unwrap_or((room[0].powi(2) + room[1].powi(2)).sqrt()),
            tracking_error_m: m.err,
            saturated: out.saturated,
            est_x_m: m.q_est.x,
            est_y_m: m.q_est.y,
            speed_scale: m.scale,
            braking: self.scenario.safety.braking(),
            ap_blocked_by_blocker: !m.blocker_clear.ap,
            irs_blocked_by_blocker: !m.blocker_clear.irs,
        };
        observer.telemetry(&tel);
        self.scenario.report(m.t, observer);
        if is_slot {
            if let Some(s) = self.sampler.slots.last() {
                observer.slot(s);
            }
        }
    }

    /// The slot sample k = next slot of `m`, with the realised `snr` and `rate`.
    fn slot_sample(&mut self, m: &Measured, snr: f64, rate: f64) -> SlotSample {
        let k = self.sampler.next_slot;
        let wps = &self.plan.waypoints;
        let map_rate = self.radio.add_slot(&m.link, rate);
        let e_slot = self.energy.close_slot();
        let e_plan = self.planned.close_slot(k, m.t);
        let (e_slot, waiting) = if k == 0 {
            (0.0, false)
        } else {
            (e_slot, self.plan.is_waiting(k - 1))
        };
        let tracking = &mut self.tracking;
        tracking.max_at_waypoint_m = tracking.max_at_waypoint_m.max((m.q - wps[k]).norm());
        SlotSample {
            k,
            t_s: m.t,
            position: [m.q.x, m.q.y],
            waypoint: [wps[k].x, wps[k].y],
            los_ap: m.link.los.ap,
            los_irs: m.link.los.irs,
            snr,
            rate_bps: rate,
            map_rate_bps: map_rate,
            energy_j: e_slot,
            energy_planned_j: e_plan,
            waiting,
        }
    }

    /// Asks `replanner` at slot boundary `k` (state `m`); on a new plan, puts it in force and
    /// returns the new reference's position and velocity at `m.t`.
    fn replan_at<P>(
        &mut self,
        k: usize,
        m: &Measured,
        observer: &mut dyn EpisodeObserver<R>,
        replanner: &mut P,
    ) -> Result<Option<(Vec2, Vec2)>, SimError>
    where
        P: Replanner<Record = R> + ?Sized,
    {
        let (q_plan, _) = self.plan.reference.at(m.t);
        let state = SlotState {
            k,
            t_s: m.t,
            deviation_m: (m.q_est - q_plan).norm(),
            position: m.q_est,
            velocity: m.v,
            bits_delivered: self.radio.bits,
            waypoints: &self.plan.waypoints,
        };
        let Some(new) = replanner.replan(&state) else {
            return Ok(None);
        };
        self.plan.replace_from(k, &new.waypoints, m.v)?;
        self.planned.replan(k, &self.plan.waypoints[k..], m.t, m.v);
        observer.replan(&new.record, &self.plan.waypoints);
        self.replans.push(new.record);
        self.scenario.safety.restart();
        Ok(Some(self.plan.reference.at(m.t)))
    }

    /// Control over [t_n, t_n+1): the tracker's force through the drive, the energy it draws,
    /// the physics step and the contacts after it.
    fn move_robot(&mut self, n: usize, m: &Measured, observer: &mut dyn EpisodeObserver<R>) {
        let (t, q, v, dt) = (m.t, m.q_est, m.v, self.clock.dt);
        let f_cmd = if self.scenario.safety.holding() {
            // Stopped by the safety layer: hold where the robot is, rather than let the
            // position loop creep it onto the frozen reference point (which may be the unsafe
            // one).
            self.tracker.force(q, Vec2::zeros(), q, v)
        } else if self.plan.is_blended() {
            let a_ref = self.plan.reference.acceleration(m.tau);
            let a_ref = if m.scale == 1.0 {
                a_ref
            } else {
                a_ref * (m.scale * m.scale)
            };
            self.tracker
                .force_with_acceleration(m.q_ref, m.v_ref, a_ref, q, v)
        } else {
            self.tracker.force(m.q_ref, m.v_ref, q, v)
        };
        let step = self
            .drive
            .command(self.scenario.estimator.rotate(f_cmd), v, dt);
        let (cur, p_plan) = self.planned.step_slot(t);
        let waiting = self.plan.is_waiting(cur);
        self.energy
            .add_step(&self.drive.drive, &step, v, dt, (p_plan, waiting));
        self.drive.last_out = step.out;
        let t1 = (n + 1) as f64 * dt;
        self.scenario
            .advance(&mut self.scene, t1, dt, self.world.robot.radius_m);
        let touching: Vec<(Contact, f64)> = self.scene.step(step.force);
        self.contacts.update(touching, (t1, v.norm()), observer);
    }

    /// What happened, after the last step.
    fn finish(self) -> Episode<R> {
        let (clock, radio, contacts) = (self.clock, &self.radio, &self.contacts.collisions);
        let duration_s = clock.steps as f64 * clock.dt;
        let avg_real = radio.bits / duration_s;
        let avg = self
            .opts
            .averaging
            .unwrap_or(crate::rate_model::Averaging::Paper);
        let slots = self.sampler.slots;
        let waiting: Vec<&SlotSample> = slots.iter().filter(|s| s.waiting).collect();
        let rate_min_bps = self.world.mission.rate_min_bps;
        let min_clear = self.clearance.min;
        let drive = self.drive.drive;
        Episode {
            step_s: clock.dt,
            sim_steps: clock.steps,
            slot_s: clock.slot_s,
            energy_realised_j: self.energy.energy_j,
            energy_planned_j: self.planned.total_j(),
            energy_planned_acceleration_j: self.planned.ramps_j(),
            energy_planned_initial_j: self.planned.initial_j,
            replans: self.replans,
            energy_breakdown: self.energy.breakdown,
            energy_regenerated_j: self.energy.regenerated_j,
            waiting_slots: waiting.len(),
            energy_waiting_realised_j: waiting.iter().map(|s| s.energy_j).sum(),
            energy_waiting_planned_j: waiting.iter().map(|s| s.energy_planned_j).sum(),
            electronics_power_w: drive.electronics_power_w,
            avg_rate_bps_realised: avg_real,
            avg_rate_bps_map: radio.map_bits / duration_s,
            bits_delivered: radio.bits,
            avg_rate_bps_realised_waypoints: avg.average(&radio.slot_rates),
            avg_rate_bps_map_waypoints: avg.average(&radio.map_rates),
            rate_min_bps,
            qos_met: avg_real >= rate_min_bps,
            obstacle_collisions: contacts
                .iter()
                .filter(|c| matches!(c.contact, Contact::Obstacle(_)))
                .count(),
            wall_collisions: contacts
                .iter()
                .filter(|c| matches!(c.contact, Contact::Wall(_)))
                .count(),
            blocker_collisions: contacts
                .iter()
                .filter(|c| matches!(c.contact, Contact::Blocker(_)) && c.is_collision())
                .count(),
            passive_contacts: contacts.iter().filter(|c| !c.is_collision()).count(),
            min_clearance_blockers_m: self.scenario.min_clearance_blockers.map(|(c, _)| c),
            blockage_s: self.scenario.blockage_s,
            stopped_s: self.scenario.safety.stopped_s,
            safety_interventions: self.scenario.safety.interventions,
            reference_delay_s: self.scenario.safety.delay_s,
            disturbance: (!self.world.disturbance.is_nominal()).then_some(self.scenario.drawn),
            first_collision_s: contacts
                .iter()
                .find(|c| c.is_collision())
                .map(|c| c.start_s),
            deepest_penetration_m: contacts.iter().map(|c| c.max_depth_m).fold(0.0, f64::max),
            collisions: self.contacts.collisions,
            min_clearance_m: min_clear.map(|(c, _)| c),
            min_clearance_s: min_clear.map(|(_, t)| t),
            rms_tracking_error_m: (self.tracking.sum_sq / (clock.steps + 1) as f64).sqrt(),
            max_tracking_error_m: self.tracking.max_m,
            max_waypoint_error_m: self.tracking.max_at_waypoint_m,
            final_error_m: (self.scene.position() - self.plan.waypoints[clock.k_slots]).norm(),
            saturated_steps: self.drive.saturated_steps,
            slots,
            drive,
        }
    }
}

//! [`Problem`]: what the planner needs of a world and nothing else, P3's data: the room, the
//! robot (start, goal, radius, v_max, the energy model c1..c3), the mission (K, Δt, r_min),
//! the planner settings, the AP and IRS sites, the obstacles (true ones for LOS, planning ones
//! for Con_Ob) and the exact radio environment for the map rates of the MR initial path.
//!
//! Built once from a validated [`World`]; changing r_min ([`Problem::with_rate_min_bps`])
//! copies it and re-validates nothing, which the QoS margin search relies on.

use super::EnergyModelKind;
use crate::geometry::shadow::{shadows_of, Shadow};
use crate::geometry::{EllipticCylinder, Vec2};
use crate::radio::RadioEnv;
use crate::world::{AccessPoint, Irs, Mission, PlannerSettings, Radio, Robot, World};

use super::accel::AccelerationCost;
use crate::world::{planning_obstacle, planning_radius_m};

/// The planning problem P3 of a world.
#[derive(Debug, Clone)]
pub struct Problem {
    /// Room width and depth (m).
    pub room_m: [f64; 2],
    /// The robot: start, goal, radius, v_max, antenna height, energy model.
    pub robot: Robot,
    /// The access point.
    pub access_point: AccessPoint,
    /// The IRS.
    pub irs: Irs,
    /// Radio parameters (the bandwidth enters P4's rate row).
    pub radio: Radio,
    /// K, Δt and r_min.
    pub mission: Mission,
    /// d_s, trust region, iteration limit, tolerance, graph resolution.
    pub planner: PlannerSettings,
    /// The true obstacles (LOS).
    pub obstacles: Vec<EllipticCylinder>,
    /// The obstacles as the planner sees them: each scaled about its centre so that the
    /// planner's constraint (q−q_c)ᵀP⁻¹(q−q_c) ≥ d_s keeps the robot's *disc* clear, not just
    /// its centre ([`planning_obstacle`]). For obstacles whose smaller semi-axis is at least
    /// r/(√d_s − 1) (all of the paper's) this is the obstacle itself, bit for bit.
    pub planning_obstacles: Vec<EllipticCylinder>,
    /// The exact radio environment (mean map rates at the graph nodes and waypoints).
    pub env: RadioEnv,
    /// The obstacles' shadows seen from the robot antenna (DESIGN §6.2): `[AP, IRS]`, each
    /// the shadows of the obstacles that cast one.
    pub shadows: [Vec<Shadow>; 2],
    /// The acceleration term of the planned energy ([`super::accel`]); `None`: eq. en_mot
    /// alone, the paper's energy (`--energy-model paper`, or a linear reference).
    pub acceleration: Option<AccelerationCost>,
    /// The velocity blend of the reference the simulated robot tracks (`sim.blend_s` > 0),
    /// which a LOS-aware promise samples ([`super::promise::Blend`]).
    pub reference_blend: Option<super::promise::Blend>,
    /// The episode time at which this problem's first slot starts (s): 0 for a whole episode,
    /// k·Δt for the remaining slots after boundary k ([`Problem::remaining`]). It places the
    /// samples in the simulation's fading blocks ([`Problem::fading_blocks`]).
    pub time_origin_s: f64,
}

impl Problem {
    /// The planning problem of a validated world.
    pub fn from_world(w: &World) -> Problem {
        let env = RadioEnv::new(w);
        Problem {
            room_m: w.room_m,
            robot: w.robot.clone(),
            access_point: w.access_point,
            irs: w.irs,
            radio: w.radio,
            mission: w.mission,
            planner: w.planner,
            obstacles: w.obstacles.clone(),
            planning_obstacles: w
                .obstacles
                .iter()
                .map(|o| {
                    planning_obstacle(o, planning_radius_m(w.robot.radius_m), w.planner.safety)
                })
                .collect(),
            shadows: [env.ap, env.irs].map(|site| {
                shadows_of(&w.obstacles, site, w.robot.antenna_height_m)
                    .into_iter()
                    .map(|(_, s)| s)
                    .collect()
            }),
            env,
            acceleration: AccelerationCost::of_world(w),
            reference_blend: (w.sim.blend_s > 0.0).then(|| super::promise::Blend {
                tau_s: 0.5 * w.sim.blend_s,
                slot_s: w.mission.slot_s,
                v0: Vec2::zeros(),
            }),
            time_origin_s: 0.0,
        }
    }

    /// The fading blocks the simulation draws over this problem's slots: blocks of
    /// `radio.coherence_s` from the episode's start, this problem's slot 0 at
    /// [`Problem::time_origin_s`].
    pub fn fading_blocks(&self) -> super::promise::FadingBlocks {
        super::promise::FadingBlocks {
            origin_s: self.time_origin_s,
            slot_s: self.mission.slot_s,
            coherence_s: self.radio.coherence_s,
        }
    }

    /// The planned energy of `waypoints` (J): eq. en_mot, plus the acceleration term when
    /// the problem has one.
    pub fn path_energy_j(&self, waypoints: &[Vec2]) -> f64 {
        let e = self
            .robot
            .energy
            .path_energy_j(waypoints, self.mission.slot_s);
        match &self.acceleration {
            Some(a) => e + a.energy_j(waypoints, self.mission.slot_s),
            None => e,
        }
    }

    /// The acceleration term of `waypoints` (J; 0 without one).
    pub fn acceleration_energy_j(&self, waypoints: &[Vec2]) -> f64 {
        self.acceleration
            .as_ref()
            .map_or(0.0, |a| a.energy_j(waypoints, self.mission.slot_s))
    }

    /// The same problem planned on `model`'s energy: [`EnergyModelKind::Paper`] drops the
    /// acceleration term.
    pub fn with_energy_model(&self, model: EnergyModelKind) -> std::borrow::Cow<'_, Problem> {
        match (model, &self.acceleration) {
            (EnergyModelKind::Paper, Some(_)) => {
                let mut p = self.clone();
                p.acceleration = None;
                std::borrow::Cow::Owned(p)
            }
            _ => std::borrow::Cow::Borrowed(self),
        }
    }

    /// The same problem with r_min = `rate_min_bps` (bit/s); nothing else changes and nothing
    /// is validated again.
    pub fn with_rate_min_bps(&self, rate_min_bps: f64) -> Problem {
        let mut p = self.clone();
        p.mission.rate_min_bps = rate_min_bps;
        p
    }

    /// The problem of the remaining slots of an episode (receding horizon): from `start` (the
    /// robot's true position, moving at `velocity`) to the same goal in `slots` slots, averaging
    /// `rate_min_bps` over them, starting (K − `slots`)·Δt later in the episode (the fading
    /// blocks, [`Problem::time_origin_s`]). Nothing else changes and nothing is validated again.
    pub fn remaining(
        &self,
        start: Vec2,
        velocity: Vec2,
        slots: usize,
        rate_min_bps: f64,
    ) -> Problem {
        let mut p = self.clone();
        if let Some(a) = &mut p.acceleration {
            a.v0 = velocity;
        }
        if let Some(b) = &mut p.reference_blend {
            b.v0 = velocity;
        }
        p.robot.start_m = start;
        p.time_origin_s = self.time_origin_s
            + self.mission.timeslots.saturating_sub(slots) as f64 * self.mission.slot_s;
        p.mission.timeslots = slots;
        p.mission.rate_min_bps = rate_min_bps;
        p
    }

    /// D_max = v_max·Δt (m).
    pub fn d_max_m(&self) -> f64 {
        self.mission.d_max_m(self.robot.v_max_mps)
    }

    /// True when `q` is outside every inflated planning ellipse, (q−q_c)ᵀP⁻¹(q−q_c) ≥ d_s
    /// (Con_Ob), i.e. the robot's disc centred at `q` keeps clear of every obstacle.
    pub fn is_free(&self, q: Vec2) -> bool {
        self.planning_obstacles
            .iter()
            .all(|o| o.quad_form(q) >= self.planner.safety)
    }
}

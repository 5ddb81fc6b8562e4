//! The validator: every value of a parsed world file checked against its allowed range and
//! against the geometry (inside the room, clear of the obstacles, below the AP, the AP and IRS
//! at least the 1 m reference distance of the path loss above or below the robot antenna:
//! [`super::MIN_SITE_HEIGHT_GAP_M`]); the first problem becomes a [`WorldError`] naming the
//! file, the field with its line and column, and the problem.
use std::fmt;
use std::path::Path;

use super::inflate::{planning_obstacle, planning_radius_m};
use super::locate::locate_field;
use super::*;
use crate::geometry::{EllipticCylinder, Vec2};

mod scenario;

pub use scenario::MAX_BLOCKER_SPEED_MPS;

pub(super) struct Validator<'a> {
    pub(super) file: &'a Path,
    pub(super) text: &'a str,
}

impl Validator<'_> {
    fn err(&self, field: &str, problem: impl fmt::Display) -> WorldError {
        let (line, column) = locate_field(self.text, field).unzip();
        WorldError::Invalid {
            file: self.file.to_path_buf(),
            field: field.to_string(),
            line,
            column,
            problem: problem.to_string(),
        }
    }

    fn finite(&self, field: &str, x: f64) -> Result<f64, WorldError> {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(field, format!("must be a finite number, got {x}")))
        }
    }

    fn positive(&self, field: &str, x: f64) -> Result<f64, WorldError> {
        self.finite(field, x)?;
        if x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(field, format!("must be greater than zero, got {x}")))
        }
    }

    fn non_negative(&self, field: &str, x: f64) -> Result<f64, WorldError> {
        self.finite(field, x)?;
        if x >= 0.0 {
            Ok(x)
        } else {
            Err(self.err(field, format!("must not be negative, got {x}")))
        }
    }

    fn pair(&self, field: &str, p: [f64; 2]) -> Result<Vec2, WorldError> {
        self.finite(field, p[0])?;
        self.finite(field, p[1])?;
        Ok(v2(p))
    }

    fn int_range(&self, field: &str, x: i64, lo: i64, hi: i64) -> Result<i64, WorldError> {
        if x < lo || x > hi {
            Err(self.err(
                field,
                format!("must be an integer from {lo} to {hi}, got {x}"),
            ))
        } else {
            Ok(x)
        }
    }

    /// Every check of a parsed file, section by section in the order of the file; the first
    /// problem is the error.
    pub(super) fn check(&self, f: &WorldFile) -> Result<(), WorldError> {
        self.check_name(f)?;
        let room = self.check_room(f)?;
        let robot = self.check_robot(f, room)?;
        let sites = self.check_sites(f, room, &robot)?;
        self.check_radio(f)?;
        self.check_radio_map(f, room)?;
        let mission = self.check_mission(f, &robot)?;
        let ds = self.check_planner(f, room)?;
        self.check_sim(f, mission)?;
        let built = self.check_obstacles(f, room, &sites)?;
        self.check_clearances(&built, &robot, &sites, ds)?;
        self.check_scenario(f, room, &robot, &sites, &built)
    }

    /// `name`: not empty, and usable in a file name.
    fn check_name(&self, f: &WorldFile) -> Result<(), WorldError> {
        if f.name.trim().is_empty() {
            return Err(self.err("name", "must not be empty"));
        }
        if f.name.contains(['/', '\\', '\0']) {
            return Err(self.err("name", "must not contain '/', '\\' or NUL (it names files)"));
        }
        Ok(())
    }

    /// `room`: its size.
    fn check_room(&self, f: &WorldFile) -> Result<CheckedRoom, WorldError> {
        let w = self.positive("room.size_m", f.room.size_m[0])?;
        let h = self.positive("room.size_m", f.room.size_m[1])?;
        Ok(CheckedRoom { w, h })
    }

    /// `robot`: its body, energy model and drive, and its start and goal inside the room.
    fn check_robot(&self, f: &WorldFile, room: CheckedRoom) -> Result<CheckedRobot, WorldError> {
        let CheckedRoom { w, h } = room;
        let r = &f.robot;
        let start = self.pair("robot.start_m", r.start_m)?;
        let goal = self.pair("robot.goal_m", r.goal_m)?;
        let z_r = self.non_negative("robot.antenna_height_m", r.antenna_height_m)?;
        let radius = self.positive("robot.radius_m", r.radius_m)?;
        self.positive("robot.mass_kg", r.mass_kg)?;
        let v_max = self.positive("robot.v_max_mps", r.v_max_mps)?;
        self.positive("robot.energy.c1", r.energy.c1)?;
        self.non_negative("robot.energy.c2", r.energy.c2)?;
        self.non_negative("robot.energy.c3", r.energy.c3)?;
        self.positive(
            "robot.drive.viscous_friction_nspm",
            r.drive.viscous_friction_nspm,
        )?;
        self.positive("robot.drive.voltage_max_v", r.drive.voltage_max_v)?;
        self.positive("robot.drive.current_max_a", r.drive.current_max_a)?;
        let eta = self.non_negative("robot.drive.regen_efficiency", r.drive.regen_efficiency)?;
        if eta > 1.0 {
            return Err(self.err(
                "robot.drive.regen_efficiency",
                format!("{eta} is not a fraction in [0, 1]"),
            ));
        }
        for (field, q) in [("robot.start_m", start), ("robot.goal_m", goal)] {
            if !(q.x >= radius && q.y >= radius && q.x <= w - radius && q.y <= h - radius) {
                return Err(self.err(
                    field,
                    format!(
                        "({}, {}) is not inside the {w} × {h} m room with the robot radius \
                         {radius} m to spare",
                        q.x, q.y
                    ),
                ));
            }
        }
        Ok(CheckedRobot {
            start,
            goal,
            z_r,
            radius,
            v_max,
        })
    }

    /// `access_point` and `irs`: inside the room, at least the path loss's reference distance
    /// above or below the robot antenna.
    fn check_sites(
        &self,
        f: &WorldFile,
        room: CheckedRoom,
        robot: &CheckedRobot,
    ) -> Result<CheckedSites, WorldError> {
        let CheckedRoom { w, h } = room;
        let in_room = |q: Vec2| room.contains(q);
        let z_r = robot.z_r;
        let ap = self.pair("access_point.position_m", f.access_point.position_m)?;
        let z_a = self.positive("access_point.height_m", f.access_point.height_m)?;
        self.int_range(
            "access_point.antennas",
            f.access_point.antennas,
            1,
            MAX_AP_ANTENNAS as i64,
        )?;
        let irs = self.pair("irs.position_m", f.irs.position_m)?;
        let z_i = self.positive("irs.height_m", f.irs.height_m)?;
        self.int_range("irs.elements", f.irs.elements, 0, MAX_IRS_ELEMENTS as i64)?;
        for (field, q) in [("access_point.position_m", ap), ("irs.position_m", irs)] {
            if !in_room(q) {
                return Err(self.err(
                    field,
                    format!("({}, {}) is outside the {w} × {h} m room", q.x, q.y),
                ));
            }
        }
        // The path loss ρ·d^−exponent is the 1 m reference gain ρ scaled by distance, valid
        // for d ≥ 1 m only. Every robot–site distance is at least the height difference, so
        // |z_site − z_r| ≥ 1 m keeps every position of the room inside the model. Rejected,
        // not clamped: a clamp d ↦ max(d, 1) would put a concave kink in the rate as a
        // function of the distance and break Lemma 2's tangent lower bound.
        for (field, z) in [("access_point.height_m", z_a), ("irs.height_m", z_i)] {
            let gap = z - z_r;
            if gap.abs() < MIN_SITE_HEIGHT_GAP_M {
                // Rounded for the message (5 − 4.6 is 0.40000000000000036 in binary).
                let shown = (gap.abs() * 1e6).round() / 1e6;
                let side = if gap >= 0.0 { "above" } else { "below" };
                return Err(self.err(
                    field,
                    format!(
                        "{z} m is {shown} m {side} the robot antenna (robot.antenna_height_m = \
                         {z_r}); the path-loss model needs ≥ {MIN_SITE_HEIGHT_GAP_M} m, its \
                         reference distance"
                    ),
                ));
            }
        }
        // The IRS–AP hop has the same path-loss form ρ_ia·d^−exponent, valid for d ≥ 1 m:
        // co-located sites would give an infinite gain γ² (and 0·∞ with M = 0).
        let d_ia = ((ap - irs).norm_squared() + (z_a - z_i) * (z_a - z_i)).sqrt();
        if d_ia < MIN_SITE_HEIGHT_GAP_M {
            let shown = (d_ia * 1e6).round() / 1e6;
            return Err(self.err(
                "irs.position_m",
                format!(
                    "the IRS is {shown} m from the access point (3D); the IRS–AP path-loss model \
                     needs ≥ {MIN_SITE_HEIGHT_GAP_M} m, its reference distance"
                ),
            ));
        }
        Ok(CheckedSites { ap, z_a, irs })
    }

    /// `radio`: powers, losses and path-loss exponents in physical ranges.
    fn check_radio(&self, f: &WorldFile) -> Result<(), WorldError> {
        let ra = &f.radio;
        self.positive("radio.bandwidth_hz", ra.bandwidth_hz)?;
        self.finite("radio.tx_power_dbm", ra.tx_power_dbm)?;
        self.finite("radio.noise_power_dbm", ra.noise_power_dbm)?;
        self.non_negative("radio.reference_loss_db", ra.reference_loss_db)?;
        self.positive("radio.exponent_los", ra.exponent_los)?;
        self.positive("radio.exponent_nlos", ra.exponent_nlos)?;
        self.positive("radio.irs_ap_exponent", ra.irs_ap_exponent)?;
        self.non_negative(
            "radio.irs_ap_reference_loss_db",
            ra.irs_ap_reference_loss_db,
        )?;
        for (field, x) in [
            ("radio.tx_power_dbm", ra.tx_power_dbm),
            ("radio.noise_power_dbm", ra.noise_power_dbm),
        ] {
            if x.abs() > 300.0 {
                return Err(self.err(
                    field,
                    format!("{x} dBm is not a physical power (|x| ≤ 300)"),
                ));
            }
        }
        for (field, x) in [
            ("radio.reference_loss_db", ra.reference_loss_db),
            (
                "radio.irs_ap_reference_loss_db",
                ra.irs_ap_reference_loss_db,
            ),
        ] {
            if x > 300.0 {
                return Err(self.err(field, format!("{x} dB is not a physical loss (≤ 300)")));
            }
        }
        for (field, x) in [
            ("radio.exponent_los", ra.exponent_los),
            ("radio.exponent_nlos", ra.exponent_nlos),
            ("radio.irs_ap_exponent", ra.irs_ap_exponent),
        ] {
            if x > 10.0 {
                return Err(self.err(
                    field,
                    format!("a path-loss exponent of {x} is not physical (≤ 10)"),
                ));
            }
        }
        // A blocked ray never gains: the planner treats a sample whose LOS it cannot certify
        // as NLOS, which is safe only when NLOS is never the stronger class.
        if ra.exponent_nlos < ra.exponent_los {
            return Err(self.err(
                "radio.exponent_nlos",
                format!(
                    "{} is below radio.exponent_los = {}: a blocked link would be stronger than \
                     a clear one",
                    ra.exponent_nlos, ra.exponent_los
                ),
            ));
        }
        Ok(())
    }

    /// `radio_map`: a resolution the room can hold within the cell limit.
    fn check_radio_map(&self, f: &WorldFile, room: CheckedRoom) -> Result<(), WorldError> {
        let CheckedRoom { w, h } = room;
        let m = &f.radio_map;
        let res = self.positive("radio_map.resolution_m", m.resolution_m)?;
        let cells = (w / res).round() * (h / res).round();
        if !cells.is_finite() || cells > MAX_MAP_CELLS {
            return Err(self.err(
                "radio_map.resolution_m",
                format!(
                    "{res} m over a {w} × {h} m room needs {cells:.3e} cells; at most {MAX_MAP_CELLS:.0e} are allowed"
                ),
            ));
        }
        if res > w.min(h) {
            return Err(self.err(
                "radio_map.resolution_m",
                format!("{res} m is larger than the room ({w} × {h} m)"),
            ));
        }
        self.int_range("radio_map.realizations", m.realizations, 1, 100_000_000)?;
        Ok(())
    }

    /// `mission`: slots, slot length, r_min, and a goal the robot can reach by the deadline.
    fn check_mission(
        &self,
        f: &WorldFile,
        robot: &CheckedRobot,
    ) -> Result<CheckedMission, WorldError> {
        let CheckedRobot {
            start, goal, v_max, ..
        } = *robot;
        let mi = &f.mission;
        let k = self.int_range("mission.timeslots", mi.timeslots, 1, MAX_TIMESLOTS as i64)?;
        let slot = self.positive("mission.slot_s", mi.slot_s)?;
        let rmin = self.non_negative("mission.rate_min_gbps", mi.rate_min_gbps)?;
        if rmin > 1e6 {
            // A bound, so that the conversion to bit/s stays finite (1e308 Gbit/s would not).
            return Err(self.err(
                "mission.rate_min_gbps",
                format!("{rmin} Gbit/s is not a rate (at most 1e6)"),
            ));
        }
        let reach = k as f64 * v_max * slot;
        let dist = (goal - start).norm();
        if dist > reach {
            return Err(self.err(
                "robot.goal_m",
                format!(
                    "is {dist:.3} m from the start, farther than the {reach:.3} m the robot can \
                     cover by the deadline (timeslots × v_max_mps × slot_s = {k} × {v_max} × {slot})"
                ),
            ));
        }
        Ok(CheckedMission { k, slot })
    }

    /// `planner`: the safety factor d_s (returned), the SCO settings and a graph grid the
    /// planner can hold (any D_max: the graph is coarsened in time, `world::capacity`).
    fn check_planner(&self, f: &WorldFile, room: CheckedRoom) -> Result<f64, WorldError> {
        let CheckedRoom { w, h } = room;
        let p = &f.planner;
        let ds = self.finite("planner.safety", p.safety)?;
        if ds < 1.0 {
            return Err(self.err(
                "planner.safety",
                format!("must be at least 1 (d_s ≥ 1), got {ds}"),
            ));
        }
        self.positive("planner.trust_region_m", p.trust_region_m)?;
        self.int_range("planner.max_iterations", p.max_iterations, 1, 1_000_000)?;
        self.positive("planner.tolerance", p.tolerance)?;
        let g = self.positive("planner.graph_resolution_m", p.graph_resolution_m)?;
        // The grid the planner lays at this spacing (docs/planner.md, "Long horizons"): a
        // resolution coarser than D_max is coarsened in time, one finer than its memory caps
        // is coarsened in space, so only the positions asked for can be too many.
        let nodes = (w / g).floor() * (h / g).floor() + 2.0;
        if !nodes.is_finite() || nodes > MAX_GRAPH_NODES {
            return Err(self.err(
                "planner.graph_resolution_m",
                format!(
                    "{g} m over a {w} × {h} m room needs {nodes:.3e} graph positions; at most \
                     {MAX_GRAPH_NODES:.0e} are allowed (a resolution of {} m or coarser fits)",
                    super::capacity::finest_resolution_m(w, h, MAX_GRAPH_NODES)
                ),
            ));
        }
        Ok(ds)
    }

    /// `sim` (and `radio.coherence_s`): a physics step, telemetry rate, blend and coherence
    /// time that fit each other and the slots, and an episode of at most 5e7 steps.
    fn check_sim(&self, f: &WorldFile, mission: CheckedMission) -> Result<(), WorldError> {
        let CheckedMission { k, slot } = mission;
        let s = &f.sim;
        let step = self.positive("sim.step_s", s.step_s)?;
        if step > 0.01 {
            return Err(self.err(
                "sim.step_s",
                format!("must be 0.01 s (100 Hz) or finer, got {step}"),
            ));
        }
        if step < 1e-5 {
            return Err(self.err(
                "sim.step_s",
                format!("{step} s is too fine (at least 1e-5 s)"),
            ));
        }
        let tel = self.positive("sim.telemetry_hz", s.telemetry_hz)?;
        if tel < 10.0 || tel > 1.0 / step {
            return Err(self.err(
                "sim.telemetry_hz",
                format!(
                    "must be between 10 Hz and the physics rate {} Hz, got {tel}",
                    1.0 / step
                ),
            ));
        }
        if let Some(b) = s.blend_s {
            let b = self.non_negative("sim.blend_s", b)?;
            if b > 0.0 && b < step {
                return Err(self.err(
                    "sim.blend_s",
                    format!(
                        "{b} s is shorter than the physics step sim.step_s = {step} s (0 turns \
                         the blend off): the tracker could not follow the ramp"
                    ),
                ));
            }
            if b > 0.5 * slot {
                return Err(self.err(
                    "sim.blend_s",
                    format!(
                        "{b} s is longer than half a slot (mission.slot_s / 2 = {} s): the \
                         blends of one slot would overlap",
                        0.5 * slot
                    ),
                ));
            }
        }
        if let Some(c) = f.radio.coherence_s {
            let c = self.positive("radio.coherence_s", c)?;
            if c < step {
                return Err(self.err(
                    "radio.coherence_s",
                    format!("{c} s is shorter than the physics step sim.step_s = {step} s"),
                ));
            }
        }
        if k as f64 * slot / step > 5.0e7 {
            return Err(self.err(
                "sim.step_s",
                format!(
                    "the episode would need {:.3e} physics steps; at most 5e7",
                    k as f64 * slot / step
                ),
            ));
        }
        Ok(())
    }

    /// `obstacle[i]`: each inside the room and below the access point; returned built.
    fn check_obstacles(
        &self,
        f: &WorldFile,
        room: CheckedRoom,
        sites: &CheckedSites,
    ) -> Result<Vec<EllipticCylinder>, WorldError> {
        let in_room = |q: Vec2| room.contains(q);
        let z_a = sites.z_a;
        let mut built = Vec::with_capacity(f.obstacles.len());
        for (i, o) in f.obstacles.iter().enumerate() {
            let at = |name: &str| format!("obstacle[{i}].{name}");
            let c = self.pair(&at("center_m"), o.center_m)?;
            self.positive(&at("semi_axes_m"), o.semi_axes_m[0])?;
            self.positive(&at("semi_axes_m"), o.semi_axes_m[1])?;
            self.finite(&at("yaw_deg"), o.yaw_deg)?;
            let oh = self.positive(&at("height_m"), o.height_m)?;
            if !in_room(c) {
                return Err(self.err(
                    &at("center_m"),
                    format!("({}, {}) is outside the room", c.x, c.y),
                ));
            }
            if oh >= z_a {
                return Err(self.err(
                    &at("height_m"),
                    format!("{oh} m is not below the access point height {z_a} m"),
                ));
            }
            built.push(EllipticCylinder::new(
                c,
                o.semi_axes_m,
                o.yaw_deg.to_radians(),
                oh,
            ));
        }
        Ok(built)
    }

    /// The start, goal and sites clear of every obstacle (the start and goal also of its
    /// inflated margin and by the robot radius), and no two obstacles overlapping.
    fn check_clearances(
        &self,
        built: &[EllipticCylinder],
        robot: &CheckedRobot,
        sites: &CheckedSites,
        ds: f64,
    ) -> Result<(), WorldError> {
        let CheckedRobot {
            start,
            goal,
            radius,
            ..
        } = *robot;
        let CheckedSites { ap, irs, .. } = *sites;
        for (i, o) in built.iter().enumerate() {
            let at = |name: &str| format!("obstacle[{i}].{name}");
            let po = planning_obstacle(o, planning_radius_m(radius), ds);
            for (field, q) in [("robot.start_m", start), ("robot.goal_m", goal)] {
                if o.quad_form(q) < 1.0 {
                    return Err(
                        self.err(field, format!("({}, {}) is inside obstacle[{i}]", q.x, q.y))
                    );
                }
                // The planner's view: the obstacle grown for the robot's disc, then inflated.
                let fq = po.quad_form(q);
                if fq < ds {
                    return Err(self.err(
                        field,
                        format!(
                            "({}, {}) is inside the inflated margin of obstacle[{i}] \
                             ((q−q_c)ᵀP⁻¹(q−q_c) = {fq:.3} < safety {ds})",
                            q.x, q.y
                        ),
                    ));
                }
                if o.signed_distance(q) < radius {
                    return Err(self.err(
                        field,
                        format!(
                            "({}, {}) is closer to obstacle[{i}] than the robot radius {radius} m",
                            q.x, q.y
                        ),
                    ));
                }
            }
            for (field, q) in [("access_point.position_m", ap), ("irs.position_m", irs)] {
                if o.quad_form(q) < 1.0 {
                    return Err(
                        self.err(field, format!("({}, {}) is inside obstacle[{i}]", q.x, q.y))
                    );
                }
            }
            for (j, other) in built.iter().enumerate().skip(i + 1) {
                if o.overlaps(other) {
                    return Err(self.err(
                        &at("center_m"),
                        format!("obstacle[{i}] overlaps obstacle[{j}]"),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The room's size (m), checked.
#[derive(Clone, Copy)]
struct CheckedRoom {
    w: f64,
    h: f64,
}

impl CheckedRoom {
    /// `q` inside the room, walls included.
    fn contains(self, q: Vec2) -> bool {
        let CheckedRoom { w, h } = self;
        q.x >= 0.0 && q.y >= 0.0 && q.x <= w && q.y <= h
    }
}

/// What the later checks need of the robot, checked.
struct CheckedRobot {
    start: Vec2,
    goal: Vec2,
    /// Antenna height (m).
    z_r: f64,
    radius: f64,
    v_max: f64,
}

/// The access point's and the IRS's positions and the access point's height (m), checked.
struct CheckedSites {
    ap: Vec2,
    z_a: f64,
    irs: Vec2,
}

/// The number of slots K and the slot length (s), checked.
#[derive(Clone, Copy)]
struct CheckedMission {
    k: i64,
    slot: f64,
}

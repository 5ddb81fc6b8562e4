//! Checks of the scenario sections: `[[blocker]]`, `[disturbance]`, `[robot.sensor]` and
//! `[robot.safety]` (DESIGN §11). Each problem names the field and the rule it breaks.
use super::{CheckedRobot, CheckedRoom, CheckedSites, Validator};
use crate::geometry::{EllipticCylinder, Vec2};
use crate::world::{BlockerFile, DisturbanceFile, WorldError, WorldFile};

/// The fastest blocker accepted (m/s): a forklift drives at most about 5 m/s indoors.
pub const MAX_BLOCKER_SPEED_MPS: f64 = 10.0;

/// The largest semi-axis of a blocker (m).
pub const MAX_BLOCKER_SEMI_AXIS_M: f64 = 5.0;

/// The most blockers in one world.
pub const MAX_BLOCKERS: usize = 256;

impl Validator<'_> {
    /// The scenario sections, after the obstacles are built.
    pub(super) fn check_scenario(
        &self,
        f: &WorldFile,
        room: CheckedRoom,
        robot: &CheckedRobot,
        sites: &CheckedSites,
        obstacles: &[EllipticCylinder],
    ) -> Result<(), WorldError> {
        self.check_sensor(f)?;
        if f.blockers.len() > MAX_BLOCKERS {
            return Err(self.err(
                "blocker",
                format!("{} blockers; at most {MAX_BLOCKERS}", f.blockers.len()),
            ));
        }
        for (i, b) in f.blockers.iter().enumerate() {
            self.check_blocker(i, b, room, robot, sites, obstacles)?;
        }
        if let Some(d) = &f.disturbance {
            self.check_disturbance(d, f.robot.mass_kg)?;
        }
        Ok(())
    }

    /// `robot.sensor` and `robot.safety`.
    fn check_sensor(&self, f: &WorldFile) -> Result<(), WorldError> {
        if let Some(s) = &f.robot.sensor {
            let r = self.positive("robot.sensor.range_m", s.range_m)?;
            if r > 200.0 {
                return Err(self.err("robot.sensor.range_m", format!("{r} m; at most 200 m")));
            }
            let fov = self.positive("robot.sensor.fov_deg", s.fov_deg)?;
            if fov > 360.0 {
                return Err(self.err(
                    "robot.sensor.fov_deg",
                    format!("{fov}° is more than a full turn (360°)"),
                ));
            }
        }
        if let Some(s) = &f.robot.safety {
            let t = self.non_negative("robot.safety.reaction_s", s.reaction_s)?;
            if t > 5.0 {
                return Err(self.err("robot.safety.reaction_s", format!("{t} s; at most 5 s")));
            }
            self.non_negative("robot.safety.margin_m", s.margin_m)?;
            let a = self.positive("robot.safety.decel_mps2", s.decel_mps2)?;
            if a > 20.0 {
                return Err(self.err(
                    "robot.safety.decel_mps2",
                    format!("{a} m/s² is more than a wheeled robot brakes (at most 20)"),
                ));
            }
        }
        Ok(())
    }

    /// `blocker[i]`: its size, exactly one motion, and where it may go.
    fn check_blocker(
        &self,
        i: usize,
        b: &BlockerFile,
        room: CheckedRoom,
        robot: &CheckedRobot,
        sites: &CheckedSites,
        obstacles: &[EllipticCylinder],
    ) -> Result<(), WorldError> {
        let at = |name: &str| format!("blocker[{i}].{name}");
        if b.kind.trim().is_empty() {
            return Err(self.err(&at("kind"), "must not be empty"));
        }
        for a in b.semi_axes_m {
            self.positive(&at("semi_axes_m"), a)?;
            if a > MAX_BLOCKER_SEMI_AXIS_M {
                return Err(self.err(
                    &at("semi_axes_m"),
                    format!("{a} m; a blocker's semi-axis is at most {MAX_BLOCKER_SEMI_AXIS_M} m"),
                ));
            }
        }
        let h = self.positive(&at("height_m"), b.height_m)?;
        if h >= sites.z_a {
            return Err(self.err(
                &at("height_m"),
                format!("{h} m is not below the access point height {} m", sites.z_a),
            ));
        }
        let reach = b.semi_axes_m[0].max(b.semi_axes_m[1]);
        match (&b.path, &b.walk) {
            (Some(_), Some(_)) => {
                return Err(self.err(&at("walk"), "a blocker has a `path` or a `walk`, not both"))
            }
            (None, None) => {
                return Err(self.err(&at("kind"), "the blocker needs a `path` or a `walk`"))
            }
            (Some(p), None) => {
                let field = at("path.waypoints_m");
                if p.waypoints_m.len() < 2 {
                    return Err(self.err(&field, "needs at least two waypoints"));
                }
                let pts = p
                    .waypoints_m
                    .iter()
                    .map(|q| self.pair(&field, *q))
                    .collect::<Result<Vec<_>, _>>()?;
                self.speed(&at("path.speed_mps"), p.speed_mps)?;
                self.non_negative(&at("path.start_s"), p.start_s)?;
                for (k, q) in pts.iter().enumerate() {
                    self.in_room(&field, *q, room, &format!("waypoint {k}"))?;
                }
                self.clear_start(&field, pts[0], reach, robot, obstacles)?;
                let mut legs: Vec<(Vec2, Vec2)> = pts.windows(2).map(|w| (w[0], w[1])).collect();
                if p.looped {
                    legs.push((pts[pts.len() - 1], pts[0]));
                }
                if legs.iter().all(|(a, b)| (b - a).norm() < 1e-9) {
                    return Err(self.err(&field, "the waypoints are all the same point"));
                }
                for (k, (a, c)) in legs.iter().enumerate() {
                    for (j, o) in obstacles.iter().enumerate() {
                        if o.segment_min_quad_form(*a, *c).1 < 1.0 {
                            return Err(self.err(
                                &field,
                                format!("leg {k} of the path crosses obstacle[{j}]"),
                            ));
                        }
                    }
                }
            }
            (None, Some(w)) => {
                let field = at("walk.region_m");
                let a = self.pair(&field, w.region_m[0])?;
                let c = self.pair(&field, w.region_m[1])?;
                if (a.x - c.x).abs() < 1e-9 || (a.y - c.y).abs() < 1e-9 {
                    return Err(self.err(&field, "the region has no area"));
                }
                self.in_room(&field, a, room, "its first corner")?;
                self.in_room(&field, c, room, "its second corner")?;
                let s = self.pair(&at("walk.start_m"), w.start_m)?;
                let (lo, hi) = (a.inf(&c), a.sup(&c));
                if s.x < lo.x || s.y < lo.y || s.x > hi.x || s.y > hi.y {
                    return Err(self.err(
                        &at("walk.start_m"),
                        format!("({}, {}) is outside the walk's region", s.x, s.y),
                    ));
                }
                let [v0, v1] = w.speed_mps;
                self.speed(&at("walk.speed_mps"), v0)?;
                self.speed(&at("walk.speed_mps"), v1)?;
                if v0 > v1 {
                    return Err(self.err(
                        &at("walk.speed_mps"),
                        format!("[{v0}, {v1}]: the first bound is above the second"),
                    ));
                }
                let turn = self.non_negative(&at("walk.turn_rate_dps"), w.turn_rate_dps)?;
                if turn > 3600.0 {
                    return Err(self.err(
                        &at("walk.turn_rate_dps"),
                        format!("{turn}°/s; at most 3600°/s"),
                    ));
                }
                self.clear_start(&at("walk.start_m"), s, reach, robot, obstacles)?;
            }
        }
        Ok(())
    }

    /// A blocker's start `start` (reach `reach`): clear of every obstacle and of the robot's
    /// start.
    fn clear_start(
        &self,
        field: &str,
        start: Vec2,
        reach: f64,
        robot: &CheckedRobot,
        obstacles: &[EllipticCylinder],
    ) -> Result<(), WorldError> {
        for (j, o) in obstacles.iter().enumerate() {
            if o.signed_distance(start) < reach {
                return Err(self.err(
                    field,
                    format!(
                        "the blocker starts at ({}, {}) inside or touching obstacle[{j}]",
                        start.x, start.y
                    ),
                ));
            }
        }
        if (start - robot.start).norm() < reach + robot.radius {
            return Err(self.err(
                field,
                format!(
                    "the blocker starts at ({}, {}), on the robot's start",
                    start.x, start.y
                ),
            ));
        }
        Ok(())
    }

    /// A blocker speed: > 0 and at most [`MAX_BLOCKER_SPEED_MPS`].
    fn speed(&self, field: &str, v: f64) -> Result<f64, WorldError> {
        let v = self.positive(field, v)?;
        if v > MAX_BLOCKER_SPEED_MPS {
            return Err(self.err(
                field,
                format!("{v} m/s is absurd for a person or a vehicle indoors (at most {MAX_BLOCKER_SPEED_MPS} m/s)"),
            ));
        }
        Ok(v)
    }

    /// `q` inside the room.
    fn in_room(
        &self,
        field: &str,
        q: Vec2,
        room: CheckedRoom,
        what: &str,
    ) -> Result<(), WorldError> {
        if room.contains(q) {
            Ok(())
        } else {
            Err(self.err(
                field,
                format!("{what} ({}, {}) is outside the room", q.x, q.y),
            ))
        }
    }

    /// A range [lo, hi] of finite values with lo ≤ hi, inside [min, max].
    fn range(
        &self,
        field: &str,
        r: [f64; 2],
        min: f64,
        max: f64,
        rule: &str,
    ) -> Result<(), WorldError> {
        let [lo, hi] = r;
        self.finite(field, lo)?;
        self.finite(field, hi)?;
        if lo > hi {
            return Err(self.err(
                field,
                format!("[{lo}, {hi}]: the first bound is above the second"),
            ));
        }
        if lo < min || hi > max {
            return Err(self.err(field, format!("[{lo}, {hi}] allows {rule}")));
        }
        Ok(())
    }

    /// `disturbance`: ranges that keep the mass, friction, torque constant and resistance
    /// positive, the slip a share, and the noise finite.
    fn check_disturbance(&self, d: &DisturbanceFile, mass_kg: f64) -> Result<(), WorldError> {
        let [p0, p1] = d.payload_kg;
        self.range(
            "disturbance.payload_kg",
            d.payload_kg,
            f64::NEG_INFINITY,
            1000.0,
            "a payload above 1000 kg",
        )?;
        if mass_kg + p0 <= 0.0 {
            return Err(self.err(
                "disturbance.payload_kg",
                format!("[{p0}, {p1}] allows a mass ≤ 0 (robot.mass_kg = {mass_kg} kg {p0:+} kg)"),
            ));
        }
        let scale_rule = "a factor ≤ 0 or above 10 (the parameter must stay positive)";
        for (name, r) in [
            (
                "disturbance.rolling_friction_scale",
                d.rolling_friction_scale,
            ),
            ("disturbance.torque_constant_scale", d.torque_constant_scale),
            ("disturbance.resistance_scale", d.resistance_scale),
        ] {
            self.range(name, r, f64::MIN_POSITIVE, 10.0, scale_rule)?;
        }
        self.range(
            "disturbance.battery_resistance_ohm",
            d.battery_resistance_ohm,
            0.0,
            10.0,
            "a resistance below 0 or above 10 Ω",
        )?;
        self.range(
            "disturbance.wheel_slip",
            d.wheel_slip,
            0.0,
            0.9,
            "a slip outside [0, 0.9]",
        )?;
        let s = self.non_negative(
            "disturbance.initial_position_sigma_m",
            d.initial_position_sigma_m,
        )?;
        if s > 1.0 {
            return Err(self.err(
                "disturbance.initial_position_sigma_m",
                format!("{s} m; at most 1 m"),
            ));
        }
        if let Some(l) = &d.localisation {
            let p = self.non_negative(
                "disturbance.localisation.position_sigma_m",
                l.position_sigma_m,
            )?;
            if p > 1.0 {
                return Err(self.err(
                    "disturbance.localisation.position_sigma_m",
                    format!("{p} m; at most 1 m"),
                ));
            }
            let h = self.non_negative(
                "disturbance.localisation.heading_sigma_deg",
                l.heading_sigma_deg,
            )?;
            if h > 30.0 {
                return Err(self.err(
                    "disturbance.localisation.heading_sigma_deg",
                    format!("{h}°; at most 30°"),
                ));
            }
            let r = self.positive("disturbance.localisation.rate_hz", l.rate_hz)?;
            if r > 1000.0 {
                return Err(self.err(
                    "disturbance.localisation.rate_hz",
                    format!("{r} Hz; at most 1000 Hz"),
                ));
            }
        }
        Ok(())
    }
}

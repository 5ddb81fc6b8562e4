//! The recorder as the episode's observer: the robot's pose and links, telemetry, slots,
//! collisions and the closing summary, step by step.
use super::messages::*;
use super::*;
use crate::sim::safety::Threat;
use crate::sim::BlockerSample;

impl Recorder {
    /// Sends the realised path so far on `/robot/trajectory` (`last`: the final one).
    fn write_trajectory(&mut self, t_s: f64, last: bool) {
        if self.path.len() < 2 || (last && self.path_sent_s >= t_s) {
            return;
        }
        let mut e = entity("trajectory", t_s);
        // Under the plan (drawn at 0.1·z_r, 0.07 m wide) and thinner, so the plan stays
        // visible where the robot followed it; white, not the robot's cyan.
        let z = self.env.as_ref().map_or(0.025, |env| 0.05 * env.z_r);
        e.lines
            .push(polyline(&self.path, z, 0.035, rgba(1.0, 1.0, 1.0, 0.8)));
        self.trajectory.log_with_time(
            &SceneUpdate {
                deletions: Vec::new(),
                entities: vec![e],
            },
            time_ns(t_s),
        );
        self.path_sent_s = t_s;
        self.messages += 1;
    }
}

impl Recorder {
    /// The robot standing at `at` with heading `heading_rad` at t = 0 (`/tf` world→robot and
    /// `/robot/pose`), for a recording without an episode (an infeasible plan): the robot
    /// entity of `/scene` lives in the frame `robot`, which then has its transform.
    pub fn write_robot_at_rest(&mut self, at: Vec2, heading_rad: f64) {
        self.write_robot_pose(0.0, at, heading_rad);
    }

    fn write_robot_pose(&mut self, t_s: f64, at: Vec2, heading_rad: f64) {
        let ns = time_ns(t_s);
        self.tf.log_with_time(
            &FrameTransform {
                timestamp: stamp(t_s),
                parent_frame_id: "world".into(),
                child_frame_id: "robot".into(),
                translation: Some(Vector3 {
                    x: at.x,
                    y: at.y,
                    z: 0.0,
                }),
                rotation: pose_xyz_yaw(0.0, 0.0, 0.0, heading_rad).and_then(|p| p.orientation),
            },
            ns,
        );
        self.pose.log_with_time(
            &PoseInFrame {
                timestamp: stamp(t_s),
                frame_id: "world".into(),
                pose: pose_xyz_yaw(at.x, at.y, 0.0, heading_rad),
            },
            ns,
        );
        self.messages += 2;
    }
}

/// A link ray's colour: green LOS, orange blocked by a moving blocker (whether or not an
/// obstacle blocks it too), red NLOS by the obstacles alone.
fn link_colour(los: bool, blocked_by_blocker: bool) -> Option<foxglove::messages::Color> {
    if los {
        rgba(0.2, 1.0, 0.3, 0.9)
    } else if blocked_by_blocker {
        rgba(1.0, 0.55, 0.0, 0.95)
    } else {
        rgba(1.0, 0.2, 0.2, 0.9)
    }
}

fn contact_name(c: Contact) -> String {
    match c {
        Contact::Obstacle(i) => format!("obstacle O{}", i + 1),
        Contact::Wall(i) => format!("wall {}", ["x = 0", "x = W", "y = 0", "y = H"][i.min(3)]),
        Contact::Blocker(i) => format!("blocker B{}", i + 1),
    }
}

/// What the recorder logs of a replan (on `/plan` and `/events`): the replanner's record,
/// whatever its type, says when it was made, whether it met its budget, and what to tell a
/// person.
pub trait ReplanEvent {
    /// The slot boundary k it was made at.
    fn slot(&self) -> usize;
    /// k·Δt (s).
    fn t_s(&self) -> f64;
    /// True when the new plan meets what it was asked to (an info event; a warning otherwise).
    fn feasible(&self) -> bool;
    /// The event's text, given the `remaining_slots` K − k (deterministic: no wall-clock time,
    /// so the same episode records the same bytes).
    fn message(&self, remaining_slots: usize) -> String;
}

/// Nothing to log: an episode without replanning.
impl ReplanEvent for () {
    fn slot(&self) -> usize {
        0
    }
    fn t_s(&self) -> f64 {
        0.0
    }
    fn feasible(&self) -> bool {
        true
    }
    fn message(&self, _remaining_slots: usize) -> String {
        String::new()
    }
}

impl<R: ReplanEvent> EpisodeObserver<R> for Recorder {
    fn start(&mut self, s: &EpisodeStart<'_>) {
        self.env = Some(RadioEnv::new(s.world));
        self.scenario = scenario::ScenarioInfo::of(s.world);
        self.rate_min_bps = s.world.mission.rate_min_bps;
        self.write_scene(s.world, s.polygons);
        self.event(
            0.0,
            log::Level::Info,
            sources::PHYSICS,
            &format!(
                "episode: {} slots of {} s, physics step {} s ({} steps); drive R = {:.3} Ω, \
                 f_c = {:.2} N, b = {} N·s/m, P0 = {:.2} W",
                s.waypoints.len().saturating_sub(1),
                s.world.mission.slot_s,
                s.world.sim.step_s,
                s.steps,
                s.drive.resistance_ohm,
                s.drive.coulomb_friction_n,
                s.drive.viscous_friction_nspm,
                s.drive.electronics_power_w
            ),
        );
    }

    fn telemetry(&mut self, t: &Telemetry) {
        let ns = time_ns(t.t_s);
        self.write_robot_pose(t.t_s, Vec2::new(t.x_m, t.y_m), t.heading_rad);
        self.reference.log_with_time(
            &PoseInFrame {
                timestamp: stamp(t.t_s),
                frame_id: "world".into(),
                pose: pose_xyz_yaw(t.ref_x_m, t.ref_y_m, 0.0, t.ref_heading_rad),
            },
            ns,
        );
        self.messages += 1;
        self.path.push(Vec2::new(t.x_m, t.y_m));
        // The trail is re-sent whole (a SceneUpdate replaces its entity) once a second of
        // simulation time: 20 Hz points, ~30 messages per episode instead of ~600.
        if t.t_s >= self.path_sent_s + 1.0 - 1e-9 {
            self.write_trajectory(t.t_s, false);
        }
        if let Some(env) = &self.env {
            let z = env.z_r;
            let ray = |to: crate::geometry::Vec3, clear: (bool, bool)| LinePrimitive {
                r#type: line_primitive::Type::LineList as i32,
                pose: pose_xyz_yaw(0.0, 0.0, 0.0, 0.0),
                thickness: 0.04,
                scale_invariant: false,
                points: vec![p3(t.x_m, t.y_m, z), p3(to.x, to.y, to.z)],
                color: link_colour(clear.0, clear.1),
                colors: Vec::new(),
                indices: Vec::new(),
            };
            let mut ap = entity("link-ap", t.t_s);
            ap.lines
                .push(ray(env.ap, (t.los_ap, t.ap_blocked_by_blocker)));
            let mut irs = entity("link-irs", t.t_s);
            irs.lines
                .push(ray(env.irs, (t.los_irs, t.irs_blocked_by_blocker)));
            self.links.log_with_time(
                &SceneUpdate {
                    deletions: Vec::new(),
                    entities: vec![ap, irs],
                },
                ns,
            );
            self.messages += 1;
        }
        self.write_estimate(t);
        self.json(0, t.t_s, &topics::telemetry_value(t));
    }

    fn slot(&mut self, s: &SlotSample) {
        self.json(1, s.t_s, &topics::with_gbps(s));
        self.slot_rows
            .push(topics::SlotRow::of(s, self.rate_min_bps));
        let table = topics::SlotTable {
            slots: self.slot_rows.clone(),
        };
        self.json(2, s.t_s, &table);
        if s.rate_bps < self.rate_min_bps {
            self.event(
                s.t_s,
                log::Level::Warning,
                sources::QOS,
                &format!(
                    "slot {}: realised rate {:.3} Gbit/s below r_min = {:.3} Gbit/s \
                     (LOS AP {}, LOS IRS {})",
                    s.k,
                    s.rate_bps / 1e9,
                    self.rate_min_bps / 1e9,
                    s.los_ap,
                    s.los_irs
                ),
            );
        }
    }

    fn collision(&mut self, c: &CollisionRecord, t_s: f64) {
        // A blocker by its label (`blocker B3 person`); a blocker that walked into the robot
        // standing still is a passive contact, not a collision.
        let mut name = match c.contact {
            Contact::Blocker(i) => self
                .scenario
                .label(i)
                .map_or_else(|| contact_name(c.contact), |l| format!("blocker {l}")),
            other => contact_name(other),
        };
        if c.passive {
            name.push_str(" (passive: it walked into the stopped robot)");
        }
        let msg = match c.end_s {
            None => format!(
                "collision: the robot touches {name} (penetration {:.2} mm)",
                c.max_depth_m * 1e3
            ),
            Some(_) => format!(
                "collision ended: {name} (deepest {:.2} mm, from t = {:.3} s)",
                c.max_depth_m * 1e3,
                c.start_s
            ),
        };
        let level = if c.end_s.is_none() {
            log::Level::Error
        } else {
            log::Level::Warning
        };
        self.event(t_s, level, sources::PHYSICS, &msg);
    }

    fn replan(&mut self, r: &R, waypoints: &[Vec2]) {
        // The plan now in force replaces the entity `plan` of `/plan` from this time on (the
        // slots already run, then the new remaining trajectory).
        let (k, t_s) = (r.slot(), r.t_s());
        let z = self.env.as_ref().map_or(0.05, |env| 0.1 * env.z_r);
        let e = path_entity(
            "plan",
            t_s,
            waypoints,
            &waypoints[k..],
            z,
            0.07,
            rgba(1.0, 0.9, 0.2, 1.0),
        );
        self.plan.log_with_time(
            &SceneUpdate {
                deletions: Vec::new(),
                entities: vec![e],
            },
            time_ns(t_s),
        );
        self.messages += 1;
        let level = if r.feasible() {
            log::Level::Info
        } else {
            log::Level::Warning
        };
        self.event(
            t_s,
            level,
            sources::PLANNER,
            &r.message(waypoints.len() - 1 - k),
        );
    }

    fn blockers(&mut self, t_s: f64, blockers: &[BlockerSample<'_>]) {
        self.write_blockers(t_s, blockers);
    }

    fn intervention(&mut self, t_s: f64, threat: &Threat) {
        self.write_intervention(t_s, threat);
    }

    fn finish(&mut self, e: &Episode<R>) {
        let t = e.sim_steps as f64 * e.step_s;
        let (level, qos) = if e.qos_met {
            (log::Level::Info, "met")
        } else {
            (log::Level::Warning, "MISSED")
        };
        self.write_trajectory(t, true);
        self.event(
            t,
            level,
            sources::QOS,
            &format!(
                "QoS {qos}: realised throughput {:.3} Gbit/s (bits delivered over K·Δt) vs \
                 r_min {:.3} Gbit/s (exact map along the realised path {:.3} Gbit/s; at the \
                 slot instants {:.3} realised, {:.3} on the map)",
                e.avg_rate_bps_realised / 1e9,
                e.rate_min_bps / 1e9,
                e.avg_rate_bps_map / 1e9,
                e.avg_rate_bps_realised_waypoints / 1e9,
                e.avg_rate_bps_map_waypoints / 1e9
            ),
        );
        self.event(
            t,
            log::Level::Info,
            sources::PHYSICS,
            &format!(
                "episode end: energy realised {:.2} J vs planned {:.2} J; {} collisions; \
                 tracking error RMS {:.3} m, max {:.3} m",
                e.energy_realised_j,
                e.energy_planned_j,
                e.collision_count(),
                e.rms_tracking_error_m,
                e.max_tracking_error_m
            ),
        );
    }
}

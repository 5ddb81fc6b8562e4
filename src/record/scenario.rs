//! The scenario topics (DESIGN §11): the moving blockers and the sensed set on `/blockers`,
//! the robot against them on `/blockers/state`, the safety layer's interventions on `/events`
//! and the pose estimate (`/robot/estimate`, `/tf` world→`robot_estimate`). A world without
//! blockers records no blocker message, and one whose robot knows its pose exactly no estimate.
use super::messages::*;
use super::scene::cylinder_primitive;
use super::*;
use crate::geometry::EllipticCylinder;
use crate::sim::safety::Threat;
use crate::sim::BlockerSample;

/// What the scenario topics need of the world, and the robot's last sampled pose.
#[derive(Debug, Clone, Default)]
pub(super) struct ScenarioInfo {
    /// `BI kind` of each blocker.
    labels: Vec<String>,
    obstacles: Vec<EllipticCylinder>,
    room_m: [f64; 2],
    radius_m: f64,
    antenna_height_m: f64,
    /// True when the estimate can differ from the true pose (localisation noise or an initial
    /// position error): then it is recorded.
    pub(super) estimate: bool,
    /// Position and heading at the last telemetry sample.
    last: Option<(Vec2, f64)>,
}

impl ScenarioInfo {
    /// The label `BI kind` of blocker `index` (from 0), if the world has it.
    pub(super) fn label(&self, index: usize) -> Option<&str> {
        self.labels.get(index).map(String::as_str)
    }

    pub(super) fn of(world: &World) -> ScenarioInfo {
        let d = &world.disturbance;
        ScenarioInfo {
            labels: world
                .blockers
                .iter()
                .enumerate()
                .map(|(i, b)| topics::blocker_label(i, &b.kind))
                .collect(),
            obstacles: world.obstacles.clone(),
            room_m: world.room_m,
            radius_m: world.robot.radius_m,
            antenna_height_m: world.robot.antenna_height_m,
            estimate: d.localisation.is_some() || d.initial_position_sigma_m > 0.0,
            last: None,
        }
    }
}

/// A blocker's colour by kind: people orange, forklifts magenta, any other label grey; opaque
/// while sensed, translucent otherwise.
fn blocker_colour(kind: &str, sensed: bool) -> Option<foxglove::messages::Color> {
    let a = if sensed { 1.0 } else { 0.45 };
    match kind {
        "person" => rgba(1.0, 0.6, 0.1, a),
        "forklift" => rgba(0.9, 0.25, 0.85, a),
        _ => rgba(0.7, 0.7, 0.7, a),
    }
}

/// The closed outline of `c` grown by `grow_m`, at height `z` (24 segments).
fn outline(c: &EllipticCylinder, grow_m: f64) -> Vec<Vec2> {
    let (s, co) = c.yaw_rad.sin_cos();
    (0..=24)
        .map(|k| {
            let th = std::f64::consts::TAU * k as f64 / 24.0;
            let (a, b) = (c.semi_axes[0] + grow_m, c.semi_axes[1] + grow_m);
            let (x, y) = (a * th.cos(), b * th.sin());
            c.center + Vec2::new(co * x - s * y, s * x + co * y)
        })
        .collect()
}

/// The entity `blocker-I` of a blocker sample.
fn blocker_entity(t_s: f64, b: &BlockerSample<'_>, label: &str) -> SceneEntity {
    let c = cylinder_of(b);
    let mut e = entity(&format!("blocker-{}", b.index), t_s);
    e.cylinders
        .push(cylinder_primitive(&c, blocker_colour(b.kind, b.sensed)));
    if b.sensed {
        e.lines.push(polyline(
            &outline(&c, 0.12),
            0.03,
            0.06,
            rgba(1.0, 0.1, 0.1, 1.0),
        ));
    }
    e.texts
        .push(text(c.center.x, c.center.y, c.height_m + 0.3, label));
    e
}

fn cylinder_of(b: &BlockerSample<'_>) -> EllipticCylinder {
    EllipticCylinder::new(
        Vec2::new(b.center[0], b.center[1]),
        b.semi_axes_m,
        b.heading_rad,
        b.height_m,
    )
}

impl Recorder {
    /// The pose estimate of telemetry sample `t` (`/tf` world→`robot_estimate` and
    /// `/robot/estimate`, heading the true one: the estimator's heading error is not in the
    /// telemetry), when the world has one; remembers the robot's pose for the blockers.
    pub(super) fn write_estimate(&mut self, t: &Telemetry) {
        self.scenario.last = Some((Vec2::new(t.x_m, t.y_m), t.heading_rad));
        if !self.scenario.estimate {
            return;
        }
        let ns = time_ns(t.t_s);
        self.tf.log_with_time(
            &FrameTransform {
                timestamp: stamp(t.t_s),
                parent_frame_id: "world".into(),
                child_frame_id: topics::ESTIMATE_FRAME.into(),
                translation: Some(Vector3 {
                    x: t.est_x_m,
                    y: t.est_y_m,
                    z: 0.0,
                }),
                rotation: pose_xyz_yaw(0.0, 0.0, 0.0, t.heading_rad).and_then(|p| p.orientation),
            },
            ns,
        );
        self.estimate.log_with_time(
            &PoseInFrame {
                timestamp: stamp(t.t_s),
                frame_id: "world".into(),
                pose: pose_xyz_yaw(t.est_x_m, t.est_y_m, 0.0, t.heading_rad),
            },
            ns,
        );
        self.messages += 2;
    }

    /// The blockers at `t_s` on `/blockers` (one entity each, and `sensed`: cyan lines
    /// robot→sensed blocker at the antenna's height) and the robot against them on `/blockers/state`.
    pub(super) fn write_blockers(&mut self, t_s: f64, blockers: &[BlockerSample<'_>]) {
        if blockers.is_empty() {
            return;
        }
        let label = |b: &BlockerSample<'_>| {
            self.scenario
                .labels
                .get(b.index)
                .cloned()
                .unwrap_or_else(|| topics::blocker_label(b.index, b.kind))
        };
        let mut entities: Vec<SceneEntity> = blockers
            .iter()
            .map(|b| blocker_entity(t_s, b, &label(b)))
            .collect();
        let robot = self.scenario.last.map(|(q, _)| q);
        let z = self.scenario.antenna_height_m;
        let mut lines = entity("sensed", t_s);
        if let Some(q) = robot {
            let points: Vec<Point3> = blockers
                .iter()
                .filter(|b| b.sensed)
                .flat_map(|b| [p3(q.x, q.y, z), p3(b.center[0], b.center[1], z)])
                .collect();
            if !points.is_empty() {
                lines.lines.push(LinePrimitive {
                    r#type: line_primitive::Type::LineList as i32,
                    pose: pose_xyz_yaw(0.0, 0.0, 0.0, 0.0),
                    thickness: 0.03,
                    scale_invariant: false,
                    points,
                    // The robot's cyan: red and orange are the links'.
                    color: rgba(0.1, 0.9, 0.9, 0.9),
                    colors: Vec::new(),
                    indices: Vec::new(),
                });
            }
        }
        entities.push(lines);
        self.blockers.log_with_time(
            &SceneUpdate {
                deletions: Vec::new(),
                entities,
            },
            time_ns(t_s),
        );
        self.messages += 1;
        let Some(q) = robot else {
            return;
        };
        let r = self.scenario.radius_m;
        let (nearest, clearance_m) = blockers
            .iter()
            .map(|b| (b, cylinder_of(b).signed_distance(q) - r))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(b, c)| (label(b), c))
            .unwrap_or_default();
        let sensed: Vec<String> = blockers.iter().filter(|b| b.sensed).map(label).collect();
        let state = topics::BlockerState {
            t_s,
            clearance_m,
            nearest,
            sensed_count: sensed.len(),
            sensed,
        };
        self.json(3, t_s, &state);
    }

    /// The safety layer began to brake at `t_s` for `threat`: a `safety` warning on `/events`
    /// naming the blocker, obstacle or wall and the gap (a blocker's as the layer measured it,
    /// by its bounding disc; an obstacle's or a wall's from the robot's disc at the last
    /// telemetry sample, at most one sample period earlier).
    pub(super) fn write_intervention(&mut self, t_s: f64, threat: &Threat) {
        let r = self.scenario.radius_m;
        let at = self.scenario.last.map(|(q, _)| q);
        let msg = match *threat {
            Threat::Blocker { index, gap_m } => format!(
                "safety: braking for blocker {} (gap {:.2} m to its bounding disc)",
                self.scenario
                    .labels
                    .get(index)
                    .cloned()
                    .unwrap_or_else(|| format!("B{}", index + 1)),
                gap_m
            ),
            Threat::Obstacle => {
                let nearest = at.and_then(|q| {
                    self.scenario
                        .obstacles
                        .iter()
                        .enumerate()
                        .map(|(i, o)| (i, o.signed_distance(q) - r))
                        .min_by(|a, b| a.1.total_cmp(&b.1))
                });
                match nearest {
                    Some((i, gap)) => format!(
                        "safety: braking for obstacle O{} on the plan's path (gap {gap:.2} m)",
                        i + 1
                    ),
                    None => "safety: braking for an obstacle on the plan's path".into(),
                }
            }
            Threat::Wall => match at {
                Some(q) => {
                    let [w, h] = self.scenario.room_m;
                    let walls = [
                        ("x = 0", q.x),
                        ("x = W", w - q.x),
                        ("y = 0", q.y),
                        ("y = H", h - q.y),
                    ];
                    let (name, d) = walls
                        .into_iter()
                        .min_by(|a, b| a.1.total_cmp(&b.1))
                        .unwrap_or(walls[0]);
                    format!(
                        "safety: braking for wall {name} on the plan's path (gap {:.2} m)",
                        d - r
                    )
                }
                None => "safety: braking for a wall on the plan's path".into(),
            },
        };
        self.event(t_s, log::Level::Warning, sources::SAFETY, &msg);
    }

    /// The estimate's marker in `/scene` (worlds with an estimate): a white ring of the robot's
    /// radius on top of it, locked to the frame `robot_estimate`.
    pub(super) fn estimate_entity(&self) -> Option<SceneEntity> {
        if !self.scenario.estimate {
            return None;
        }
        let r = self.scenario.radius_m;
        let ring: Vec<Vec2> = (0..=24)
            .map(|k| {
                let th = std::f64::consts::TAU * k as f64 / 24.0;
                Vec2::new(r * th.cos(), r * th.sin())
            })
            .collect();
        let mut e = SceneEntity {
            timestamp: stamp(0.0),
            frame_id: topics::ESTIMATE_FRAME.into(),
            id: "robot-estimate".into(),
            frame_locked: true,
            ..Default::default()
        };
        e.lines
            .push(polyline(&ring, 0.32, 0.04, rgba(1.0, 1.0, 1.0, 0.9)));
        Some(e)
    }
}

//! The static content of a recording: the scene (floor, obstacles, sites, robot), the radio
//! and LOS maps, and the plan with its initial path and iterates.
use super::messages::*;
use super::*;

impl Recorder {
    /// Logs the static scene of `world` on `/scene` at time 0 (also done by the episode's
    /// start; call it directly for a recording without an episode).
    pub fn write_scene(&mut self, world: &World, polygons: &[Vec<Vec2>]) {
        let [w, h] = world.room_m;
        let mut floor = entity("floor", 0.0);
        floor.cubes.push(CubePrimitive {
            pose: pose_xyz_yaw(0.5 * w, 0.5 * h, -0.01, 0.0),
            size: Some(Vector3 {
                x: w,
                y: h,
                z: 0.02,
            }),
            color: rgba(0.25, 0.25, 0.28, 1.0),
        });
        floor.lines.push(polyline(
            &[
                Vec2::new(0.0, 0.0),
                Vec2::new(w, 0.0),
                Vec2::new(w, h),
                Vec2::new(0.0, h),
                Vec2::new(0.0, 0.0),
            ],
            0.01,
            0.08,
            rgba(0.8, 0.8, 0.8, 1.0),
        ));
        let mut entities = vec![floor];
        for (i, o) in world.obstacles.iter().enumerate() {
            let mut e = entity(&format!("obstacle-{i}"), 0.0);
            e.cylinders.push(CylinderPrimitive {
                pose: pose_xyz_yaw(o.center.x, o.center.y, 0.5 * o.height_m, o.yaw_rad),
                size: Some(Vector3 {
                    x: 2.0 * o.semi_axes[0],
                    y: 2.0 * o.semi_axes[1],
                    z: o.height_m,
                }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: rgba(0.55, 0.45, 0.35, 0.85),
            });
            if let Some(poly) = polygons.get(i) {
                let mut closed = poly.clone();
                if let Some(first) = poly.first() {
                    closed.push(*first);
                }
                e.lines
                    .push(polyline(&closed, 0.02, 0.02, rgba(1.0, 0.6, 0.2, 1.0)));
            }
            e.texts.push(text(
                o.center.x,
                o.center.y,
                o.height_m + 0.3,
                &format!("O{}", i + 1),
            ));
            entities.push(e);
        }
        let site = |id: &str, label: &str, p: Vec2, z: f64, color| {
            let mut e = entity(id, 0.0);
            e.cylinders.push(CylinderPrimitive {
                pose: pose_xyz_yaw(p.x, p.y, 0.5 * z, 0.0),
                size: Some(Vector3 {
                    x: 0.15,
                    y: 0.15,
                    z,
                }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color,
            });
            e.spheres.push(SpherePrimitive {
                pose: pose_xyz_yaw(p.x, p.y, z, 0.0),
                size: Some(Vector3 {
                    x: 0.5,
                    y: 0.5,
                    z: 0.5,
                }),
                color,
            });
            e.texts.push(text(p.x, p.y, z + 0.6, label));
            e
        };
        let ap = world.access_point.site;
        let irs = world.irs.site;
        entities.push(site(
            "ap",
            &format!("AP (N = {})", world.access_point.antennas),
            ap.position_m,
            ap.height_m,
            rgba(0.2, 0.6, 1.0, 1.0),
        ));
        entities.push(site(
            "irs",
            &format!("IRS (M = {})", world.irs.elements),
            irs.position_m,
            irs.height_m,
            rgba(0.8, 0.3, 1.0, 1.0),
        ));
        for (id, label, p, color) in [
            (
                "start",
                "start",
                world.robot.start_m,
                rgba(0.2, 0.9, 0.2, 0.8),
            ),
            (
                "goal",
                "goal",
                world.robot.goal_m,
                rgba(1.0, 0.85, 0.1, 0.8),
            ),
        ] {
            let mut e = entity(id, 0.0);
            e.cylinders.push(CylinderPrimitive {
                pose: pose_xyz_yaw(p.x, p.y, 0.01, 0.0),
                size: Some(Vector3 {
                    x: 0.6,
                    y: 0.6,
                    z: 0.02,
                }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color,
            });
            e.texts.push(text(p.x, p.y, 0.5, label));
            entities.push(e);
        }
        let r = world.robot.radius_m;
        let mut robot = SceneEntity {
            timestamp: stamp(0.0),
            frame_id: "robot".into(),
            id: "robot".into(),
            frame_locked: true,
            ..Default::default()
        };
        robot.cylinders.push(CylinderPrimitive {
            pose: pose_xyz_yaw(0.0, 0.0, 0.15, 0.0),
            size: Some(Vector3 {
                x: 2.0 * r,
                y: 2.0 * r,
                z: 0.3,
            }),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: rgba(0.1, 0.9, 0.9, 1.0),
        });
        robot.spheres.push(SpherePrimitive {
            pose: pose_xyz_yaw(0.0, 0.0, world.robot.antenna_height_m, 0.0),
            size: Some(Vector3 {
                x: 0.12,
                y: 0.12,
                z: 0.12,
            }),
            color: rgba(1.0, 1.0, 1.0, 1.0),
        });
        entities.push(robot);
        self.scene.log_with_time(
            &SceneUpdate {
                deletions: Vec::new(),
                entities,
            },
            0u64,
        );
        self.messages += 1;
    }

    /// Logs the radio map on `/radio_map` (mean SNR*, dB) and `/los_map` (LOS class) at time 0.
    pub fn write_maps(&mut self, map: &RadioMap) {
        let grid = |name: &str, values: &mut dyn Iterator<Item = f32>| {
            let mut data = Vec::with_capacity(map.len() * 4);
            for v in values {
                data.extend_from_slice(&v.to_le_bytes());
            }
            Grid {
                timestamp: stamp(0.0),
                frame_id: "world".into(),
                pose: pose_xyz_yaw(0.0, 0.0, 0.005, 0.0),
                column_count: map.nx as u32,
                cell_size: Some(Vector2 {
                    x: map.resolution_m,
                    y: map.resolution_m,
                }),
                row_stride: (map.nx * 4) as u32,
                cell_stride: 4,
                fields: vec![PackedElementField {
                    name: name.into(),
                    offset: 0,
                    r#type: foxglove::messages::packed_element_field::NumericType::Float32 as i32,
                }],
                data: data.into(),
            }
        };
        let snr = grid(
            "snr_db",
            &mut map
                .snr_mean
                .iter()
                .map(|&s| (10.0 * s.max(1e-30).log10()) as f32),
        );
        self.radio_map.log_with_time(&snr, 0u64);
        let los = grid("los_class", &mut map.class.iter().map(|&c| c as u8 as f32));
        self.los_map.log_with_time(&los, 0u64);
        self.messages += 2;
    }

    /// Logs the plan on `/plan` at time 0: the initial path, every SCO iterate (thin, grey)
    /// and the final plan, plus the planner status on `/events`.
    pub fn write_plan(&mut self, plan: &Plan, z: f64) {
        let mut entities = Vec::new();
        let mut push = |id: &str, pts: &[Vec2], thick: f64, color: Option<Color>, marks: bool| {
            let mut e = entity(id, 0.0);
            e.lines.push(polyline(pts, z, thick, color));
            if marks {
                for p in pts {
                    e.spheres.push(SpherePrimitive {
                        pose: pose_xyz_yaw(p.x, p.y, z, 0.0),
                        size: Some(Vector3 {
                            x: 0.12,
                            y: 0.12,
                            z: 0.12,
                        }),
                        color,
                    });
                }
            }
            entities.push(e);
        };
        if let Some(p) = &plan.me_path {
            push("initial-me", p, 0.04, rgba(0.3, 0.8, 1.0, 0.6), false);
        }
        if let Some(p) = &plan.mr_path {
            push("initial-mr", p, 0.04, rgba(1.0, 0.5, 0.8, 0.6), false);
        }
        for (j, it) in plan.iterations.iter().enumerate().skip(1) {
            push(
                &format!("iterate-{j}"),
                &it.waypoints,
                0.02,
                rgba(0.7, 0.7, 0.7, 0.5),
                false,
            );
        }
        if !plan.waypoints.is_empty() {
            push(
                "plan",
                &plan.waypoints,
                0.07,
                rgba(1.0, 0.9, 0.2, 1.0),
                true,
            );
        }
        self.plan.log_with_time(
            &SceneUpdate {
                deletions: Vec::new(),
                entities,
            },
            0u64,
        );
        self.messages += 1;
        let level = if plan.feasible {
            log::Level::Info
        } else {
            log::Level::Warning
        };
        self.event(
            0.0,
            level,
            &format!(
                "planner: {:?}, initial {:?}, {} iterates, E = {:.1} J, model rate {:.3} Gbit/s, \
                 map rate {:.3} Gbit/s: {}",
                plan.status,
                plan.initial,
                plan.iterations.len(),
                plan.energy_j,
                plan.avg_rate_bps_model / 1e9,
                plan.avg_rate_bps_map / 1e9,
                plan.message
            ),
        );
    }
}

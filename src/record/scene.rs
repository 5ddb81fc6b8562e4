//! The static content of a recording: the scene (floor, obstacles, sites, robot), the radio
//! and LOS maps, and the plan with its initial path and iterates.
use super::messages::*;
use super::*;
use crate::geometry::shadow::shadows_of;
use crate::world::Site;

impl Recorder {
    /// Logs the static scene of `world` on `/scene` at time 0 (also done by the episode's
    /// start; call it directly for a recording without an episode): the floor, the obstacles
    /// (with the polygons the physics uses), the shadows of each site, the sites, the start
    /// and goal markers and the robot, in that order.
    pub fn write_scene(&mut self, world: &World, polygons: &[Vec<Vec2>]) {
        let mut entities = vec![floor_entity(world.room_m)];
        entities.extend(obstacle_entities(world, polygons));
        entities.extend(shadow_entities(world));
        entities.push(site_entity(
            "ap",
            &format!("AP (N = {})", world.access_point.antennas),
            world.access_point.site,
            rgba(0.2, 0.6, 1.0, 1.0),
        ));
        entities.push(site_entity(
            "irs",
            &format!("IRS (M = {})", world.irs.elements),
            world.irs.site,
            rgba(0.8, 0.3, 1.0, 1.0),
        ));
        entities.push(marker_entity(
            "start",
            world.robot.start_m,
            rgba(0.2, 0.9, 0.2, 0.8),
        ));
        entities.push(marker_entity(
            "goal",
            world.robot.goal_m,
            rgba(1.0, 0.85, 0.1, 0.8),
        ));
        entities.push(robot_entity(world));
        entities.extend(self.estimate_entity());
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
        use foxglove::messages::packed_element_field::NumericType;
        let field = |name: &str, offset: u32, t: NumericType| PackedElementField {
            name: name.into(),
            offset,
            r#type: t as i32,
        };
        let grid = |z: f64, stride: usize, fields: Vec<PackedElementField>, data: Vec<u8>| Grid {
            timestamp: stamp(0.0),
            frame_id: "world".into(),
            pose: pose_xyz_yaw(0.0, 0.0, z, 0.0),
            column_count: map.nx as u32,
            cell_size: Some(Vector2 {
                x: map.resolution_m,
                y: map.resolution_m,
            }),
            row_stride: (map.nx * stride) as u32,
            cell_stride: stride as u32,
            fields,
            data: data.into(),
        };
        // Mean SNR* (dB), FLOAT32; the layout colours it over RADIO_MAP_RANGE_DB.
        let db: Vec<f32> = map
            .snr_mean
            .iter()
            .map(|&s| (10.0 * s.max(1e-30).log10()) as f32)
            .collect();
        let data: Vec<u8> = db.iter().flat_map(|v| v.to_le_bytes()).collect();
        let snr = grid(
            topics::RADIO_MAP_Z_M,
            4,
            vec![field("snr_db", 0, NumericType::Float32)],
            data,
        );
        self.radio_map.log_with_time(&snr, 0u64);
        // LOS class as RGBA bytes in the figures' colours (Foxglove's "rgba-fields" mode) and
        // the class number itself, UINT8 each. Opaque: shown, it covers the radio map under it
        // instead of mixing the two colour scales.
        let mut data = Vec::with_capacity(map.len() * 5);
        for &c in &map.class {
            let (r, g, b) = c.rgb();
            data.extend_from_slice(&[r, g, b, 255, c as u8]);
        }
        let los = grid(
            topics::LOS_MAP_Z_M,
            5,
            vec![
                field("red", 0, NumericType::Uint8),
                field("green", 1, NumericType::Uint8),
                field("blue", 2, NumericType::Uint8),
                field("alpha", 3, NumericType::Uint8),
                field("los_class", 4, NumericType::Uint8),
            ],
            data,
        );
        self.los_map.log_with_time(&los, 0u64);
        self.messages += 2;
        let (lo, hi) = (0..map.len())
            .filter(|&i| map.free[i] && db[i].is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), i| {
                (lo.min(db[i] as f64), hi.max(db[i] as f64))
            });
        let (min_db, max_db) = topics::RADIO_MAP_RANGE_DB;
        if lo < min_db || hi > max_db {
            self.event(
                0.0,
                log::Level::Warning,
                sources::RADIO,
                &format!(
                    "the radio map spans {lo:.1}…{hi:.1} dB, beyond the layout's colour range \
                     {min_db}…{max_db} dB: set min/max of the /radio_map layer in the 3D panel"
                ),
            );
        }
    }

    /// Logs the plan at time 0: the initial paths and the final plan on `/plan`, every SCO
    /// iterate (thin, grey) on `/plan/iterates`, and the planner status on `/events`.
    pub fn write_plan(&mut self, plan: &Plan, z: f64) {
        let mut entities = Vec::new();
        let mut push = |id: &str, pts: &[Vec2], thick: f64, color: Option<Color>, marks: bool| {
            let shown: &[Vec2] = if marks { pts } else { &[] };
            entities.push(path_entity(id, 0.0, pts, shown, z, thick, color));
        };
        if let Some(p) = &plan.me_path {
            push("initial-me", p, 0.04, rgba(0.3, 0.8, 1.0, 0.6), false);
        }
        if let Some(p) = &plan.mr_path {
            push("initial-mr", p, 0.04, rgba(1.0, 0.5, 0.8, 0.6), false);
        }
        let iterates: Vec<SceneEntity> = plan
            .iterations
            .iter()
            .enumerate()
            .skip(1)
            .map(|(j, it)| {
                let mut e = entity(&format!("iterate-{j}"), 0.0);
                e.lines
                    .push(polyline(&it.waypoints, z, 0.02, rgba(0.7, 0.7, 0.7, 0.5)));
                e
            })
            .collect();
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
        // The SCO iterates on a topic of their own, so the plan can be shown without them.
        self.iterates.log_with_time(
            &SceneUpdate {
                deletions: Vec::new(),
                entities: iterates,
            },
            0u64,
        );
        self.messages += 2;
        let level = if plan.feasible() {
            log::Level::Info
        } else {
            log::Level::Warning
        };
        self.event(
            0.0,
            level,
            sources::PLANNER,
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

/// The floor of a `[w, h]` room with its outline.
fn floor_entity([w, h]: [f64; 2]) -> SceneEntity {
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
    floor
}

/// An elliptic cylinder standing on the floor as a Foxglove cylinder (its footprint's axes as
/// the size, its yaw), in `color`: the obstacles' and the blockers' primitive.
pub(super) fn cylinder_primitive(
    c: &crate::geometry::EllipticCylinder,
    color: Option<Color>,
) -> CylinderPrimitive {
    CylinderPrimitive {
        pose: pose_xyz_yaw(c.center.x, c.center.y, 0.5 * c.height_m, c.yaw_rad),
        size: Some(Vector3 {
            x: 2.0 * c.semi_axes[0],
            y: 2.0 * c.semi_axes[1],
            z: c.height_m,
        }),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color,
    }
}

/// One entity per obstacle: its elliptic cylinder, the physics polygon of the same index
/// (closed), and its label O1, O2, ….
fn obstacle_entities(world: &World, polygons: &[Vec<Vec2>]) -> Vec<SceneEntity> {
    let mut entities = Vec::with_capacity(world.obstacles.len());
    for (i, o) in world.obstacles.iter().enumerate() {
        let mut e = entity(&format!("obstacle-{i}"), 0.0);
        e.cylinders
            .push(cylinder_primitive(o, rgba(0.55, 0.45, 0.35, 0.85)));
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
    entities
}

/// The shadows of the obstacles for the AP and for the IRS (DESIGN §6.2), translucent, in the
/// colour of the site's NLOS class: one triangle fan per shadow, just above the floor.
fn shadow_entities(world: &World) -> Vec<SceneEntity> {
    let [w, h] = world.room_m;
    let mut entities = Vec::with_capacity(2);
    for (id, s, class) in [
        (
            "shadows-ap",
            world.access_point.site,
            crate::radio::LosClass::NlosAp,
        ),
        (
            "shadows-irs",
            world.irs.site,
            crate::radio::LosClass::NlosIrs,
        ),
    ] {
        let (r, g, b) = class.rgb();
        let color = rgba(r as f64 / 255.0, g as f64 / 255.0, b as f64 / 255.0, 0.35);
        let mut e = entity(id, 0.0);
        let at = crate::geometry::Vec3::new(s.position_m.x, s.position_m.y, s.height_m);
        let room = Vec2::new(w, h);
        for (_, sh) in shadows_of(&world.obstacles, at, world.robot.antenna_height_m) {
            let poly = sh.boundary_polygon(Vec2::zeros(), room, 96);
            if poly.len() < 3 {
                continue;
            }
            let z = topics::SHADOW_Z_M;
            let points = (1..poly.len() - 1)
                .flat_map(|k| [poly[0], poly[k], poly[k + 1]])
                .map(|p| p3(p.x, p.y, z))
                .collect();
            e.triangles.push(TriangleListPrimitive {
                pose: pose_xyz_yaw(0.0, 0.0, 0.0, 0.0),
                points,
                color,
                colors: Vec::new(),
                indices: Vec::new(),
            });
        }
        entities.push(e);
    }
    entities
}

/// A site (the AP or the IRS): a mast up to its height, a ball on top and its label.
fn site_entity(id: &str, label: &str, site: Site, color: Option<Color>) -> SceneEntity {
    let (p, z) = (site.position_m, site.height_m);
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
}

/// A flat disc on the floor at `p` labelled with its id (the start and the goal).
fn marker_entity(id: &str, p: Vec2, color: Option<Color>) -> SceneEntity {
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
    e.texts.push(text(p.x, p.y, 0.5, id));
    e
}

/// The robot in its own frame `robot` (moved by `/tf`): its disc and its antenna.
fn robot_entity(world: &World) -> SceneEntity {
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
    robot
}

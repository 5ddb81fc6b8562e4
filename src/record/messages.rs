//! Builders of Foxglove messages: times, colours, poses, points, lines, entities, text.
use super::*;

/// Simulation time (s) to MCAP log time (ns).
pub fn time_ns(t_s: f64) -> u64 {
    (t_s.max(0.0) * 1e9).round() as u64
}

pub(super) fn stamp(t_s: f64) -> Option<Timestamp> {
    let ns = time_ns(t_s);
    Some(Timestamp::new(
        (ns / 1_000_000_000) as u32,
        (ns % 1_000_000_000) as u32,
    ))
}

pub(super) fn rgba(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

pub(super) fn pose_xyz_yaw(x: f64, y: f64, z: f64, yaw: f64) -> Option<Pose> {
    let (s, c) = (0.5 * yaw).sin_cos();
    Some(Pose {
        position: Some(Vector3 { x, y, z }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }),
    })
}

pub(super) fn p3(x: f64, y: f64, z: f64) -> Point3 {
    Point3 { x, y, z }
}

pub(super) fn polyline(
    points: &[Vec2],
    z: f64,
    thickness: f64,
    color: Option<Color>,
) -> LinePrimitive {
    LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: pose_xyz_yaw(0.0, 0.0, 0.0, 0.0),
        thickness,
        scale_invariant: false,
        points: points.iter().map(|p| p3(p.x, p.y, z)).collect(),
        color,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

pub(super) fn entity(id: &str, t_s: f64) -> SceneEntity {
    SceneEntity {
        timestamp: stamp(t_s),
        frame_id: "world".into(),
        id: id.into(),
        ..Default::default()
    }
}

/// A path as entity `id` at time `t_s`: the polyline through `pts` at height `z`, and a small
/// sphere on each of `marks` (the waypoints shown).
pub(super) fn path_entity(
    id: &str,
    t_s: f64,
    pts: &[Vec2],
    marks: &[Vec2],
    z: f64,
    thick: f64,
    color: Option<Color>,
) -> SceneEntity {
    let mut e = entity(id, t_s);
    e.lines.push(polyline(pts, z, thick, color));
    for p in marks {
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
    e
}

pub(super) fn text(x: f64, y: f64, z: f64, s: &str) -> TextPrimitive {
    TextPrimitive {
        pose: pose_xyz_yaw(x, y, z, 0.0),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: rgba(1.0, 1.0, 1.0, 1.0),
        text: s.into(),
    }
}

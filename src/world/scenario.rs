//! The scenario parts of a world file in SI units: the moving blockers, the disturbance of the
//! simulated robot, its sensor and its safety layer (DESIGN §11). Their checks are in
//! `validate/scenario.rs`.
use super::file::{BlockerFile, DisturbanceFile, SafetyFile, SensorFile};
use super::types::{
    Blocker, BlockerMotion, Disturbance, Localisation, Range, SafetySettings, Sensor,
};
use crate::geometry::Vec2;

fn v2(a: [f64; 2]) -> Vec2 {
    Vec2::new(a[0], a[1])
}

fn range(r: [f64; 2]) -> Range {
    Range { lo: r[0], hi: r[1] }
}

/// `[robot.sensor]` in SI units.
pub(super) fn sensor(s: SensorFile) -> Sensor {
    Sensor {
        range_m: s.range_m,
        fov_rad: s.fov_deg.to_radians(),
        occlusion: s.occlusion,
    }
}

/// `[robot.safety]` in SI units.
pub(super) fn safety(s: SafetyFile) -> SafetySettings {
    SafetySettings {
        reaction_s: s.reaction_s,
        margin_m: s.margin_m,
        decel_mps2: s.decel_mps2,
    }
}

/// A `[[blocker]]` (validated: exactly one of `path` and `walk`).
pub(super) fn blocker(b: &BlockerFile) -> Blocker {
    let motion = match (&b.path, &b.walk) {
        (Some(p), _) => BlockerMotion::Path {
            waypoints: p.waypoints_m.iter().copied().map(v2).collect(),
            speed_mps: p.speed_mps,
            looped: p.looped,
            start_s: p.start_s,
        },
        (None, Some(w)) => {
            let (a, c) = (w.region_m[0], w.region_m[1]);
            BlockerMotion::Walk {
                region: [
                    Vec2::new(a[0].min(c[0]), a[1].min(c[1])),
                    Vec2::new(a[0].max(c[0]), a[1].max(c[1])),
                ],
                start: v2(w.start_m),
                speed_mps: w.speed_mps,
                turn_rate_rad_s: w.turn_rate_dps.to_radians(),
                seed: w.seed,
            }
        }
        // Refused by the validator; a blocker that never moves if it ever got here.
        (None, None) => BlockerMotion::Path {
            waypoints: vec![Vec2::zeros(), Vec2::zeros()],
            speed_mps: 0.0,
            looped: false,
            start_s: 0.0,
        },
    };
    Blocker {
        kind: b.kind.clone(),
        semi_axes_m: b.semi_axes_m,
        height_m: b.height_m,
        motion,
    }
}

/// `[disturbance]` in SI units.
pub(super) fn disturbance(d: &DisturbanceFile) -> Disturbance {
    Disturbance {
        payload_kg: range(d.payload_kg),
        rolling_friction_scale: range(d.rolling_friction_scale),
        torque_constant_scale: range(d.torque_constant_scale),
        resistance_scale: range(d.resistance_scale),
        battery_resistance_ohm: range(d.battery_resistance_ohm),
        wheel_slip: range(d.wheel_slip),
        initial_position_sigma_m: d.initial_position_sigma_m,
        localisation: d.localisation.as_ref().map(|l| Localisation {
            position_sigma_m: l.position_sigma_m,
            heading_sigma_rad: l.heading_sigma_deg.to_radians(),
            rate_hz: l.rate_hz,
        }),
    }
}

//! The rapier2d world of an episode: static obstacle polygons circumscribing the elliptic
//! cylinders, static room walls, and the robot as a dynamic disc moved only by forces.
//!
//! # Determinism contract
//! Same world, same waypoints, same options ⇒ bit-identical episodes on one machine and build:
//! the physics step is fixed (`sim.step_s`, never wall-clock time), colliders are inserted in a
//! fixed order (obstacles in file order, then the walls, then the robot), contacts are examined
//! in that order, the only randomness is the seeded fading (ChaCha8, one stream per slot), and
//! nothing reads the clock. rapier is deterministic locally under these conditions (its
//! `enhanced-determinism` feature would extend that across platforms).

use rapier2d_f64::prelude::*;

use crate::geometry::{EllipticCylinder, Vec2};
use crate::world::World;

/// Largest allowed outward deviation of an obstacle polygon from its true ellipse (m).
pub const POLYGON_TOLERANCE_M: f64 = 0.005;

/// Thickness of the wall colliders outside the room (m).
const WALL_THICKNESS_M: f64 = 1.0;

/// Number of sides N of the circumscribed polygon that keeps the outward deviation of an
/// ellipse with largest semi-axis `a_max` within `tol`.
///
/// The polygon is the affine image (x ↦ R·diag(a, b)·x + c) of the regular N-gon circumscribing
/// the unit circle, whose vertices lie 1/cos(π/N) from the centre. The affine map keeps the
/// ellipse inside the polygon, and stretches the unit N-gon's largest deviation,
/// 1/cos(π/N) − 1, by at most a_max. So N is the least with a_max·(1/cos(π/N) − 1) ≤ tol
/// (at least 8).
pub fn polygon_sides(a_max: f64, tol: f64) -> usize {
    let c = 1.0 / (1.0 + tol / a_max);
    let n = (std::f64::consts::PI / c.acos()).ceil();
    (n as usize).max(8)
}

/// Bound on the outward deviation of the circumscribed N-gon of `e` (m): a_max·(1/cos(π/N) − 1).
pub fn polygon_deviation_bound(e: &EllipticCylinder, sides: usize) -> f64 {
    let a_max = e.semi_axes[0].max(e.semi_axes[1]);
    a_max * (1.0 / (std::f64::consts::PI / sides as f64).cos() - 1.0)
}

/// The vertices (counter-clockwise) of the N-gon circumscribing the footprint of `e`: the
/// boundary points at parametric angles 2πk/N pushed out by 1/cos(π/N).
pub fn circumscribed_polygon(e: &EllipticCylinder, sides: usize) -> Vec<Vec2> {
    let s = 1.0 / (std::f64::consts::PI / sides as f64).cos();
    (0..sides)
        .map(|k| {
            let theta = 2.0 * std::f64::consts::PI * k as f64 / sides as f64;
            e.center + (e.boundary_point(theta) - e.center) * s
        })
        .collect()
}

/// What the robot touched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "index")]
pub enum Contact {
    /// Obstacle `i` of the world (file order).
    Obstacle(usize),
    /// A room wall: 0 = x = 0, 1 = x = W, 2 = y = 0, 3 = y = H.
    Wall(usize),
    /// Blocker `i` of the world (file order).
    Blocker(usize),
}

/// The simulated world of one episode.
pub struct PhysicsScene {
    world: PhysicsWorld,
    robot: RigidBodyHandle,
    robot_collider: ColliderHandle,
    /// Static colliders in insertion order with what they are.
    statics: Vec<(ColliderHandle, Contact)>,
    /// Static colliders the robot may touch (from collision events), by index in `statics`.
    candidates: Vec<usize>,
    events: ChannelEventCollector,
    collision_rx: std::sync::mpsc::Receiver<CollisionEvent>,
    _force_rx: std::sync::mpsc::Receiver<ContactForceEvent>,
    _tear_rx: std::sync::mpsc::Receiver<SoftBodyTearEvent>,
    /// Obstacle polygons (for the recording and tests).
    polygons: Vec<Vec<Vec2>>,
    /// The blockers' kinematic bodies, in world order.
    blockers: Vec<RigidBodyHandle>,
}

fn gv(v: Vec2) -> Vector {
    Vector::new(v.x, v.y)
}

impl PhysicsScene {
    /// Builds the scene of `world` with the robot at rest at `start`.
    pub fn new(world: &World, start: Vec2) -> PhysicsScene {
        let mut pw = PhysicsWorld::new();
        pw.gravity = Vector::ZERO;
        pw.integration_parameters.dt = world.sim.step_s;

        let mut statics = Vec::new();
        let mut polygons = Vec::new();
        for (i, e) in world.obstacles.iter().enumerate() {
            let a_max = e.semi_axes[0].max(e.semi_axes[1]);
            let poly = circumscribed_polygon(e, polygon_sides(a_max, POLYGON_TOLERANCE_M));
            let pts: Vec<Vector> = poly.iter().map(|p| gv(*p)).collect();
            // A regular N-gon image is strictly convex, so the hull always exists; fall back
            // to the bounding box of the ellipse if parry ever disagreed.
            let builder = ColliderBuilder::convex_hull(&pts).unwrap_or_else(|| {
                let (lo, hi) = e.aabb();
                let c = (lo + hi) * 0.5;
                ColliderBuilder::cuboid(0.5 * (hi.x - lo.x), 0.5 * (hi.y - lo.y)).translation(gv(c))
            });
            let h = pw.insert_collider(builder.friction(0.5).restitution(0.0), None);
            statics.push((h, Contact::Obstacle(i)));
            polygons.push(poly);
        }
        let [w, h] = world.room_m;
        let t = WALL_THICKNESS_M;
        let walls = [
            (Vec2::new(-t, 0.5 * h), t, 0.5 * h + 2.0 * t),
            (Vec2::new(w + t, 0.5 * h), t, 0.5 * h + 2.0 * t),
            (Vec2::new(0.5 * w, -t), 0.5 * w + 2.0 * t, t),
            (Vec2::new(0.5 * w, h + t), 0.5 * w + 2.0 * t, t),
        ];
        for (i, (c, hx, hy)) in walls.into_iter().enumerate() {
            let b = ColliderBuilder::cuboid(hx, hy)
                .translation(gv(c))
                .friction(0.5)
                .restitution(0.0);
            let handle = pw.insert_collider(b, None);
            statics.push((handle, Contact::Wall(i)));
        }

        let body = RigidBodyBuilder::dynamic()
            .translation(gv(start))
            .lock_rotations()
            .can_sleep(false)
            .linear_damping(0.0)
            .angular_damping(0.0);
        let collider = ColliderBuilder::ball(world.robot.radius_m)
            .mass(world.robot.mass_kg)
            .friction(0.5)
            .restitution(0.0)
            .active_events(ActiveEvents::COLLISION_EVENTS);
        let (robot, robot_collider) = pw.insert(body, collider);

        // Blockers: kinematic bodies moved to their poses each step (they push the robot and
        // pass through the static colliders, which their motion avoids). Inserted after the
        // robot so that a world without blockers builds exactly as before.
        let mut blockers = Vec::with_capacity(world.blockers.len());
        for (i, b) in world.blockers.iter().enumerate() {
            let shape = EllipticCylinder::new(Vec2::zeros(), b.semi_axes_m, 0.0, b.height_m);
            let a_max = b.semi_axes_m[0].max(b.semi_axes_m[1]);
            let poly = circumscribed_polygon(&shape, polygon_sides(a_max, POLYGON_TOLERANCE_M));
            let pts: Vec<Vector> = poly.iter().map(|p| gv(*p)).collect();
            let builder = ColliderBuilder::convex_hull(&pts)
                .unwrap_or_else(|| ColliderBuilder::ball(a_max))
                .friction(0.5)
                .restitution(0.0);
            let body =
                pw.insert_body(RigidBodyBuilder::kinematic_position_based().can_sleep(false));
            let h = pw.insert_collider(builder, Some(body));
            statics.push((h, Contact::Blocker(i)));
            blockers.push(body);
        }

        let (ctx, collision_rx) = std::sync::mpsc::channel();
        let (ftx, force_rx) = std::sync::mpsc::channel();
        let (ttx, tear_rx) = std::sync::mpsc::channel();
        PhysicsScene {
            world: pw,
            robot,
            robot_collider,
            statics,
            candidates: Vec::new(),
            events: ChannelEventCollector::new(ctx, ftx, ttx),
            collision_rx,
            _force_rx: force_rx,
            _tear_rx: tear_rx,
            polygons,
            blockers,
        }
    }

    /// Puts blocker `i` at `center` with `heading_rad` now (before the first step).
    pub fn place_blocker(&mut self, i: usize, center: Vec2, heading_rad: f64) {
        if let Some(&h) = self.blockers.get(i) {
            self.world.bodies[h].set_position(Pose::new(gv(center), heading_rad), true);
        }
    }

    /// Moves blocker `i` to `center` with `heading_rad` over the next step.
    pub fn move_blocker(&mut self, i: usize, center: Vec2, heading_rad: f64) {
        if let Some(&h) = self.blockers.get(i) {
            self.world.bodies[h].set_next_kinematic_position(Pose::new(gv(center), heading_rad));
        }
    }

    /// The obstacle polygons, in world order.
    pub fn polygons(&self) -> &[Vec<Vec2>] {
        &self.polygons
    }

    /// The robot's position (m).
    pub fn position(&self) -> Vec2 {
        let t = self.world.bodies[self.robot].translation();
        Vec2::new(t.x, t.y)
    }

    /// The robot's velocity (m/s).
    pub fn velocity(&self) -> Vec2 {
        let v = self.world.bodies[self.robot].linvel();
        Vec2::new(v.x, v.y)
    }

    /// Adds `kg` to the robot's mass (a payload; nothing when 0).
    pub fn add_payload(&mut self, kg: f64) {
        if kg != 0.0 {
            let m = self.world.colliders[self.robot_collider].mass();
            self.world.colliders[self.robot_collider].set_mass(m + kg);
        }
    }

    /// The robot's mass as rapier sees it (kg).
    pub fn mass_kg(&self) -> f64 {
        self.world.bodies[self.robot].mass()
    }

    /// Advances one fixed step with `force` (N) acting on the robot during it (the force is
    /// reset first: rapier's forces persist otherwise). Returns what the robot truly touches
    /// after the step, with the penetration depth (m, > 0), in insertion order.
    pub fn step(&mut self, force: Vec2) -> Vec<(Contact, f64)> {
        {
            let body = &mut self.world.bodies[self.robot];
            body.reset_forces(true);
            body.add_force(gv(force), true);
        }
        self.world.step_with_events(&(), &self.events);
        // Events are a pre-filter: "Started" includes speculative contacts within the
        // prediction distance, so real contact is decided from the narrow phase below.
        while let Ok(ev) = self.collision_rx.try_recv() {
            let other = if ev.collider1() == self.robot_collider {
                ev.collider2()
            } else {
                ev.collider1()
            };
            if let Some(idx) = self.statics.iter().position(|(h, _)| *h == other) {
                match ev {
                    CollisionEvent::Started(..) => {
                        if !self.candidates.contains(&idx) {
                            self.candidates.push(idx);
                        }
                    }
                    CollisionEvent::Stopped(..) => self.candidates.retain(|&c| c != idx),
                }
            }
        }
        self.candidates.sort_unstable();
        let mut touching = Vec::new();
        let robot = &self.world.colliders[self.robot_collider];
        for &idx in &self.candidates {
            let (h, what) = self.statics[idx];
            let other = &self.world.colliders[h];
            // The narrow phase's manifolds are computed before the solver moves the body
            // (and are recycled between steps), so a contact is decided by an exact query
            // on the positions after the step.
            let c = rapier2d_f64::parry::query::contact(
                robot.position(),
                robot.shape(),
                other.position(),
                other.shape(),
                0.0,
            );
            if let Ok(Some(c)) = c {
                if c.dist < 0.0 {
                    touching.push((what, -c.dist));
                }
            }
        }
        touching
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sides_meet_the_tolerance() {
        for a in [0.1, 1.0, 3.0, 10.0] {
            let n = polygon_sides(a, 0.01);
            let e = EllipticCylinder::new(Vec2::zeros(), [a, 0.5 * a], 0.3, 1.0);
            assert!(polygon_deviation_bound(&e, n) <= 0.01 + 1e-12);
            if n > 8 {
                assert!(polygon_deviation_bound(&e, n - 1) > 0.01);
            }
        }
    }
}

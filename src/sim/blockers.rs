//! The moving blockers of an episode (DESIGN §11): each blocker's pose at every physics step,
//! from its scripted path (closed form in its own clock) or its seeded random walk (stepped
//! with the physics), as an elliptic cylinder for the radio's LOS test, the physics and the
//! sensor.
//!
//! **Blockers yield.** A blocker whose next step would bring it within [`YIELD_GAP_M`] of the
//! robot's disc, closer than it is, does not take the step (a path blocker's clock stops): a
//! person or a driver stops for a robot in the way rather than push it across the floor. A
//! contact is therefore the robot's doing, and a collision when the robot moves. A path
//! blocker kept waiting [`PATIENCE_S`] steps back along its path for [`BACK_OFF_S`] (a person
//! making room), and a walker turns about at once, so that a robot stopped for them is not
//! stopped for ever.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::geometry::{EllipticCylinder, Vec2};
use crate::world::{Blocker, BlockerMotion, World};

/// ChaCha8 stream of random walk `seed` is this plus `seed` (the fading uses streams 0, 1, …
/// one per coherence block; the disturbance and the localisation have their own).
pub const WALK_STREAM_BASE: u64 = 1 << 48;

/// A blocker stops this close to the robot's disc rather than come closer (m).
pub const YIELD_GAP_M: f64 = 0.02;

/// How long a path blocker waits for the robot before it steps back (s).
pub const PATIENCE_S: f64 = 1.0;

/// How long it then walks back along its path (s).
pub const BACK_OFF_S: f64 = 2.0;

/// A random walk draws a new turn rate and speed every this many seconds.
pub const WALK_TURN_INTERVAL_S: f64 = 1.0;

/// A blocker's state: where it is, where it heads, how fast.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockerPose {
    /// Centre (m).
    pub center: Vec2,
    /// Heading of the first semi-axis (rad): the direction of motion, held when it stops.
    pub heading_rad: f64,
    /// Velocity (m/s).
    pub velocity: Vec2,
}

/// A random walk's state between steps.
#[derive(Debug, Clone)]
struct Walker {
    rng: ChaCha8Rng,
    turn_rate_rad_s: f64,
    speed_mps: f64,
    next_draw_s: f64,
}

/// Every blocker of a world, moved step by step.
#[derive(Debug, Clone)]
pub struct Blockers {
    specs: Vec<Blocker>,
    poses: Vec<BlockerPose>,
    walkers: Vec<Option<Walker>>,
    cylinders: Vec<EllipticCylinder>,
    obstacles: Vec<EllipticCylinder>,
    /// Each path blocker's own clock (s): it stops while the blocker yields, and runs back
    /// while it backs off.
    clocks: Vec<f64>,
    /// Each path blocker's wait for the robot so far, and the back-off left (s).
    waits: Vec<(f64, f64)>,
    /// Times a blocker yielded to the robot (steps).
    pub yield_steps: usize,
}

impl Blockers {
    /// The blockers of `world` at t = 0; the walks draw from `seed` (the episode's).
    pub fn new(world: &World, seed: u64) -> Blockers {
        let specs = world.blockers.clone();
        let walkers = specs
            .iter()
            .map(|b| match &b.motion {
                BlockerMotion::Walk { seed: s, .. } => {
                    let mut rng = ChaCha8Rng::seed_from_u64(seed);
                    rng.set_stream(WALK_STREAM_BASE.wrapping_add(*s));
                    Some(Walker {
                        rng,
                        turn_rate_rad_s: 0.0,
                        speed_mps: 0.0,
                        next_draw_s: 0.0,
                    })
                }
                BlockerMotion::Path { .. } => None,
            })
            .collect();
        let mut b = Blockers {
            poses: specs.iter().map(|s| initial_pose(&s.motion)).collect(),
            specs,
            walkers,
            cylinders: Vec::new(),
            obstacles: world.obstacles.clone(),
            clocks: vec![0.0; world.blockers.len()],
            waits: vec![(0.0, 0.0); world.blockers.len()],
            yield_steps: 0,
        };
        b.rebuild();
        b
    }

    /// Number of blockers.
    pub fn len(&self) -> usize {
        self.specs.len()
    }

    /// True without blockers.
    pub fn is_empty(&self) -> bool {
        self.specs.is_empty()
    }

    /// The blockers as written.
    pub fn specs(&self) -> &[Blocker] {
        &self.specs
    }

    /// The top speed of blocker `i` (m/s): its path's speed or its walk's largest.
    pub fn top_speed_mps(&self, i: usize) -> f64 {
        match &self.specs[i].motion {
            BlockerMotion::Path { speed_mps, .. } => *speed_mps,
            BlockerMotion::Walk { speed_mps, .. } => speed_mps[1],
        }
    }

    /// The poses now.
    pub fn poses(&self) -> &[BlockerPose] {
        &self.poses
    }

    /// The blockers now, as elliptic cylinders.
    pub fn cylinders(&self) -> &[EllipticCylinder] {
        &self.cylinders
    }

    /// Moves every blocker over a step of `dt` ending at `t1_s`, each yielding to the robot's
    /// disc (centre `robot`, radius `radius_m`).
    pub fn advance(&mut self, t1_s: f64, dt: f64, (robot, radius_m): (Vec2, f64)) {
        if self.specs.is_empty() {
            return;
        }
        for i in 0..self.specs.len() {
            let (pose, clock) = match &self.specs[i].motion {
                BlockerMotion::Path { .. } => {
                    let backing = self.waits[i].1 > 0.0;
                    let c = if backing {
                        self.waits[i].1 -= dt;
                        (self.clocks[i] - dt).max(0.0)
                    } else {
                        self.clocks[i] + dt
                    };
                    let mut p = path_pose(&self.specs[i].motion, c, self.poses[i]);
                    if backing {
                        p.velocity = -p.velocity;
                    }
                    (p, c)
                }
                BlockerMotion::Walk { .. } => (self.walk_step(i, t1_s - dt, dt), t1_s),
            };
            let s = &self.specs[i];
            let gap = |p: &BlockerPose| {
                EllipticCylinder::new(p.center, s.semi_axes_m, p.heading_rad, s.height_m)
                    .signed_distance(robot)
                    - radius_m
            };
            let reach = s.semi_axes_m[0].max(s.semi_axes_m[1]);
            let near = (pose.center - robot).norm() < reach + radius_m + YIELD_GAP_M + 1e-9;
            if near && gap(&pose) < YIELD_GAP_M && gap(&pose) < gap(&self.poses[i]) {
                self.yield_steps += 1;
                self.poses[i].velocity = Vec2::zeros();
                if let BlockerMotion::Walk { .. } = s.motion {
                    self.poses[i].heading_rad += std::f64::consts::PI;
                } else {
                    self.waits[i].0 += dt;
                    if self.waits[i].0 >= PATIENCE_S {
                        self.waits[i] = (0.0, BACK_OFF_S);
                    }
                }
                self.rebuild();
                continue;
            }
            self.waits[i].0 = 0.0;
            self.poses[i] = pose;
            self.clocks[i] = clock;
        }
        self.rebuild();
    }

    fn rebuild(&mut self) {
        self.cylinders = self
            .specs
            .iter()
            .zip(&self.poses)
            .map(|(s, p)| EllipticCylinder::new(p.center, s.semi_axes_m, p.heading_rad, s.height_m))
            .collect();
    }

    /// One step of walk `i` over [t0, t0 + dt): a new turn rate and speed every
    /// [`WALK_TURN_INTERVAL_S`]; a step that would leave the region or touch an obstacle is not
    /// taken, and the walker turns about instead.
    fn walk_step(&mut self, i: usize, t0: f64, dt: f64) -> BlockerPose {
        let BlockerMotion::Walk {
            region,
            speed_mps,
            turn_rate_rad_s,
            ..
        } = self.specs[i].motion
        else {
            return self.poses[i];
        };
        let reach = self.specs[i].semi_axes_m[0].max(self.specs[i].semi_axes_m[1]);
        let Some(w) = self.walkers[i].as_mut() else {
            return self.poses[i];
        };
        if t0 >= w.next_draw_s - 1e-12 {
            let u: f64 = w.rng.random();
            let v: f64 = w.rng.random();
            w.turn_rate_rad_s = (2.0 * u - 1.0) * turn_rate_rad_s;
            w.speed_mps = speed_mps[0] + v * (speed_mps[1] - speed_mps[0]);
            w.next_draw_s += WALK_TURN_INTERVAL_S;
        }
        let p = self.poses[i];
        let heading = p.heading_rad + w.turn_rate_rad_s * dt;
        let dir = Vec2::new(heading.cos(), heading.sin());
        let next = p.center + dir * (w.speed_mps * dt);
        let inside = next.x >= region[0].x
            && next.y >= region[0].y
            && next.x <= region[1].x
            && next.y <= region[1].y;
        let clear = self
            .obstacles
            .iter()
            .all(|o| o.clears_disc(next, reach) || o.signed_distance(next) > reach);
        if inside && clear {
            BlockerPose {
                center: next,
                heading_rad: heading,
                velocity: dir * w.speed_mps,
            }
        } else {
            BlockerPose {
                center: p.center,
                heading_rad: heading + std::f64::consts::PI,
                velocity: Vec2::zeros(),
            }
        }
    }
}

fn initial_pose(m: &BlockerMotion) -> BlockerPose {
    match m {
        BlockerMotion::Path { waypoints, .. } => {
            let d = first_leg(waypoints);
            BlockerPose {
                center: waypoints[0],
                heading_rad: d.y.atan2(d.x),
                velocity: Vec2::zeros(),
            }
        }
        BlockerMotion::Walk { start, .. } => BlockerPose {
            center: *start,
            heading_rad: 0.0,
            velocity: Vec2::zeros(),
        },
    }
}

fn first_leg(w: &[Vec2]) -> Vec2 {
    w.windows(2)
        .map(|p| p[1] - p[0])
        .find(|d| d.norm() > 1e-9)
        .unwrap_or(Vec2::new(1.0, 0.0))
}

/// The pose of a path blocker at `t_s` (`prev` holds the heading once it stops).
pub fn path_pose(m: &BlockerMotion, t_s: f64, prev: BlockerPose) -> BlockerPose {
    let BlockerMotion::Path {
        waypoints,
        speed_mps,
        looped,
        start_s,
    } = m
    else {
        return prev;
    };
    let mut legs: Vec<(Vec2, Vec2)> = waypoints.windows(2).map(|w| (w[0], w[1])).collect();
    if *looped {
        legs.push((waypoints[waypoints.len() - 1], waypoints[0]));
    }
    let total: f64 = legs.iter().map(|(a, b)| (b - a).norm()).sum();
    let mut s = speed_mps * (t_s - start_s).max(0.0);
    let moving = t_s > *start_s && (*looped || s < total);
    if *looped && total > 0.0 {
        s %= total;
    }
    for (a, b) in &legs {
        let len = (b - a).norm();
        if s <= len && len > 1e-12 {
            let dir = (b - a) / len;
            return BlockerPose {
                center: a + dir * s,
                heading_rad: dir.y.atan2(dir.x),
                velocity: if moving {
                    dir * *speed_mps
                } else {
                    Vec2::zeros()
                },
            };
        }
        s -= len;
    }
    BlockerPose {
        center: waypoints[waypoints.len() - 1],
        heading_rad: prev.heading_rad,
        velocity: Vec2::zeros(),
    }
}

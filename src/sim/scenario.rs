//! What a scenario adds to an episode (DESIGN §11): the moving blockers, the robot's belief
//! of its pose, its safety layer, and what they measure (the AP link's blockage by blockers,
//! the clearance to them).

use super::blockers::Blockers;
use super::disturbance::{DrawnDisturbance, PoseEstimator};
use super::physics::PhysicsScene;
use super::safety::SafetyLayer;
use crate::geometry::Vec2;
use crate::world::World;

/// The scenario state of one episode.
pub(super) struct ScenarioState {
    /// The blockers.
    pub blockers: Blockers,
    /// The robot's estimate of its position.
    pub estimator: PoseEstimator,
    /// The safety layer.
    pub safety: SafetyLayer,
    /// This episode's robot.
    pub drawn: DrawnDisturbance,
    /// Time the AP ray was blocked by a blocker (s).
    pub blockage_s: f64,
    /// (clearance, time) of the least clearance to a blocker.
    pub min_clearance_blockers: Option<(f64, f64)>,
}

impl ScenarioState {
    /// The scenario of `world` for episode `seed`: the robot believes it starts at q_0 and
    /// truly starts at q_0 plus the drawn initial error.
    pub fn new(world: &World, seed: u64, safety: bool) -> ScenarioState {
        let d = &world.disturbance;
        let drawn = DrawnDisturbance::draw(d, seed);
        let blockers = Blockers::new(world, seed);
        ScenarioState {
            estimator: PoseEstimator::new(d.localisation, -drawn.initial_error(), seed),
            safety: SafetyLayer::new(world, safety),
            drawn,
            blockers,
            blockage_s: 0.0,
            min_clearance_blockers: None,
        }
    }

    /// Puts the blockers at their t = 0 poses in `scene`.
    pub fn place(&self, scene: &mut PhysicsScene) {
        for (i, p) in self.blockers.poses().iter().enumerate() {
            scene.place_blocker(i, p.center, p.heading_rad);
        }
    }

    /// Moves the blockers to `t1_s` (from `t1_s − dt`), yielding to the robot (disc of
    /// `radius_m`), and tells `scene` where they go.
    pub fn advance(&mut self, scene: &mut PhysicsScene, t1_s: f64, dt: f64, radius_m: f64) {
        if self.blockers.is_empty() {
            return;
        }
        self.blockers
            .advance(t1_s, dt, (scene.position(), radius_m));
        for (i, p) in self.blockers.poses().iter().enumerate() {
            scene.move_blocker(i, p.center, p.heading_rad);
        }
    }

    /// The blockers now to `observer` (nothing without blockers).
    pub fn report<R>(&self, t_s: f64, observer: &mut dyn super::observer::EpisodeObserver<R>) {
        if self.blockers.is_empty() {
            return;
        }
        let samples: Vec<super::observer::BlockerSample<'_>> = self
            .blockers
            .specs()
            .iter()
            .zip(self.blockers.poses())
            .enumerate()
            .map(|(i, (s, p))| super::observer::BlockerSample {
                index: i,
                kind: &s.kind,
                center: [p.center.x, p.center.y],
                heading_rad: p.heading_rad,
                velocity: [p.velocity.x, p.velocity.y],
                semi_axes_m: s.semi_axes_m,
                height_m: s.height_m,
                sensed: self.safety.sensed.contains(&i),
            })
            .collect();
        observer.blockers(t_s, &samples);
    }

    /// The least clearance from a robot disc of `radius_m` at `q` (time `t_s`) to the
    /// blockers, kept when it is a new minimum; `None` without blockers.
    pub fn measure_clearance(&mut self, q: Vec2, radius_m: f64, t_s: f64) -> Option<f64> {
        let cyl = self.blockers.cylinders();
        if cyl.is_empty() {
            return None;
        }
        let best = self.min_clearance_blockers.map(|(c, _)| c);
        let lb = crate::geometry::signed_distance_lower_bound(cyl, q).map(|d| d - radius_m);
        if best.is_some_and(|b| lb.is_some_and(|l| l >= b)) {
            return None;
        }
        let c = crate::geometry::nearest_signed_distance(cyl, q).map(|d| d - radius_m);
        if let Some(c) = c {
            if best.is_none_or(|b| c < b) {
                self.min_clearance_blockers = Some((c, t_s));
            }
        }
        c
    }
}

//! Contacts and clearance over an episode: each contact from its first to its last step
//! (`ContactLog`), and the least clearance to the true obstacles (`ClearanceMeter`).

use serde::Serialize;

use super::observer::EpisodeObserver;
use super::physics::Contact;
use crate::geometry::{
    nearest_signed_distance, signed_distance_lower_bound, EllipticCylinder, Vec2,
};

/// One contact of the robot with an obstacle polygon or a wall (from first to last step of
/// true contact).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CollisionRecord {
    /// What was touched.
    pub contact: Contact,
    /// Time of the first step in contact (s).
    pub start_s: f64,
    /// Time of the first step out of contact again (s), if it ended.
    pub end_s: Option<f64>,
    /// Deepest penetration during the contact (m).
    pub max_depth_m: f64,
    /// A blocker touched the robot while it stood (slower than
    /// [`super::safety::STOPPED_SPEED_MPS`] at the step before): a passive contact, not a
    /// collision of the robot's (DESIGN §11).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub passive: bool,
}

impl CollisionRecord {
    /// True for a collision of the robot's (every contact but a passive one).
    pub fn is_collision(&self) -> bool {
        !self.passive
    }
}

/// Every contact of an episode, in time order, and those still going on.
#[derive(Debug, Clone, Default)]
pub(super) struct ContactLog {
    /// Every contact, in time order.
    pub collisions: Vec<CollisionRecord>,
    /// The contacts going on: what is touched and its index in `collisions`, by contact.
    active: Vec<(Contact, usize)>,
}

impl ContactLog {
    /// Takes the contacts `touching` (with their depths) after the step ending at `t1_s`
    /// of a robot that moved at `speed_mps` before it: ends those no longer touching, deepens
    /// or begins the others, and tells `observer`.
    pub fn update<R>(
        &mut self,
        touching: Vec<(Contact, f64)>,
        (t1_s, speed_mps): (f64, f64),
        observer: &mut dyn EpisodeObserver<R>,
    ) {
        let (collisions, active) = (&mut self.collisions, &mut self.active);
        // Contacts that ended.
        let mut i = 0;
        while i < active.len() {
            let (c, idx) = active[i];
            if touching.iter().any(|(w, _)| *w == c) {
                i += 1;
            } else {
                collisions[idx].end_s = Some(t1_s);
                observer.collision(&collisions[idx], t1_s);
                active.swap_remove(i);
            }
        }
        for (c, depth) in touching {
            match active.iter().find(|(w, _)| *w == c) {
                Some(&(_, idx)) => {
                    let r = &mut collisions[idx];
                    r.max_depth_m = r.max_depth_m.max(depth);
                }
                None => {
                    collisions.push(CollisionRecord {
                        contact: c,
                        start_s: t1_s,
                        end_s: None,
                        max_depth_m: depth,
                        passive: matches!(c, Contact::Blocker(_))
                            && speed_mps < super::safety::STOPPED_SPEED_MPS,
                    });
                    active.push((c, collisions.len() - 1));
                    if let Some(r) = collisions.last() {
                        observer.collision(r, t1_s);
                    }
                }
            }
        }
        active.sort_by_key(|(c, _)| *c);
    }
}

/// The least clearance (signed distance to the nearest true ellipse minus the robot radius)
/// over the steps, and when it was reached.
#[derive(Debug, Clone, Copy)]
pub(super) struct ClearanceMeter {
    radius_m: f64,
    /// (clearance, time) of the minimum so far.
    pub min: Option<(f64, f64)>,
}

impl ClearanceMeter {
    /// For a robot of radius `radius_m`.
    pub fn new(radius_m: f64) -> ClearanceMeter {
        ClearanceMeter {
            radius_m,
            min: None,
        }
    }

    /// The clearance at `q` (time `t_s`) to `obstacles`, where it is reported (`sampled`) or
    /// could be a new minimum (its lower bound is below the minimum so far); elsewhere it
    /// cannot matter and is `None` (as it is without obstacles).
    pub fn measure(
        &mut self,
        obstacles: &[EllipticCylinder],
        q: Vec2,
        t_s: f64,
        sampled: bool,
    ) -> Option<f64> {
        let radius = self.radius_m;
        let clearance = if sampled
            || self.min.is_none_or(|(m, _)| {
                signed_distance_lower_bound(obstacles, q).is_some_and(|lb| lb - radius < m)
            }) {
            nearest_signed_distance(obstacles, q).map(|d| d - radius)
        } else {
            None
        };
        if let Some(c) = clearance {
            if self.min.is_none_or(|(m, _)| c < m) {
                self.min = Some((c, t_s));
            }
        }
        clearance
    }
}

//! The robot's range sensor and its reactive safety layer (DESIGN §11).
//!
//! **The sensor** scans at [`SCAN_HZ`]: a blocker is sensed when some point of it lies
//! within `range_m`, inside the field of view centred on the direction of motion, and (with
//! `occlusion`) a line from the robot to its centre, or to either end of its chord across the
//! line of sight, clears every static obstacle's footprint. Between scans the sensed set is
//! held and its members are tracked exactly. Static obstacles and walls are known from the map.
//!
//! **The layer** slows the reference in time (the plan's path is kept, its clock runs at
//! s ∈ [0, 1]; τ = t − delay) so that the robot can always stop before any body: it brakes
//! (s falls at the rate that decelerates the reference by `decel_mps2`) whenever the stopping
//! manoeuvre from the current speed u — u·t_r at speed, then braking at a along the plan's
//! path, shifted by the current tracking offset — would bring it within `margin_m` of a
//! sensed blocker that may move anywhere at up to its top speed (one that comes closer), or
//! within 0 m of an obstacle or a wall; it speeds up again at the same rate while the faster
//! manoeuvre is safe.
//! A blocker that walks into the stopped robot is a passive contact, which slowing cannot
//! prevent. The layer does not steer: a body that stays in the path stops the robot until a
//! replan (`--replan`, the deviation trigger) finds a way round.

use super::blockers::Blockers;
use crate::geometry::{EllipticCylinder, Vec2};
use crate::trajectory::Reference;
use crate::world::{SafetySettings, Sensor, World};

/// Scans per second of the range sensor.
pub const SCAN_HZ: f64 = 20.0;

/// Below this the robot counts as stopped (m/s).
pub const STOPPED_SPEED_MPS: f64 = 0.05;

/// What the layer keeps between the robot's disc and a wall (m): a plan may park the robot at
/// exactly its radius from a wall (a graph walk under the AP when a re-solve is short of its
/// budget), where a disturbed robot's overshoot touches it.
pub const WALL_CLEARANCE_M: f64 = 0.05;

/// How much deeper than the path's first point a later point must reach into the wall band or
/// an obstacle to count as going deeper (m): round-off along a path parallel to a wall.
const STATIC_DEPTH_TOL_M: f64 = 1e-9;

/// Step of the samples of the plan's path ahead (s of reference time).
const PATH_SAMPLE_S: f64 = 0.1;

/// Braking that resumes within this time of the last counts as the same intervention (s).
pub const INTERVENTION_GAP_S: f64 = 1.0;

/// Samples of the braking manoeuvre checked against each sensed blocker.
const BRAKE_SAMPLES: usize = 8;

/// What made the layer brake.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Threat {
    /// A sensed blocker (world order) that the stopping manoeuvre would come within the margin
    /// of; `gap_m` is its clearance now (m, by the blocker's bounding disc).
    Blocker {
        /// Its index.
        index: usize,
        /// Clearance now (m).
        gap_m: f64,
    },
    /// An obstacle on the plan's path within the stopping distance.
    Obstacle,
    /// A wall on the plan's path within the stopping distance.
    Wall,
}

/// The sensor and the layer of one episode.
#[derive(Debug, Clone)]
pub struct SafetyLayer {
    enabled: bool,
    settings: SafetySettings,
    sensor: Sensor,
    radius_m: f64,
    room_m: [f64; 2],
    obstacles: Vec<EllipticCylinder>,
    /// The reference clock's rate s.
    pub scale: f64,
    /// t − τ: time the reference is behind (s).
    pub delay_s: f64,
    braking: bool,
    last_brake_s: f64,
    heading_rad: f64,
    next_scan_s: f64,
    /// The blockers sensed at the last scan (indices).
    pub sensed: Vec<usize>,
    /// Times the layer began to brake.
    pub interventions: usize,
    /// Time with the reference stopped by the layer (s).
    pub stopped_s: f64,
    path: Vec<(f64, Vec2)>,
    /// The threat of an intervention that began at the last update, until taken.
    began: Option<Threat>,
}

impl SafetyLayer {
    /// The layer of `world`'s robot; `enabled = false` leaves the reference untouched.
    pub fn new(world: &World, enabled: bool) -> SafetyLayer {
        SafetyLayer {
            enabled,
            settings: world.robot.safety,
            sensor: world.robot.sensor,
            radius_m: world.robot.radius_m,
            room_m: world.room_m,
            obstacles: world.obstacles.clone(),
            scale: 1.0,
            delay_s: 0.0,
            braking: false,
            last_brake_s: f64::NEG_INFINITY,
            heading_rad: 0.0,
            next_scan_s: 0.0,
            sensed: Vec::new(),
            interventions: 0,
            stopped_s: 0.0,
            path: Vec::new(),
            began: None,
        }
    }

    /// True when the layer acts.
    pub fn enabled(&self) -> bool {
        self.enabled
    }

    /// True while the layer holds the robot: braking with the reference's clock stopped. The
    /// tracker then holds the robot where it is.
    pub fn holding(&self) -> bool {
        self.braking && self.scale == 0.0
    }

    /// The threat of an intervention that began at the last update (once).
    pub fn take_intervention(&mut self) -> Option<Threat> {
        self.began.take()
    }

    /// True while it brakes.
    pub fn braking(&self) -> bool {
        self.braking
    }

    /// The reference time τ = t − delay.
    pub fn reference_time(&self, t_s: f64) -> f64 {
        t_s - self.delay_s
    }

    /// A replan put a new reference in force from `t_s`: it is no longer behind.
    pub fn restart(&mut self) {
        self.delay_s = 0.0;
    }

    /// One control step at `t_s` for a robot believed at `q` moving at `v`, following
    /// `reference` (at τ), among `blockers`: scans when due, then sets s and advances the
    /// delay over the step `dt`. Returns τ at `t_s` and s.
    pub fn update(
        &mut self,
        t_s: f64,
        (q, v): (Vec2, Vec2),
        reference: &Reference,
        blockers: &Blockers,
        dt: f64,
    ) -> (f64, f64) {
        let tau = self.reference_time(t_s);
        if !self.enabled {
            return (tau, 1.0);
        }
        let (q_ref, v_ref) = reference.at(tau);
        if v.norm() > STOPPED_SPEED_MPS {
            self.heading_rad = v.y.atan2(v.x);
        } else if v_ref.norm() > STOPPED_SPEED_MPS {
            self.heading_rad = v_ref.y.atan2(v_ref.x);
        }
        if t_s >= self.next_scan_s - 1e-12 && !blockers.is_empty() {
            self.scan(q, blockers);
            self.next_scan_s += 1.0 / SCAN_HZ;
        }
        let v_path = v_ref.norm();
        let u = v.norm().max(self.scale * v_path);
        let a = self.settings.decel_mps2;
        let ds = if v_path > 1e-9 { a * dt / v_path } else { 1.0 };
        let offset = q - q_ref;
        if let Some(threat) = self.threat(u, tau, offset, reference, blockers) {
            if !self.braking && t_s - self.last_brake_s > INTERVENTION_GAP_S {
                self.interventions += 1;
                self.began = Some(threat);
            }
            self.braking = true;
            self.last_brake_s = t_s;
            self.scale = (self.scale - ds).max(0.0);
        } else {
            self.braking = false;
            if self.scale < 1.0
                && self
                    .threat(u + a * dt, tau, offset, reference, blockers)
                    .is_none()
            {
                self.scale = (self.scale + ds).min(1.0);
            }
        }
        if self.scale < 1e-9 && v_path > STOPPED_SPEED_MPS {
            self.stopped_s += dt;
        }
        self.delay_s += (1.0 - self.scale) * dt;
        (tau, self.scale)
    }

    /// The sensor's scan from `q`.
    fn scan(&mut self, q: Vec2, blockers: &Blockers) {
        let s = self.sensor;
        self.sensed.clear();
        for (i, b) in blockers.cylinders().iter().enumerate() {
            let reach = b.semi_axes[0].max(b.semi_axes[1]);
            let d = b.center - q;
            let dist = d.norm();
            if dist - reach > s.range_m {
                continue;
            }
            if dist > reach && s.fov_rad < std::f64::consts::TAU - 1e-9 {
                let off = angle_diff(d.y.atan2(d.x), self.heading_rad).abs();
                let half_width = (reach / dist).asin();
                if off - half_width > 0.5 * s.fov_rad {
                    continue;
                }
            }
            if s.occlusion && dist > reach {
                let n = Vec2::new(-d.y, d.x) / dist * reach;
                let visible = [b.center, b.center + n, b.center - n]
                    .iter()
                    .any(|p| self.obstacles.iter().all(|o| o.chord(q, *p).is_none()));
                if !visible {
                    continue;
                }
            }
            self.sensed.push(i);
        }
    }

    /// `None` when stopping from speed `u` (reference time `tau`, tracking offset `offset`)
    /// keeps `margin_m` from every sensed blocker it does not move away from, and clear of every
    /// obstacle and wall; otherwise the first threat found.
    fn threat(
        &mut self,
        u: f64,
        tau: f64,
        offset: Vec2,
        reference: &Reference,
        blockers: &Blockers,
    ) -> Option<Threat> {
        let SafetySettings {
            reaction_s: tr,
            margin_m,
            decel_mps2: a,
        } = self.settings;
        let stop_m = u * tr + u * u / (2.0 * a);
        self.sample_path(tau, stop_m, reference);
        if let Some(t) = self.static_threat() {
            return Some(t);
        }
        let r = self.radius_m;
        let q_now = self.path_point(0.0) + offset;
        let t_stop = tr + u / a;
        let poses = blockers.poses();
        let cyl = blockers.cylinders();
        for &i in &self.sensed {
            let b = &cyl[i];
            let (c, vb) = (poses[i].center, poses[i].velocity);
            let reach = b.semi_axes[0].max(b.semi_axes[1]) + r;
            // Far: by the bounding disc, the manoeuvre cannot come within the margin.
            let top = vb.norm().max(blockers.top_speed_mps(i));
            if (q_now - c).norm() - reach > stop_m + top * t_stop + margin_m {
                continue;
            }
            // The exact clearance of the robot's disc to the blocker, less how far the blocker
            // can walk in any direction at its top speed: it may turn, and start or speed up.
            let sb = vb.norm().max(blockers.top_speed_mps(i));
            let gap = |tb: f64| {
                let x = if tb <= tr {
                    u * tb
                } else {
                    let tb2 = (tb - tr).min(u / a);
                    u * tr + u * tb2 - 0.5 * a * tb2 * tb2
                };
                let p = self.path_point(x) + offset;
                let walked = sb * tb;
                // Certainly beyond the margin by the quadratic form, else exactly.
                if b.clears_disc(p, r + margin_m + walked) {
                    f64::INFINITY
                } else {
                    b.signed_distance(p) - r - walked
                }
            };
            let now = gap(0.0);
            for j in 1..=BRAKE_SAMPLES {
                let g = gap(t_stop * j as f64 / BRAKE_SAMPLES as f64);
                if g < margin_m && g <= now + 1e-9 {
                    return Some(Threat::Blocker {
                        index: i,
                        gap_m: now,
                    });
                }
            }
        }
        None
    }

    /// The statics on the sampled path ahead (the tracker converges to it; the obstacles and
    /// walls are known exactly): a point where the disc comes within [`WALL_CLEARANCE_M`] of a
    /// wall, or overlaps an obstacle, *deeper than the path's first point is into that same
    /// wall's band or that same obstacle*. A reference that starts inside a band (a re-solve
    /// starts where the disturbed robot is, and it may have overshot toward the wall) may leave
    /// it or run along it, but not go deeper into it, nor into any other: with the first point
    /// clear this is the plain test, and without the exception the layer held such a robot for
    /// good (a deadlock in 15 of 100 replanned factory episodes, stopped under the AP, 21.9 m
    /// from the goal). The points are the path's samples every [`PATH_SAMPLE_S`].
    fn static_threat(&self) -> Option<Threat> {
        let r = self.radius_m;
        let rw = r + WALL_CLEARANCE_M;
        let [w, d] = self.room_m;
        // Into each wall's band (left, bottom, right, top): > 0 inside it.
        let wall_depths = |p: Vec2| [rw - p.x, rw - p.y, p.x - (w - rw), p.y - (d - rw)];
        // The disc's overlap with obstacle `o`: > 0 when it overlaps.
        let overlap = |o: &EllipticCylinder, p: Vec2| {
            if o.clears_disc(p, r) {
                f64::NEG_INFINITY
            } else {
                r - o.signed_distance(p)
            }
        };
        let first = self.path.first()?.1;
        // Depths at the first point, 0 when clear: deeper than that is a threat.
        let wall0 = wall_depths(first).map(|x| x.max(0.0));
        let deeper = |x: f64, x0: f64| x > 0.0 && (x0 == 0.0 || x > x0 + STATIC_DEPTH_TOL_M);
        // The first point is not deeper than itself.
        for &(_, p) in self.path.iter().skip(1) {
            if wall_depths(p)
                .iter()
                .zip(&wall0)
                .any(|(&x, &x0)| deeper(x, x0))
            {
                return Some(Threat::Wall);
            }
            // The first point's overlap only where this point overlaps (rarely: an exact
            // distance each).
            if self.obstacles.iter().any(|o| {
                let x = overlap(o, p);
                x > 0.0 && deeper(x, overlap(o, first).max(0.0))
            }) {
                return Some(Threat::Obstacle);
            }
        }
        None
    }

    /// The reference's path from τ on, sampled every [`PATH_SAMPLE_S`] until `length_m` of arc
    /// (or the end of the plan): (arc length, point) pairs from (0, q_ref(τ)).
    fn sample_path(&mut self, tau: f64, length_m: f64, reference: &Reference) {
        self.path.clear();
        let end = reference.duration_s();
        let (mut prev, _) = reference.at(tau);
        self.path.push((0.0, prev));
        let mut arc = 0.0;
        let mut t = tau;
        while arc < length_m && t < end {
            t = (t + PATH_SAMPLE_S).min(end);
            let (p, _) = reference.at(t);
            arc += (p - prev).norm();
            self.path.push((arc, p));
            prev = p;
        }
    }

    /// The point `x` metres along the sampled path (its end beyond it).
    fn path_point(&self, x: f64) -> Vec2 {
        for w in self.path.windows(2) {
            let ((s0, p0), (s1, p1)) = (w[0], w[1]);
            if x <= s1 {
                let f = if s1 > s0 { (x - s0) / (s1 - s0) } else { 0.0 };
                return p0 + (p1 - p0) * f.clamp(0.0, 1.0);
            }
        }
        self.path.last().map_or(Vec2::zeros(), |&(_, p)| p)
    }
}

/// a − b wrapped to (−π, π].
fn angle_diff(a: f64, b: f64) -> f64 {
    let mut d = (a - b) % std::f64::consts::TAU;
    if d > std::f64::consts::PI {
        d -= std::f64::consts::TAU;
    } else if d <= -std::f64::consts::PI {
        d += std::f64::consts::TAU;
    }
    d
}

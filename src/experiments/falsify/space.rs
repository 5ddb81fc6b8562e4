//! The scenario space of a world: the dimensions of θ ∈ [0, 1]^d and the variant world a θ
//! stands for (DESIGN §11).
//!
//! The dimensions, in this order:
//! - the episode seed: ⌊u·2³²⌋ (fading, the walks' draws, the localisation noise);
//! - each `[disturbance]` range that is not pinned: the value lo + u·(hi − lo), written as the
//!   pinned range [x, x];
//! - each `path` blocker: its wait `start_s` = u·T (T: its loop period, the length of its path,
//!   closed when it loops, over its speed) and its speed × (0.7 + 0.6·u) (±30%, at most
//!   [`MAX_BLOCKER_SPEED_MPS`]);
//! - each `walk` blocker: its stream `seed` = ⌊u·2¹⁶⌋;
//! - with an added person: where along the planned path it crosses (u: the fraction of the
//!   plan's duration) and when (the plan reaches that point at t_p; the person is there at
//!   t_p + (u − 0.5)·[`CROSS_WINDOW_S`]), walking at [`CROSS_SPEED_MPS`] across the path from
//!   4 m on one side to as far on the other (2 m or 1 m where the longer crossing would cross
//!   an obstacle or start in one: [`CROSS_HALF_LENGTHS_M`]).
use serde::{Deserialize, Serialize};

use crate::geometry::Vec2;
use crate::world::file::{BlockerFile, BlockerPathFile, DisturbanceFile, WorldFile};
use crate::world::validate::MAX_BLOCKER_SPEED_MPS;

/// Speed of the added person (m/s).
pub const CROSS_SPEED_MPS: f64 = 1.3;
/// How far from the path the added person starts and ends (m): the first of these whose
/// crossing the validator accepts (the longer ones may cross an obstacle beside the path).
pub const CROSS_HALF_LENGTHS_M: [f64; 3] = [4.0, 2.0, 1.0];
/// Width of the window of crossing times around the robot's planned passage (s).
pub const CROSS_WINDOW_S: f64 = 6.0;
/// Speed factors of the path blockers: 1 ± this.
pub const SPEED_SPAN: f64 = 0.3;

/// The six ranges of `[disturbance]`, by name, with their nominal values.
pub const DISTURBANCE_PARAMS: [&str; 6] = [
    "payload_kg",
    "rolling_friction_scale",
    "torque_constant_scale",
    "resistance_scale",
    "battery_resistance_ohm",
    "wheel_slip",
];

/// The range of parameter `i` of [`DISTURBANCE_PARAMS`].
pub fn param(d: &DisturbanceFile, i: usize) -> [f64; 2] {
    [
        d.payload_kg,
        d.rolling_friction_scale,
        d.torque_constant_scale,
        d.resistance_scale,
        d.battery_resistance_ohm,
        d.wheel_slip,
    ][i]
}

/// The range of parameter `i` of [`DISTURBANCE_PARAMS`], mutably.
pub fn param_mut(d: &mut DisturbanceFile, i: usize) -> &mut [f64; 2] {
    match i {
        0 => &mut d.payload_kg,
        1 => &mut d.rolling_friction_scale,
        2 => &mut d.torque_constant_scale,
        3 => &mut d.resistance_scale,
        4 => &mut d.battery_resistance_ohm,
        _ => &mut d.wheel_slip,
    }
}

/// The nominal (undisturbed) value of parameter `i`.
pub fn nominal(i: usize) -> f64 {
    param(&DisturbanceFile::default(), i)[0]
}

/// One dimension of θ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Dim {
    /// The episode seed.
    Seed,
    /// A disturbance parameter (index into [`DISTURBANCE_PARAMS`]).
    Disturbance(usize),
    /// A path blocker's wait before it sets off, over its loop period.
    Phase(usize),
    /// A path blocker's speed factor.
    Speed(usize),
    /// A walk blocker's stream.
    WalkSeed(usize),
    /// Where the added person crosses the plan (fraction of its duration).
    CrossAt,
    /// When, around the robot's planned passage.
    CrossTime,
}

impl Dim {
    /// A name for people: `seed`, `disturbance.payload_kg`, `blocker[3].start_s`, …
    pub fn name(&self) -> String {
        match self {
            Dim::Seed => "seed".into(),
            Dim::Disturbance(i) => format!("disturbance.{}", DISTURBANCE_PARAMS[*i]),
            Dim::Phase(b) => format!("blocker[{b}].path.start_s"),
            Dim::Speed(b) => format!("blocker[{b}].path.speed_mps"),
            Dim::WalkSeed(b) => format!("blocker[{b}].walk.seed"),
            Dim::CrossAt => "added_person.where".into(),
            Dim::CrossTime => "added_person.when".into(),
        }
    }
}

/// A concrete scenario: a world file with every drawn value pinned, and the episode seed.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The variant world file (`sim.seed` is the episode seed).
    pub file: WorldFile,
    /// Index of the added person in `file.blockers`, if it is there.
    pub added_person: Option<usize>,
}

impl Scenario {
    /// The episode seed.
    pub fn seed(&self) -> u64 {
        self.file.sim.seed
    }
}

/// The scenario space of a world and its plan.
#[derive(Debug, Clone)]
pub struct Space {
    base: WorldFile,
    dims: Vec<Dim>,
    /// The planned waypoints q_0..q_K and the slot length, for the added person.
    plan: Vec<Vec2>,
    slot_s: f64,
}

/// Length of a polyline, closed if `closed`.
fn path_length(p: &[[f64; 2]], closed: bool) -> f64 {
    let d = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    let open: f64 = p.windows(2).map(|w| d(w[0], w[1])).sum();
    match (closed, p.first(), p.last()) {
        (true, Some(a), Some(b)) => open + d(*b, *a),
        _ => open,
    }
}

impl Space {
    /// The space of `base` around the plan `waypoints` (slots of `slot_s`); `added_person`
    /// adds the two dimensions of a person crossing the plan.
    pub fn new(base: &WorldFile, waypoints: &[Vec2], slot_s: f64, added_person: bool) -> Space {
        let mut dims = vec![Dim::Seed];
        if let Some(d) = &base.disturbance {
            for i in 0..DISTURBANCE_PARAMS.len() {
                let [lo, hi] = param(d, i);
                if lo != hi {
                    dims.push(Dim::Disturbance(i));
                }
            }
        }
        for (b, blocker) in base.blockers.iter().enumerate() {
            if blocker.path.is_some() {
                dims.push(Dim::Phase(b));
                dims.push(Dim::Speed(b));
            } else if blocker.walk.is_some() {
                dims.push(Dim::WalkSeed(b));
            }
        }
        if added_person && waypoints.len() >= 2 {
            dims.push(Dim::CrossAt);
            dims.push(Dim::CrossTime);
        }
        Space {
            base: base.clone(),
            dims,
            plan: waypoints.to_vec(),
            slot_s,
        }
    }

    /// The dimensions of θ.
    pub fn dims(&self) -> &[Dim] {
        &self.dims
    }

    /// The scenario θ stands for (θ has one value in [0, 1] per dimension). `valid` checks a
    /// variant file: an added person the validator refuses (it would start inside an
    /// obstacle) walks the other way, and is left out if that is refused too.
    pub fn apply(&self, theta: &[f64], valid: &dyn Fn(&WorldFile) -> bool) -> Scenario {
        let mut f = self.base.clone();
        let mut cross = [None, None];
        for (dim, &u) in self.dims.iter().zip(theta) {
            let u = u.clamp(0.0, 1.0);
            match *dim {
                Dim::Seed => f.sim.seed = (u * 4_294_967_295.0).floor() as u64,
                Dim::Disturbance(i) => {
                    if let Some(d) = f.disturbance.as_mut() {
                        let r = param_mut(d, i);
                        let x = r[0] + u * (r[1] - r[0]);
                        *r = [x, x];
                    }
                }
                Dim::Phase(b) => {
                    if let Some(p) = f.blockers[b].path.as_mut() {
                        let period = path_length(&p.waypoints_m, p.looped) / p.speed_mps;
                        p.start_s = u * period;
                    }
                }
                Dim::Speed(b) => {
                    if let Some(p) = f.blockers[b].path.as_mut() {
                        let factor = 1.0 - SPEED_SPAN + 2.0 * SPEED_SPAN * u;
                        p.speed_mps = (p.speed_mps * factor).min(MAX_BLOCKER_SPEED_MPS);
                    }
                }
                Dim::WalkSeed(b) => {
                    if let Some(w) = f.blockers[b].walk.as_mut() {
                        w.seed = (u * 65_535.0).floor() as u64;
                    }
                }
                Dim::CrossAt => cross[0] = Some(u),
                Dim::CrossTime => cross[1] = Some(u),
            }
        }
        let added_person = match cross {
            [Some(at), Some(when)] => CROSS_HALF_LENGTHS_M
                .iter()
                .flat_map(|&l| [(l, false), (l, true)])
                .find_map(|(half, flip)| {
                    let mut g = f.clone();
                    g.blockers
                        .push(self.crossing_person(&g, at, when, half, flip));
                    valid(&g).then_some(g)
                }),
            _ => None,
        };
        let added_person = added_person.map(|g| {
            f = g;
            f.blockers.len() - 1
        });
        Scenario {
            file: f,
            added_person,
        }
    }

    /// A person crossing the plan at the fraction `at` of its duration, `when` placing the
    /// crossing in the window around the robot's passage, from `half` metres on one side to
    /// as far on the other; `flip` walks the other way.
    pub fn crossing_person(
        &self,
        f: &WorldFile,
        at: f64,
        when: f64,
        half: f64,
        flip: bool,
    ) -> BlockerFile {
        let k = self.plan.len() - 1;
        let s = at * k as f64;
        let i = (s.floor() as usize).min(k - 1);
        let (a, b) = (self.plan[i], self.plan[i + 1]);
        let p = a + (b - a) * (s - i as f64);
        // The direction of the plan there (the first moving segment from i on).
        let dir = self.plan[i..]
            .windows(2)
            .map(|w| w[1] - w[0])
            .find(|d| d.norm() > 1e-6)
            .map_or(Vec2::new(1.0, 0.0), |d| d / d.norm());
        let n = if flip {
            Vec2::new(dir.y, -dir.x)
        } else {
            Vec2::new(-dir.y, dir.x)
        };
        let [w, h] = f.room.size_m;
        let margin = 0.4;
        let clamp = |q: Vec2| [q.x.clamp(margin, w - margin), q.y.clamp(margin, h - margin)];
        let (from, to) = (clamp(p - n * half), clamp(p + n * half));
        let reach = path_length(&[from, [p.x, p.y]], false) / CROSS_SPEED_MPS;
        let t_pass = s * self.slot_s;
        let t_cross = t_pass + (when - 0.5) * CROSS_WINDOW_S;
        BlockerFile {
            kind: "person".into(),
            semi_axes_m: [0.25, 0.15],
            height_m: 1.75,
            path: Some(BlockerPathFile {
                waypoints_m: vec![from, to],
                speed_mps: CROSS_SPEED_MPS,
                looped: false,
                start_s: (t_cross - reach).max(0.0),
            }),
            walk: None,
        }
    }
}

//! What planning returns: the [`Plan`], how it ended ([`PlanStatus`]), its iterates and what
//! became of each initial path.

use serde::ser::{SerializeStruct, Serializer};
use serde::{Deserialize, Serialize};

use super::{promise, PathAverage, PathRate, Problem, Promise, RateModel, Sampling};
use crate::geometry::Vec2;

/// Which initial path Algorithm 1 started from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Initial {
    /// Minimum energy.
    #[serde(rename = "ME")]
    Me,
    /// Maximum rate.
    #[serde(rename = "MR")]
    Mr,
    /// The Lagrangian DP: least Σ energy − λ·Σ rate, λ the smallest that meets r_min.
    #[serde(rename = "Lagrangian")]
    Lagrangian,
}

impl Initial {
    /// `ME`, `MR` or `Lagrangian`.
    pub fn name(self) -> &'static str {
        match self {
            Initial::Me => "ME",
            Initial::Mr => "MR",
            Initial::Lagrangian => "Lagrangian",
        }
    }
}

/// What became of one initial path.
#[derive(Debug, Clone, Serialize)]
pub struct StartReport {
    /// The initial path.
    pub initial: Initial,
    /// Energy of the initial path (J).
    pub initial_energy_j: f64,
    /// Its promised average rate (bit/s).
    pub initial_avg_rate_bps: f64,
    /// Whether it meets r_min by the promise (only feasible starts are optimised).
    pub feasible: bool,
    /// Energy after SCO (J; the initial energy when not optimised).
    pub energy_j: f64,
    /// SCO iterations run.
    pub iterations: usize,
    /// How SCO ended (`None` when not optimised).
    pub status: Option<PlanStatus>,
}

/// How planning ended.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    /// The relative energy change fell to the tolerance.
    Converged,
    /// The iteration limit was reached.
    MaxIterations,
    /// Proven: no path meets r_min. The rate certificate ([`super::certificate`]), an upper
    /// bound on the promised average of every path from the start to the goal in K slots at
    /// v_max inside the room (obstacles ignored), is below r_min ([`Plan::rate_bound_bps`]).
    Infeasible,
    /// No path meeting r_min was found, and none is proven impossible: no initial path met
    /// r_min, phase one ([`super::phase_one`]; not run by the paper's rule) did not reach it,
    /// and the certificate is at least r_min. The plan is the best-scoring path found.
    NoFeasibleStart,
    /// A P4 solve did not succeed; the last feasible iterate is kept.
    SolverFailed,
    /// With the chance constraint: P4's solution broke the exact chance value at every trust
    /// region tried (its linearisation overshot); the last feasible iterate is kept.
    Stalled,
    /// The plan's [`crate::cancel::Watch`] was raised: it stopped at its next check; the path
    /// is the last feasible iterate, if any. Not a result to drive on.
    Cancelled,
}

impl PlanStatus {
    /// False for [`PlanStatus::Infeasible`], [`PlanStatus::NoFeasibleStart`] and
    /// [`PlanStatus::Cancelled`]: the plan's path meets r_min by the promise for every other
    /// status.
    pub fn feasible(&self) -> bool {
        !matches!(
            self,
            PlanStatus::Infeasible | PlanStatus::NoFeasibleStart | PlanStatus::Cancelled
        )
    }

    /// The serialised name: `converged`, `infeasible`, `no_feasible_start`, …
    pub fn name(&self) -> &'static str {
        match self {
            PlanStatus::Converged => "converged",
            PlanStatus::MaxIterations => "max_iterations",
            PlanStatus::Infeasible => "infeasible",
            PlanStatus::NoFeasibleStart => "no_feasible_start",
            PlanStatus::SolverFailed => "solver_failed",
            PlanStatus::Stalled => "stalled",
            PlanStatus::Cancelled => "cancelled",
        }
    }

    /// True when multi-start polishes a winning run that ended so: converged, or stalled on
    /// the chance constraint's linearisation (the polish may still move from there).
    pub fn polishable(&self) -> bool {
        matches!(self, PlanStatus::Converged | PlanStatus::Stalled)
    }
}

/// One iterate of Algorithm 1 (iterate 0 is the initial path).
#[derive(Debug, Clone, Serialize)]
pub struct Iterate {
    /// Energy of the iterate, eq. en_mot (J).
    pub energy_j: f64,
    /// The promised average rate r̄* of the iterate ([`PathAverage::promised`]; for the
    /// paper's promise eq. avg_rate2 of the fitted model; bit/s).
    pub avg_rate_bps: f64,
    /// Wall-clock time of the P4 solve (ms; 0 for the initial path).
    pub solve_ms: f64,
    /// Average rate of the iterate on the exact mean map, with the promise's samples and
    /// average (bit/s): equal to `avg_rate_bps` for the LOS-aware promise.
    pub avg_rate_bps_map: f64,
    /// Waypoints q_0..q_K.
    #[serde(skip)]
    pub waypoints: Vec<Vec2>,
}

/// The planner's result. Infeasibility and solver trouble are data here, not errors; the
/// verdict is [`Plan::status`] ([`Plan::feasible`] reads it). Serialised with `feasible`
/// first, then the fields in order (the paths skipped).
#[derive(Debug, Clone)]
pub struct Plan {
    /// The initial path used.
    pub initial: Option<Initial>,
    /// How it ended.
    pub status: PlanStatus,
    /// Why it ended that way, for a person.
    pub message: String,
    /// The iterates, the initial path first.
    pub iterations: Vec<Iterate>,
    /// Final waypoints q_0..q_K (the last feasible iterate; the best initial path when
    /// infeasible).
    pub waypoints: Vec<Vec2>,
    /// ME initial path, if one exists.
    pub me_path: Option<Vec<Vec2>>,
    /// MR initial path, if one exists.
    pub mr_path: Option<Vec<Vec2>>,
    /// Energy of the final waypoints (J).
    pub energy_j: f64,
    /// The promised average rate r̄* of the final waypoints ([`PathAverage::promised`]; bit/s).
    pub avg_rate_bps_model: f64,
    /// Average rate of the final waypoints on the exact mean map, with the promise's samples
    /// and average (bit/s; for the paper's promise, eq. avg_rate at the waypoints).
    pub avg_rate_bps_map: f64,
    /// The trapezoid average of the exact-map rate at the waypoints (bit/s).
    pub avg_rate_bps_map_waypoints: f64,
    /// The time average of the exact-map rate along the straight segments, (1/(KΔt))·∫ r dt
    /// ([`promise::INTEGRAL_SUBSAMPLES`] sub-intervals per segment; bit/s).
    pub avg_rate_bps_map_integral: f64,
    /// The promise planned on ([`Promise::describe`]).
    pub promise: String,
    /// Every initial path tried, in the order ME, Lagrangian, MR.
    pub starts: Vec<StartReport>,
    /// When no start met r_min: the rate certificate, an upper bound on the promised average
    /// of every path (bit/s; [`super::certificate`]); below r_min exactly when the status is
    /// [`PlanStatus::Infeasible`].
    pub rate_bound_bps: Option<f64>,
    /// Time to build the graph and find the initial paths, and the certificate when one was
    /// computed (ms).
    pub graph_ms: f64,
    /// Time of the SCO runs, phase one included (ms, wall clock; parallel starts overlap).
    pub sco_ms: f64,
}

impl Plan {
    /// True when a path meeting r_min by the promise was found: every status but
    /// [`PlanStatus::Infeasible`] and [`PlanStatus::NoFeasibleStart`].
    pub fn feasible(&self) -> bool {
        self.status.feasible()
    }

    /// The verdict for a person, saying only what is proven: `feasible`, `INFEASIBLE
    /// (certified: …)` or `NO PATH MEETING r_min FOUND (not proven infeasible)`.
    pub fn verdict(&self) -> &'static str {
        match self.status {
            PlanStatus::Infeasible => {
                "INFEASIBLE (certified: the rate bound of every path is below r_min)"
            }
            PlanStatus::NoFeasibleStart => "NO PATH MEETING r_min FOUND (not proven infeasible)",
            _ => "feasible",
        }
    }

    /// A plan on `promise` before a path is set: status [`PlanStatus::NoFeasibleStart`] (nothing
    /// proven yet), no
    /// message, no waypoints, no starts, zero figures and times. The planner starts every
    /// plan from it and fills in what it found.
    pub(super) fn without_path(promise: &Promise) -> Plan {
        Plan {
            initial: None,
            status: PlanStatus::NoFeasibleStart,
            message: String::new(),
            iterations: Vec::new(),
            waypoints: Vec::new(),
            me_path: None,
            mr_path: None,
            energy_j: 0.0,
            avg_rate_bps_model: 0.0,
            avg_rate_bps_map: 0.0,
            avg_rate_bps_map_waypoints: 0.0,
            avg_rate_bps_map_integral: 0.0,
            promise: promise.describe(),
            starts: Vec::new(),
            rate_bound_bps: None,
            graph_ms: 0.0,
            sco_ms: 0.0,
        }
    }

    /// Sets the plan's final waypoints and figures from iterate `it`.
    pub(super) fn set_final(&mut self, problem: &Problem, promise: &Promise, it: &Iterate) {
        self.waypoints = it.waypoints.clone();
        self.energy_j = it.energy_j;
        self.avg_rate_bps_model = it.avg_rate_bps;
        let map = PathRate::MeanMap(&problem.env);
        self.avg_rate_bps_map = match promise.model {
            // The paper's figure, bit for bit: eq. avg_rate of the exact map at the waypoints.
            RateModel::Fitted(_) => PathAverage::new(map, Sampling::Waypoints).bps(&it.waypoints),
            RateModel::Classes(_) => it.avg_rate_bps_map,
        };
        let time_integral = |subsamples| {
            PathAverage::new(
                map,
                Sampling::TimeIntegral {
                    along: promise,
                    subsamples,
                },
            )
            .bps(&it.waypoints)
        };
        self.avg_rate_bps_map_waypoints = time_integral(1);
        self.avg_rate_bps_map_integral = time_integral(promise::INTEGRAL_SUBSAMPLES);
    }
}

impl Iterate {
    /// The iterate at `waypoints` on `promise`: its energy, promised and exact-map rates.
    pub(super) fn new(
        problem: &Problem,
        promise: &Promise,
        waypoints: Vec<Vec2>,
        solve_ms: f64,
    ) -> Iterate {
        Iterate {
            energy_j: problem.path_energy_j(&waypoints),
            avg_rate_bps: PathAverage::promised(problem, promise).bps(&waypoints),
            avg_rate_bps_map: PathAverage::new(
                PathRate::MeanMap(&problem.env),
                Sampling::LikePromise(promise),
            )
            .bps(&waypoints),
            solve_ms,
            waypoints,
        }
    }
}

impl Serialize for Plan {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut st = serializer.serialize_struct("Plan", 15)?;
        st.serialize_field("feasible", &self.feasible())?;
        st.serialize_field("initial", &self.initial)?;
        st.serialize_field("status", &self.status)?;
        st.serialize_field("message", &self.message)?;
        st.serialize_field("iterations", &self.iterations)?;
        st.serialize_field("energy_j", &self.energy_j)?;
        st.serialize_field("avg_rate_bps_model", &self.avg_rate_bps_model)?;
        st.serialize_field("avg_rate_bps_map", &self.avg_rate_bps_map)?;
        st.serialize_field(
            "avg_rate_bps_map_waypoints",
            &self.avg_rate_bps_map_waypoints,
        )?;
        st.serialize_field("avg_rate_bps_map_integral", &self.avg_rate_bps_map_integral)?;
        st.serialize_field("promise", &self.promise)?;
        st.serialize_field("starts", &self.starts)?;
        st.serialize_field("rate_bound_bps", &self.rate_bound_bps)?;
        st.serialize_field("graph_ms", &self.graph_ms)?;
        st.serialize_field("sco_ms", &self.sco_ms)?;
        st.end()
    }
}

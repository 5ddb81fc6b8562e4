//! Shrinking a failure to a minimal scenario (delta debugging, as proptest shrinks): each step
//! proposes a simpler scenario and keeps it only if it still fails (ρ < 0). In order:
//! 1. remove the blockers one at a time (the added person among them), first to last;
//! 2. [`DISTURBANCE_ROUNDS`] rounds that pull each disturbance value halfway to its nominal
//!    value (exactly to it once within 1% of the range's scale);
//! 3. drop the localisation noise and the initial pose error.
//!
//! The episode seed is kept. A disturbance left entirely nominal is removed from the file (the
//! same robot: a nominal `[disturbance]` simulates the model bit for bit).
use super::eval::Outcome;
use super::space::{nominal, param, param_mut, Scenario, DISTURBANCE_PARAMS};
use crate::cancel::CancelToken;
use crate::experiments::ExperimentError;
use crate::pipeline::PipelineError;
use crate::world::file::DisturbanceFile;

/// Rounds of halving the disturbance values.
pub const DISTURBANCE_ROUNDS: usize = 3;

/// What shrinking did.
#[derive(Debug, Clone)]
pub struct ShrinkReport {
    /// The minimal scenario.
    pub scenario: Scenario,
    /// Its outcome (ρ < 0).
    pub outcome: Outcome,
    /// Evaluations run (the reproduction of the failure included).
    pub tried: usize,
    /// Simplifications kept, for people (`removed blocker 3 (person)`, …).
    pub steps: Vec<String>,
    /// Blockers before and after.
    pub blockers: (usize, usize),
}

/// Shrinks the failing scenario `sc`; `evaluate` runs one scenario.
pub fn shrink(
    sc: Scenario,
    evaluate: &dyn Fn(&Scenario) -> Result<Outcome, ExperimentError>,
    cancel: &CancelToken,
) -> Result<ShrinkReport, ExperimentError> {
    let before = sc.file.blockers.len();
    let outcome = evaluate(&sc)?;
    if outcome.rho >= 0.0 {
        return Err(ExperimentError::Input {
            path: "falsify".into(),
            problem: format!(
                "the failure did not reproduce when run again (ρ = {}): the episode is not \
                 deterministic",
                outcome.rho
            ),
        });
    }
    let mut s = Shrinker {
        best: sc,
        outcome,
        tried: 1,
        steps: Vec::new(),
        evaluate,
        cancel,
    };
    s.blockers()?;
    s.disturbance()?;
    s.localisation()?;
    let mut best = s.best;
    if let Some(d) = &best.file.disturbance {
        let nominal = DisturbanceFile::default();
        let same = (0..DISTURBANCE_PARAMS.len()).all(|i| param(d, i) == param(&nominal, i))
            && d.initial_position_sigma_m == 0.0
            && d.localisation.is_none();
        if same {
            best.file.disturbance = None;
        }
    }
    let after = best.file.blockers.len();
    Ok(ShrinkReport {
        scenario: best,
        outcome: s.outcome,
        tried: s.tried,
        steps: s.steps,
        blockers: (before, after),
    })
}

struct Shrinker<'a> {
    best: Scenario,
    outcome: Outcome,
    tried: usize,
    steps: Vec<String>,
    evaluate: &'a dyn Fn(&Scenario) -> Result<Outcome, ExperimentError>,
    cancel: &'a CancelToken,
}

impl Shrinker<'_> {
    /// Keeps `candidate` if it still fails; true if kept.
    fn attempt(&mut self, candidate: Scenario, step: String) -> Result<bool, ExperimentError> {
        if self.cancel.is_cancelled() {
            return Err(ExperimentError::Pipeline(PipelineError::Interrupted {
                stage: "shrinking".into(),
            }));
        }
        self.tried += 1;
        let o = (self.evaluate)(&candidate)?;
        if o.rho < 0.0 {
            self.best = candidate;
            self.outcome = o;
            self.steps.push(step);
            Ok(true)
        } else {
            Ok(false)
        }
    }

    fn blockers(&mut self) -> Result<(), ExperimentError> {
        let (mut i, mut original) = (0, 0);
        while i < self.best.file.blockers.len() {
            let mut c = self.best.clone();
            let b = c.file.blockers.remove(i);
            c.added_person = match c.added_person {
                Some(p) if p == i => None,
                Some(p) if p > i => Some(p - 1),
                p => p,
            };
            let label = if self.best.added_person == Some(i) {
                "the added person".to_string()
            } else {
                format!("blocker {} ({})", original + 1, b.kind)
            };
            if !self.attempt(c, format!("removed {label}"))? {
                i += 1;
            }
            original += 1;
        }
        Ok(())
    }

    fn disturbance(&mut self) -> Result<(), ExperimentError> {
        for _ in 0..DISTURBANCE_ROUNDS {
            for (p, name) in DISTURBANCE_PARAMS.iter().enumerate() {
                let Some(d) = &self.best.file.disturbance else {
                    return Ok(());
                };
                let x = param(d, p)[0];
                let n = nominal(p);
                if x == n {
                    continue;
                }
                let half = x + (n - x) / 2.0;
                let y = if (half - n).abs() <= 0.01 * n.abs().max(0.1) {
                    n
                } else {
                    half
                };
                let mut c = self.best.clone();
                if let Some(d) = c.file.disturbance.as_mut() {
                    *param_mut(d, p) = [y, y];
                }
                self.attempt(c, format!("disturbance.{name} {x:.4} → {y:.4}"))?;
            }
        }
        Ok(())
    }

    fn localisation(&mut self) -> Result<(), ExperimentError> {
        let Some(d) = &self.best.file.disturbance else {
            return Ok(());
        };
        if d.localisation.is_none() && d.initial_position_sigma_m == 0.0 {
            return Ok(());
        }
        let mut c = self.best.clone();
        if let Some(d) = c.file.disturbance.as_mut() {
            d.localisation = None;
            d.initial_position_sigma_m = 0.0;
        }
        self.attempt(
            c,
            "dropped the localisation noise and initial pose error".into(),
        )?;
        Ok(())
    }
}

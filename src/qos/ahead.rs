//! The verification's fading draws made ahead of the plan they judge.
//!
//! [`verify_chance`](super::verify_chance) draws, from one generator in trial order, one
//! fading draw per trial and fading block of the path. None of it depends on the path: the
//! blocks a path of K slots spans follow from K, the slot length, the sub-samples and the
//! fading blocks' origin alone ([`verification_blocks`]). So the draws can be made while the
//! plan is still being solved, on the core the planner leaves idle while clarabel factorises
//! (`rayon::join`), and the verification then only evaluates them. It checks that the draws
//! were made for its seed, M, N and block count, and draws afresh when they were not: the
//! verdict is the same bit for bit either way.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::plan::Problem;
use crate::radio::FadingStats;

/// Most fading draws made ahead (24 bytes each, 24 MiB, beside one vector per trial); a longer
/// verification draws the rest itself, continuing the same stream.
pub const MAX_DRAWS_AHEAD: usize = 1 << 20;

/// What a set of draws was made for: they serve a verification with the same.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct DrawKey {
    pub seed: u64,
    pub m: usize,
    pub n: usize,
    pub n_blocks: usize,
}

/// The first trials' draws of a verification, and the generator where they end.
#[derive(Debug, Clone)]
pub struct DrawsAhead {
    pub(super) key: DrawKey,
    /// Per trial, one draw per fading block, in the generator's order.
    pub(super) trials: Vec<Vec<FadingStats>>,
    /// The generator after them: the next trial's first draw is its next.
    pub(super) rng: ChaCha8Rng,
}

impl DrawsAhead {
    /// The draws of the first trials of `trials` (as many as [`MAX_DRAWS_AHEAD`] allows) of a
    /// verification of `problem` seeded with `seed`.
    pub fn draw(problem: &Problem, trials: usize, seed: u64) -> DrawsAhead {
        let key = DrawKey {
            seed,
            m: problem.env.m,
            n: problem.env.n,
            n_blocks: verification_blocks(problem),
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let ahead = trials.min(MAX_DRAWS_AHEAD / key.n_blocks.max(1));
        let trials = draw_trials(&mut rng, ahead, key);
        DrawsAhead { key, trials, rng }
    }
}

/// `count` trials of `key.n_blocks` draws each from `rng`, in trial order.
pub(super) fn draw_trials(
    rng: &mut ChaCha8Rng,
    count: usize,
    key: DrawKey,
) -> Vec<Vec<FadingStats>> {
    (0..count)
        .map(|_| {
            (0..key.n_blocks)
                .map(|_| FadingStats::draw(rng, key.m, key.n))
                .collect()
        })
        .collect()
}

/// The fading blocks a verification of a path of `problem`'s K slots spans: from the block of
/// its first sub-interval to that of its last, at
/// [`verify_subsamples`](super::verify_subsamples) sub-intervals per slot. Sub-interval j of
/// slot k starts at fraction j/s of it, whatever the path.
pub fn verification_blocks(problem: &Problem) -> usize {
    let k = problem.mission.timeslots;
    if k == 0 {
        return 0;
    }
    let s = super::verify_subsamples(problem.mission.slot_s);
    let blocks = problem.fading_blocks();
    let first = blocks.at(0, 0.0);
    let last = blocks.at(k - 1, (s - 1) as f64 / s as f64);
    last.saturating_sub(first) + 1
}

#[cfg(test)]
mod tests {
    use super::DrawsAhead;
    use crate::plan::{plan, PlanOptions, Problem, Promise};
    use crate::qos::{verify_chance, verify_chance_ahead};
    use crate::radio::FadingStats;

    /// The draws made ahead are the ones the verification judges: draws ahead with their key
    /// intact but every fading zeroed (no signal, so no trial can meet r_min) take the count to
    /// 0, while the same draws keyed for another M are not used (the plain count). Without
    /// this, a key that never matched would pass every bit-for-bit test, drawing afresh.
    #[test]
    fn the_draws_made_ahead_are_the_ones_judged() {
        let w = crate::world::World::from_file("worlds/paper.toml").expect("paper world");
        let problem = Problem::from_world(&w);
        let promise = Promise::los_aware_for(&problem);
        let p = plan(&problem, promise, &PlanOptions::default());
        let (trials, seed) = (200, 0x5eed);
        let plain = verify_chance(&problem, &promise, &p.waypoints, trials, seed, 0.97);
        assert!(
            plain.successes > 0,
            "no trial met r_min: nothing to take away"
        );
        let mut zeroed = DrawsAhead::draw(&problem, trials, seed);
        assert_eq!(zeroed.trials.len(), trials, "all trials fit ahead");
        let silent = FadingStats {
            hr_l1: 0.0,
            proj_abs: 0.0,
            hd_norm2: 0.0,
        };
        for t in &mut zeroed.trials {
            t.fill(silent);
        }
        let mut other_m = zeroed.clone();
        other_m.key.m += 1;
        let judge = |a: DrawsAhead| {
            verify_chance_ahead(
                &problem,
                &promise,
                &p.waypoints,
                trials,
                seed,
                0.97,
                Some(a),
            )
        };
        assert_eq!(judge(zeroed).successes, 0);
        assert_eq!(judge(other_m), plain);
    }
}

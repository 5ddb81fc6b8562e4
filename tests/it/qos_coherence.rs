//! Chance constraints on the fading the simulation draws (issue 19 item 2): with
//! `radio.coherence_s` longer than a slot, the planner's chance rows, the time-integral check
//! and the verification use the simulation's fading blocks, so the verified bound holds in
//! simulated episodes on fresh seeds.

use std::path::Path;

use irsbot::internals::plan::promise::integration_nodes;
use irsbot::internals::plan::{plan, PlanOptions, Problem, Promise};
use irsbot::internals::qos::{plan_with_qos, verify_subsamples, QosOptions};
use irsbot::internals::sim::{run_episode, EpisodeOptions};
use irsbot::internals::stats::{clopper_pearson_lower_bound, Confidence};
use irsbot::internals::world::World;
use rayon::prelude::*;

/// The paper world with `radio.coherence_s = coherence_s` (slot 1 s, K = 30).
fn paper_with_coherence(coherence_s: f64) -> World {
    let text = std::fs::read_to_string("worlds/paper.toml").expect("paper world");
    let text = text.replace(
        "irs_ap_reference_loss_db = 68.0",
        &format!("irs_ap_reference_loss_db = 68.0\ncoherence_s = {coherence_s}"),
    );
    let w = World::from_str_named(&text, Path::new("paper-coherence.toml")).expect("valid");
    assert_eq!(w.radio.coherence_s, coherence_s);
    w
}

/// The nodes of the time integral fall in the simulation's blocks: with blocks of c seconds
/// (c a whole number of sub-intervals), every block but none holds exactly c/Δt·s of the
/// K·s sub-interval weights (a node on a block boundary split between the two), the blocks
/// are 0..⌈K·Δt/c⌉ in time order, and the path's last node is in the last block.
#[test]
fn integration_nodes_fall_in_the_coherence_blocks() {
    for c in [1.0, 1.5, 5.0] {
        let w = paper_with_coherence(c);
        let problem = Problem::from_world(&w);
        let promise = Promise::los_aware_for(&problem);
        let p = plan(&problem, promise, &PlanOptions::default());
        assert!(p.feasible(), "{}", p.message);
        let s = verify_subsamples(problem.mission.slot_s);
        let nodes = integration_nodes(
            &problem.env,
            &p.waypoints,
            s,
            promise.blend.as_ref(),
            problem.fading_blocks(),
        );
        let k = problem.mission.timeslots;
        let n_blocks = (k as f64 / c).ceil() as usize;
        let mut per_block = vec![0.0; n_blocks];
        let mut last = 0;
        for n in &nodes {
            assert!(n.block >= last, "blocks out of time order at c = {c}");
            last = n.block;
            per_block[n.block] += n.weight;
        }
        assert_eq!(last, n_blocks - 1, "c = {c}: the last node's block");
        let want = c * s as f64;
        for (b, &wb) in per_block.iter().enumerate() {
            // Sums of K·s halves and bisection fractions: 1e-9 of a sub-interval.
            assert!(
                (wb - want).abs() <= 1e-9,
                "c = {c}, block {b}: weight {wb}, want {want}"
            );
        }
    }
}

/// With coherence 5 s (6 blocks over K = 30 slots of 1 s), a `--qos-confidence 0.95` plan
/// verifies on 1000 independent draws, and N = 100 simulated episodes (rapier, tracking, the
/// simulation's own fading per block) on fresh seeds agree with its bound L: the one-sided
/// 99.9% Clopper–Pearson upper bound of the simulated success probability is ≥ L. If the
/// episodes met r_min with probability ≥ L this fails with probability ≤ 0.001; with the
/// blocks ignored (the plan at P ≈ 0.81 in simulation, issue 19) it passes with probability
/// 0.005 (≥ 91 of 100 successes needed for L = 0.97). The simulated 95% lower bound is
/// printed beside it.
#[test]
fn the_verified_bound_holds_in_simulated_episodes_with_long_coherence() {
    let w = paper_with_coherence(5.0);
    let problem = Problem::from_world(&w);
    let promise = Promise::los_aware_for(&problem);
    let q = QosOptions {
        confidence: Some(Confidence::new(0.95).unwrap()),
        ..QosOptions::default()
    };
    let qp = plan_with_qos(&problem, promise, &PlanOptions::default(), &q);
    assert!(qp.qos_held(), "{}", qp.plan.message);
    let v = qp.verification.expect("verified");
    assert_eq!(v.trials, 1000);
    // Fresh seeds: never used by the verification (its own seed), the planner's pool or
    // any other test.
    const N: u64 = 100;
    let met: usize = (0..N)
        .into_par_iter()
        .map(|i| {
            let opts = EpisodeOptions {
                seed: 0x19c0_4e00 + i,
                ..EpisodeOptions::default()
            };
            let ep = run_episode(&w, &qp.plan.waypoints, &opts, &mut ()).expect("episode");
            usize::from(ep.qos_met)
        })
        .sum();
    let n = N as usize;
    // The upper bound U with P(X ≤ met | U) = 0.001: 1 − the lower bound of the failures.
    let upper = 1.0 - clopper_pearson_lower_bound(n - met, n, 0.999);
    let lower = clopper_pearson_lower_bound(met, n, 0.95);
    eprintln!(
        "coherence 5 s: verified {}/{} (bound {:.4}); simulated {met}/{n}, 95% lower bound \
         {lower:.4}, 99.9% upper bound {upper:.4}",
        v.successes, v.trials, v.lower_bound
    );
    assert!(
        upper >= v.lower_bound,
        "simulated {met}/{n} (99.9% upper bound {upper:.4}) contradicts the verified bound {:.4}",
        v.lower_bound
    );
}

/// The empirical tail's estimator (issue 19 item 3): for one fading block each of its
/// episodes is a pool draw picked uniformly, so over 20 000 episodes its count is the pool's
/// own fraction above the threshold within 4.5 binomial standard errors (at the paper world's
/// start, goal and midpoint, thresholds E − Φ⁻¹(P)·σ for P = 0.97 and 0.99). The pool's
/// fraction is printed beside the normal approximation's P: one point's rate is not always
/// left-skewed (at the start 0.983 of the pool lies above E − Φ⁻¹(0.97)·σ).
#[test]
fn the_empirical_tail_counts_the_pool_fraction() {
    use irsbot::internals::plan::chance::{Chance, EMPIRICAL_EPISODES, EMPIRICAL_SEED};
    use irsbot::internals::plan::sco::link_distances;
    let w = paper_with_coherence(1.0);
    let problem = Problem::from_world(&w);
    let promise = Promise::los_aware_for(&problem);
    let mid = (w.robot.start_m + w.robot.goal_m) * 0.5;
    for q in [w.robot.start_m, w.robot.goal_m, mid] {
        let (di, da) = link_distances(&problem, q);
        let model = promise.model_at(&problem, q);
        let terms = [(0usize, 1.0, model, di, da)];
        for p in [0.97, 0.99] {
            let ch = Chance::for_problem(&problem, p);
            let (mean, sigma) = ch.moments(&terms);
            let threshold = mean - ch.z * sigma;
            let rates = &ch.block_sums(&terms)[0];
            let above = rates.iter().filter(|&&r| r >= threshold).count() as f64;
            let pool_fraction = above / rates.len() as f64;
            let met = ch.empirical_successes(&terms, threshold, EMPIRICAL_EPISODES, EMPIRICAL_SEED);
            let e = EMPIRICAL_EPISODES as f64;
            let se = (pool_fraction * (1.0 - pool_fraction) / e).sqrt();
            assert!(
                (met as f64 / e - pool_fraction).abs() <= 4.5 * se,
                "at {q:?}, P = {p}: empirical {met}/{e}, pool {pool_fraction}"
            );
            eprintln!(
                "one block at {q:?}: normal P = {p}, pool fraction above E − z·σ \
                 {pool_fraction:.4}, empirical {:.4}",
                met as f64 / e
            );
        }
    }
}

/// Re-solves under the chance constraint are verified like the initial plan, on
/// `RESOLVE_VERIFY_TRIALS` = 300 independent draws of the remaining slots: a plan on the mean
/// repaired with `--replan-confidence 0.95` (`--replan shortfall`) on the coherence-5 s world
/// records, at every re-solve, the P′ it was planned for (at least the re-solves' 0.9625),
/// and the successes and the exact Clopper–Pearson bound of its verification.
#[test]
fn resolves_under_the_chance_constraint_are_verified() {
    use irsbot::internals::qos::QosOptions as Q;
    use irsbot::pipeline::{self, EpisodeConfig, PlanStage, RadioStage, ReplanMode, ReplanPolicy};
    let w = paper_with_coherence(5.0);
    let opts = PlanOptions::default();
    let radio = RadioStage::build_for(&w, opts.rate_model, false);
    let stage = PlanStage::build(&w, &radio, &opts, &Q::default());
    let p = Confidence::new(0.95).unwrap();
    let rep = pipeline::simulate(
        &w,
        &radio,
        &stage,
        &EpisodeConfig {
            seed: Some(0x19c0_5e00),
            replan: ReplanPolicy {
                mode: ReplanMode::Shortfall,
                confidence: Some(p),
            },
            ..Default::default()
        },
    )
    .expect("episode");
    let ep = rep.episode.expect("simulated");
    assert!(!ep.replans.is_empty(), "the mean plan never fell short");
    let trials = irsbot::pipeline::RESOLVE_VERIFY_TRIALS;
    for r in &ep.replans {
        let planned_for = r.planned_for.expect("planned for");
        assert!(planned_for >= p.for_resolves().get(), "{r:?}");
        let s = r.verified_successes.expect("verified");
        assert!(s <= trials);
        let bound = r.verified_lower_bound.expect("bound");
        assert_eq!(bound, clopper_pearson_lower_bound(s, trials, 0.95));
        eprintln!(
            "replan at k = {}: P′ {planned_for:.4}, verified {s}/{trials}, bound {bound:.4}",
            r.k
        );
    }
}

/// `--chance-tail normal` keeps the normal approximation reachable: on the coherence-5 s
/// world both tails give a plan whose verification holds at 0.95, each at a P′ of at least
/// the verification's `verified_confidence(0.95)`, and each says which tail judged it; the
/// empirical one is the default.
#[test]
fn both_tails_plan_and_verify() {
    use irsbot::internals::plan::chance::ChanceTail;
    let w = paper_with_coherence(5.0);
    let problem = Problem::from_world(&w);
    let promise = Promise::los_aware_for(&problem);
    assert_eq!(PlanOptions::default().chance_tail, ChanceTail::Empirical);
    let q = QosOptions {
        confidence: Some(Confidence::new(0.95).unwrap()),
        ..QosOptions::default()
    };
    let planned_for = |tail: ChanceTail| {
        let opts = PlanOptions {
            chance_tail: tail,
            ..PlanOptions::default()
        };
        let qp = plan_with_qos(&problem, promise, &opts, &q);
        assert!(qp.qos_held(), "{}", qp.plan.message);
        assert!(
            qp.plan.message.contains(&format!("{} tail", tail.name())),
            "{}",
            qp.plan.message
        );
        qp.verification.expect("verified").planned_for
    };
    let floor =
        irsbot::internals::qos::verified_confidence(0.95, irsbot::internals::qos::VERIFY_TRIALS)
            .expect("1000 trials certify 0.95");
    for tail in [ChanceTail::Normal, ChanceTail::Empirical] {
        let p = planned_for(tail);
        assert!(p >= floor, "{}: P′ {p} < {floor}", tail.name());
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(32))]
    /// The empirical tail's count in parallel chunks, each from its word position of the
    /// ChaCha8 stream (pools of 2^j draws), is the serial loop's count exactly, for any number
    /// of episodes and blocks, and for thresholds across the distribution; other pool sizes
    /// take the serial loop itself.
    #[test]
    fn the_parallel_empirical_tail_is_the_serial_one(
        log2_draws in 1u32..11,
        odd_pool in proptest::bool::ANY,
        blocks in 1usize..40,
        // Mostly more than one chunk of 2 000 (the parallel path's word positions), a few within
        // the first.
        episodes in proptest::prop_oneof![1 => 0usize..2_000, 4 => 2_000usize..9_000],
        quantile in 0.01f64..0.99,
        seed in 0u64..1_000,
    ) {
        use irsbot::internals::plan::chance::{empirical_successes_serial, Chance};
        use irsbot::internals::plan::sco::link_distances;
        let w = paper_with_coherence(1.0);
        let problem = Problem::from_world(&w);
        let promise = Promise::los_aware_for(&problem);
        let draws = (1usize << log2_draws) + usize::from(odd_pool);
        let ch = Chance::new(0.95, problem.env.m, problem.env.n, draws, seed);
        // Two samples per block along the start–goal line.
        let (a, b) = (w.robot.start_m, w.robot.goal_m);
        let pts: Vec<_> = (0..2 * blocks)
            .map(|i| a + (b - a) * (i as f64 / (2 * blocks) as f64))
            .collect();
        let terms: Vec<_> = pts
            .iter()
            .enumerate()
            .map(|(i, &q)| {
                let (di, da) = link_distances(&problem, q);
                (i / 2, 0.5, promise.model_at(&problem, q), di, da)
            })
            .collect();
        let sums = ch.block_sums(&terms);
        // A threshold at the `quantile` of the sum of the blocks' means ± spread.
        let (mean, sigma) = ch.moments(&terms);
        let threshold = mean + (quantile - 0.5) * 6.0 * sigma;
        let par = ch.empirical_successes(&terms, threshold, episodes, seed ^ 0x5eed);
        let ser = empirical_successes_serial(&sums, threshold, episodes, seed ^ 0x5eed);
        proptest::prop_assert_eq!(par, ser);
    }
}

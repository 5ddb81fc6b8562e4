//! The LOS-aware planner (issue 10): the exact per-class model, a promise that is the exact
//! map's, multi-start that is never worse than the paper's starts, certified infeasibility,
//! and the chance constraint of `--qos-confidence`.

use irsbot::internals::fit::fit_map;
use irsbot::internals::geometry::Vec2;
use irsbot::internals::plan::chance::Chance;
use irsbot::internals::plan::{plan, ObstacleMode, PlanOptions, PlanStatus, Problem, Promise};
use irsbot::internals::qos::{plan_with_qos, QosOptions};
use irsbot::internals::radio::RadioEnv;
use irsbot::internals::radiomap::build_exact;
use irsbot::internals::rate_model::exact_class_models;
use irsbot::internals::stats::Confidence;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::plan_common::world_with as world;

/// Within each LOS class the paper's closed-form mean SNR is eq. snr_max_est with the exact
/// coefficients of DESIGN §6.1: the class model at the point's own class is the exact-map rate
/// (both are sums of the same three terms; only the rounding order differs: 1e-12).
#[test]
fn the_class_model_of_a_point_is_the_exact_map_rate() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for file in ["worlds/paper.toml", "worlds/paper-calibrated.toml"] {
        for m in [0, 16, 64] {
            let w = world(file, m, 1.0);
            let env = RadioEnv::new(&w);
            let models = exact_class_models(&env);
            let problem = Problem::from_world(&w);
            let mut seen = [false; 4];
            for _ in 0..4000 {
                let q = Vec2::new(
                    rng.random_range(0.0..w.room_m[0]),
                    rng.random_range(0.0..w.room_m[1]),
                );
                let link = env.link(q);
                seen[irsbot::internals::radio::LosClass::of(link.los) as usize] = true;
                let exact = env.mean_map_rate_bps(q);
                let model = models.of(link.los).rate_bps(link.d_i_m, link.d_a_m);
                assert!(
                    (model - exact).abs() <= 1e-12 * exact,
                    "{file} M={m} at {q:?}: model {model}, map {exact}"
                );
                let promised = Promise::los_aware(&env).rate_bps(&problem, q);
                assert_eq!(promised, model);
            }
            assert!(seen.iter().filter(|s| **s).count() >= 3, "{file}: {seen:?}");
        }
    }
}

/// The LOS-aware plan's promise is the exact map: every iterate's promised average equals
/// the exact-map average of its samples (1e-9 relative: the same numbers, classes frozen by the
/// shadow constraints), the energy never increases (Theorem 1 per P4, with the class rule of
/// `plan::sco`), r_min holds, and the time integral is reported beside it.
#[test]
fn the_los_aware_promise_is_the_exact_map_and_energy_never_increases() {
    for (file, m, r) in [
        ("worlds/paper-calibrated.toml", 64, 2.5),
        ("worlds/paper-calibrated.toml", 0, 2.0),
        ("worlds/paper.toml", 64, 1.5),
    ] {
        let w = world(file, m, r);
        let problem = Problem::from_world(&w);
        let promise = Promise::los_aware(&problem.env);
        let p = plan(&problem, promise, &PlanOptions::default());
        assert!(p.feasible(), "{file} M={m} r={r}: {}", p.message);
        assert!(
            matches!(p.status, PlanStatus::Converged | PlanStatus::MaxIterations),
            "{file}: {:?} {}",
            p.status,
            p.message
        );
        let r_min = problem.mission.rate_min_bps;
        for (j, it) in p.iterations.iter().enumerate() {
            assert!(
                (it.avg_rate_bps - it.avg_rate_bps_map).abs() <= 1e-9 * it.avg_rate_bps_map,
                "{file} iterate {j}: promised {} vs map {}",
                it.avg_rate_bps,
                it.avg_rate_bps_map
            );
            assert!(
                it.avg_rate_bps >= r_min * (1.0 - 1e-6),
                "{file} iterate {j}"
            );
        }
        for w2 in p.iterations.windows(2) {
            assert!(
                w2[1].energy_j <= w2[0].energy_j * (1.0 + 1e-9),
                "{file}: energy rose {} -> {}",
                w2[0].energy_j,
                w2[1].energy_j
            );
        }
        assert_eq!(p.avg_rate_bps_model, p.avg_rate_bps_map);
        // The promise tracks the time integral along the straight segments (issue 10 §3: to
        // within 1%, what the sub-sampling is for).
        let gap = (p.avg_rate_bps_map_integral - p.avg_rate_bps_model) / p.avg_rate_bps_model;
        assert!(
            gap.abs() <= 0.01,
            "{file}: integral {gap:+.4} of the promise"
        );
        let v = irsbot::internals::plan::violations(
            &problem,
            promise,
            &p.waypoints,
            ObstacleMode::Segments,
        );
        assert!(v.is_empty(), "{file}: {v:?}");
    }
}

/// Multi-start with the paper's rate model is never worse than the paper's ME-else-MR rule
/// (issue 10 §7: the calibrated world, waypoint obstacles, M ∈ {0, 64, 128} × r_min ∈
/// {2.0, 2.5}), and reaches at most 1610.8 J at M = 128, r_min = 2.5 (a second MR start's
/// result reported in the issue; the paper's rule ends at 1688 J there).
#[test]
fn multi_start_is_never_worse_than_the_paper_starts() {
    for m in [0, 64, 128] {
        let w = world("worlds/paper-calibrated.toml", m, 2.0);
        let map = build_exact(&w);
        let fit = fit_map(&w, &map, w.radio_map.fit_domain);
        for r in [2.0, 2.5] {
            let problem = Problem::from_world(&w).with_rate_min_bps(r * 1e9);
            let paper_opts = PlanOptions {
                obstacles: ObstacleMode::Waypoints,
                ..PlanOptions::paper()
            };
            let multi_opts = PlanOptions {
                starts: irsbot::internals::plan::Starts::Multi,
                ..paper_opts.clone()
            };
            let a = plan(&problem, fit.model, &paper_opts);
            let b = plan(&problem, fit.model, &multi_opts);
            assert!(a.feasible() && b.feasible(), "M={m} r={r}");
            assert!(
                b.energy_j <= a.energy_j * (1.0 + 1e-9),
                "M={m} r={r}: multi {} J > paper starts {} J",
                b.energy_j,
                a.energy_j
            );
            if m == 128 && r == 2.5 {
                assert!(b.energy_j <= 1610.8, "M=128 r=2.5: {} J", b.energy_j);
            }
        }
    }
}

/// "Infeasible" is certified: it is returned exactly when the rate certificate (an upper
/// bound on the promised average of every path, which does not depend on r_min) is below r_min
/// by more than the acceptance tolerance: just above the bound the plan is `infeasible` with
/// that bound, just below it it is not.
#[test]
fn infeasible_exactly_above_the_certificate() {
    let w = world("worlds/paper-calibrated.toml", 64, 4.0);
    let problem = Problem::from_world(&w);
    let promise = Promise {
        subsamples: 1,
        ..Promise::los_aware(&problem.env)
    };
    let bound = irsbot::internals::plan::rate_certificate(&problem, &promise).bound_bps;
    // Certified only beyond the tolerance an accepted plan is held to (CHECK_REL_TOL = 1e-6:
    // a path within it of r_min counts as meeting r_min), so 1e-5 above the bound.
    let above = problem.with_rate_min_bps(bound * (1.0 + 1e-5));
    let p = plan(&above, promise, &PlanOptions::default());
    assert_eq!(p.status, PlanStatus::Infeasible, "{}", p.message);
    assert_eq!(p.rate_bound_bps, Some(bound));
    assert!(p.message.contains("certified"), "{}", p.message);
    assert!(p.starts.iter().all(|s| s.initial_avg_rate_bps <= bound));
    let below = problem.with_rate_min_bps(bound * (1.0 - 1e-6));
    let q = plan(&below, promise, &PlanOptions::default());
    assert_ne!(
        q.status,
        PlanStatus::Infeasible,
        "below the bound: {}",
        q.message
    );
}

/// The chance constraint's linearisation (plan::chance): the mean part is a tangent, the σ part
/// first order, so the error of the first-order expansion of G over a displacement δ of the
/// distances is O(δ²): halving δ divides it by about 4 (≤ 1/3 asserted, allowing the third-order
/// term at these δ).
#[test]
fn the_chance_linearisation_is_second_order_accurate() {
    let w = world("worlds/paper-calibrated.toml", 64, 2.0);
    let env = RadioEnv::new(&w);
    let models = exact_class_models(&env);
    let ch = Chance::new(0.95, env.m, env.n, 1024, 3);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    // 31 samples, one per block, in random classes and places.
    let base: Vec<(usize, f64, usize, f64, f64)> = (0..31)
        .map(|b| {
            (
                b,
                if b == 0 || b == 30 { 0.5 } else { 1.0 },
                rng.random_range(0..4usize),
                rng.random_range(3.0..30.0),
                rng.random_range(4.0..40.0),
            )
        })
        .collect();
    let dirs: Vec<[f64; 2]> = (0..31)
        .map(|_| [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)])
        .collect();
    let eval = |scale: f64| {
        let args: Vec<_> = base
            .iter()
            .zip(&dirs)
            .map(|(&(b, om, c, di, da), d)| {
                (
                    b,
                    om,
                    &models.models[c],
                    di + scale * d[0],
                    da + scale * d[1],
                )
            })
            .collect();
        ch.evaluate(&args)
    };
    let (g0, grad) = eval(0.0);
    let err = |delta: f64| {
        let (g, _) = eval(delta);
        let lin: f64 = g0
            + grad
                .iter()
                .zip(&dirs)
                .map(|(gr, d)| delta * (gr[0] * d[0] + gr[1] * d[1]))
                .sum::<f64>();
        (g - lin).abs()
    };
    let (e1, e2) = (err(0.4), err(0.2));
    assert!(e1 > 0.0);
    assert!(e2 <= e1 / 3.0, "error {e1} at 0.4 m, {e2} at 0.2 m");
}

/// `--qos-confidence 0.95` with the LOS-aware promise: one plan with the chance constraint,
/// verified on 1000 fading draws independent of the planner's pool; its 95% Wilson lower bound
/// is at least 0.95, and the plan costs more than the plain one.
#[test]
fn the_chance_constrained_plan_verifies_on_independent_draws() {
    let w = world("worlds/paper-calibrated.toml", 64, 2.3);
    let problem = Problem::from_world(&w);
    let promise = Promise::los_aware(&problem.env);
    let plain = plan(&problem, promise, &PlanOptions::default());
    let q = QosOptions {
        confidence: Some(Confidence::new(0.95).unwrap()),
        ..QosOptions::default()
    };
    let qp = plan_with_qos(&problem, promise, &PlanOptions::default(), &q);
    assert!(qp.plan.feasible(), "{}", qp.plan.message);
    let v = qp.verification.expect("verified");
    assert_eq!(v.trials, 1000);
    assert!(v.lower_bound >= 0.95, "{v:?}");
    assert!(qp.qos_held());
    assert!(qp.plan.energy_j > plain.energy_j);
    // The chance model on the time integral (the verification's nodes, 16 per 1 s slot, on
    // the planner's pool) meets the z-score of the verification's P′ =
    // verified_confidence(0.95): the sampled constraint alone falls short of it here, so P′
    // was raised and the plan re-solved.
    let target =
        irsbot::internals::qos::verified_confidence(0.95, 1000).expect("1000 trials certify 0.95");
    let nodes = irsbot::internals::plan::promise::integration_nodes(
        &problem.env,
        &qp.plan.waypoints,
        irsbot::internals::qos::verify_subsamples(problem.mission.slot_s),
        promise.blend.as_ref(),
        problem.fading_blocks(),
    );
    let pool = irsbot::internals::plan::chance::Chance::for_problem(&problem, target);
    let (mean, sigma) =
        irsbot::internals::plan::sco::chance_moments_nodes_bps(&problem, &promise, &pool, &nodes);
    let z = (mean - problem.mission.rate_min_bps) / sigma;
    let z_target = irsbot::internals::stats::normal_quantile(target);
    assert!(z >= z_target, "time-integral z = {z}, want ≥ {z_target}");
    assert!(qp.plans_computed >= 2 && v.planned_for > target, "{qp:?}");
    // The re-solved plan still reports the multi-start that chose its path.
    assert!(
        qp.plan.initial.is_some() && qp.plan.starts.len() >= 2,
        "{:?}",
        qp.plan.starts
    );
    // Another seed gives other draws of the same success probability: the two estimates
    // differ by less than 4 standard errors of their difference, √2·√(p(1 − p)/n).
    let again = irsbot::internals::qos::verify_chance(
        &problem,
        &promise,
        &qp.plan.waypoints,
        1000,
        12345,
        v.planned_for,
    );
    let p_hat = 0.5 * (v.success + again.success);
    let se = (2.0 * p_hat * (1.0 - p_hat) / 1000.0).sqrt();
    assert!(
        (again.success - v.success).abs() <= 4.0 * se,
        "{v:?} vs {again:?}"
    );
}

/// A chance confidence outside (0, 1) cannot reach the planner: the library refuses to build
/// it (the command line refuses it with exit 2), instead of planning with an infinite z.
#[test]
fn a_chance_confidence_outside_zero_one_is_refused() {
    for pc in [1.5, 0.0, 1.0, -0.5, f64::NAN, f64::INFINITY] {
        let e = Confidence::new(pc).expect_err("not a probability in (0, 1)");
        assert!(e.to_string().contains("strictly between 0 and 1"), "{e}");
    }
    assert_eq!(Confidence::new(0.95).map(Confidence::get), Ok(0.95));
    assert!(serde_json::from_str::<Confidence>("1.5").is_err());
}

/// The integration nodes see every LOS class change: on a plan optimised at 8 samples per slot
/// (which grazes shadows between them), their time average of the exact map with 8
/// sub-intervals per slot equals the plain trapezoid's with 4000 to 1e-5 relative (the
/// latter's own error is about a jump × 1/4000 s per crossing over 30 s), while the plain
/// trapezoid with 64 is off by far more; the weights sum to K·s.
#[test]
fn integration_nodes_see_the_class_changes_between_samples() {
    let w = world("worlds/paper-calibrated.toml", 64, 2.3);
    let problem = Problem::from_world(&w);
    let promise = Promise::los_aware_for(&problem);
    let p = plan(&problem, promise, &PlanOptions::default());
    assert!(p.feasible(), "{}", p.message);
    let env = &problem.env;
    let blend = promise.blend.as_ref();
    let exact = irsbot::internals::plan::PathAverage::new(
        irsbot::internals::plan::PathRate::MeanMap(env),
        irsbot::internals::plan::Sampling::TimeIntegral {
            along: &promise,
            subsamples: 4000,
        },
    )
    .bps(&p.waypoints);
    let nodes = irsbot::internals::plan::promise::integration_nodes(
        env,
        &p.waypoints,
        8,
        blend,
        problem.fading_blocks(),
    );
    let total: f64 = nodes.iter().map(|n| n.weight).sum();
    assert!((total - 240.0).abs() <= 1e-9, "{total}");
    assert!(nodes.len() > 241, "no class change found");
    let refined = nodes
        .iter()
        .map(|n| n.weight * env.rate_bps(env.mean_snr(&env.link_with(n.p, n.los))))
        .sum::<f64>()
        / total;
    let plain64 = irsbot::internals::plan::PathAverage::new(
        irsbot::internals::plan::PathRate::MeanMap(env),
        irsbot::internals::plan::Sampling::TimeIntegral {
            along: &promise,
            subsamples: 64,
        },
    )
    .bps(&p.waypoints);
    let (e_ref, e_64) = (
        (refined - exact).abs() / exact,
        (plain64 - exact).abs() / exact,
    );
    assert!(e_ref <= 1e-5, "refined {refined} vs {exact}: {e_ref}");
    assert!(
        e_64 >= 10.0 * e_ref,
        "plain 64 {plain64}: {e_64} vs refined {e_ref}"
    );
}

/// The pool `Chance::for_problem` keeps for every plan of a process is the pool a new one
/// would draw, at the confidence asked, for each (M, N): the same factors, bit for bit.
#[test]
fn the_kept_chance_pool_is_the_pool_drawn_anew() {
    use irsbot::internals::plan::chance::{CHANCE_POOL_DRAWS, CHANCE_POOL_SEED};
    for m in [16, 64, 16] {
        let problem = Problem::from_world(&world("worlds/paper.toml", m, 1.5));
        for p in [0.95, 0.99] {
            let kept = Chance::for_problem(&problem, p);
            let drawn = Chance::new(
                p,
                problem.env.m,
                problem.env.n,
                CHANCE_POOL_DRAWS,
                CHANCE_POOL_SEED,
            );
            assert_eq!(kept.z.to_bits(), drawn.z.to_bits());
            assert_eq!(kept.confidence.to_bits(), drawn.confidence.to_bits());
            let bits = |c: &Chance| {
                c.factors()
                    .iter()
                    .flatten()
                    .map(|x| x.to_bits())
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(&kept), bits(&drawn), "M = {m}, P = {p}");
        }
    }
}

/// A sample NLOS to a site at the linearisation point stays in the shadow that holds it after
/// P4 (DESIGN §6.2), whether P4 kept its cone or left it out because the sample cannot leave
/// that shadow within the trust region (`Shadow::contains_disc`). Three P4 steps from the MR
/// start (far from the optimum, so P4 moves it by the whole trust region) and from the
/// winning start, each step from the last solution, on the paper and calibrated worlds, with
/// the straight-segment promise and the planner's own on the blended reference (whose samples
/// weigh up to four waypoints, some negatively), from rest and from a moving start (a
/// re-solve's start-velocity term). (The reach's scale is the proptest's to check,
/// `shadow::a_disc_certified_inside_the_shadow_is_inside`: here a reach cut to a fifth still
/// passes, the samples that bind having started nearer their shadow's edge than that.)
#[test]
fn a_nlos_sample_stays_in_its_shadow_through_p4() {
    use irsbot::internals::plan::sco::{solve_p4_step, Step};
    use irsbot::internals::plan::P4Distances;
    for (file, m, r) in [
        ("worlds/paper.toml", 64, 1.5),
        ("worlds/paper-calibrated.toml", 64, 2.5),
    ] {
        let w = world(file, m, r);
        let problem = Problem::from_world(&w);
        let p = plan(
            &problem,
            Promise::los_aware_for(&problem),
            &PlanOptions::default(),
        );
        let promises = [
            (Promise::los_aware(&problem.env), ObstacleMode::Segments),
            (Promise::los_aware_for(&problem), ObstacleMode::Reference),
            (
                Promise::los_aware_for(&problem).with_start_velocity(Vec2::new(0.3, -0.2)),
                ObstacleMode::Reference,
            ),
        ];
        // (checked, binding) per distance form: majorised, cones.
        let mut counts = [(0, 0); 2];
        let forms = [P4Distances::Majorised, P4Distances::Cones];
        for ((promise, mode), (f, distances)) in promises
            .iter()
            .flat_map(|p| forms.into_iter().enumerate().map(move |f| (p, f)))
        {
            for start in [p.mr_path.clone().expect("MR"), p.waypoints.clone()] {
                let mut prev = start;
                for step in 0..3 {
                    let t = problem.planner.trust_region_m;
                    let step_of = Step {
                        mode: *mode,
                        trust_m: t,
                        max_iter: None,
                        chance: None,
                        known: None,
                        distances,
                    };
                    let sol = solve_p4_step(&problem, promise, &prev, &step_of);
                    assert!(
                        matches!(
                            sol.status,
                            clarabel::solver::SolverStatus::Solved
                                | clarabel::solver::SolverStatus::AlmostSolved
                        ),
                        "{file} step {step}: {:?}",
                        sol.status
                    );
                    let (c, b) = nlos_samples_kept(&problem, promise, &prev, &sol.waypoints, file);
                    counts[f].0 += c;
                    counts[f].1 += b;
                    prev = sol.waypoints;
                }
            }
        }
        // Enough samples, and cones that bind: P4 pushes samples onto their shadow's edge,
        // so a cone left out where it could bind would let them through. The majorised rows'
        // steps are shorter far from the optimum, so fewer of their cones end on the edge.
        for (form, (checked, binding), min_binding) in
            [("majorised", counts[0], 2), ("cones", counts[1], 10)]
        {
            assert!(checked >= 300, "{file} {form}: only {checked} NLOS samples");
            assert!(
                binding >= min_binding,
                "{file} {form}: only {binding} binding cones"
            );
        }
    }
}

/// Asserts that every variable sample of `before` NLOS to a site and in one of its shadows is
/// in that shadow at `after`; returns how many it checked and how many of them end on their
/// cone's margin (a binding cone: the best λ's slack within 10⁻⁹ of 10⁻⁷).
fn nlos_samples_kept(
    problem: &Problem,
    promise: &Promise,
    before: &[Vec2],
    after: &[Vec2],
    file: &str,
) -> (usize, usize) {
    let (s0, s1) = (promise.samples(before), promise.samples(after));
    let (mut checked, mut binding) = (0, 0);
    for (i, smp) in s0.iter().enumerate() {
        if smp
            .weights()
            .iter()
            .all(|&(k, c)| c == 0.0 || k == 0 || k == before.len() - 1)
        {
            continue; // a constant sample
        }
        let los = problem.env.los(smp.p);
        for (site, clear) in [(0, los.ap), (1, los.irs)] {
            if clear {
                continue;
            }
            let Some(sh) = problem.shadows[site].iter().find(|sh| sh.contains(smp.p)) else {
                continue;
            };
            assert!(
                sh.contains(s1[i].p),
                "{file}: sample {i} left its shadow of site {site}: {} -> {}",
                smp.p,
                s1[i].p
            );
            checked += 1;
            binding += usize::from(sh.cone_slack(s1[i].p) < 1e-7 + 1e-9);
        }
    }
    (checked, binding)
}

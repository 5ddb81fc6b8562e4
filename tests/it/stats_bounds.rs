//! One-sided lower confidence bounds of a success probability (DESIGN §8): Wilson's score
//! bound and the exact Clopper–Pearson bound, the normal quantile under Wilson, known values,
//! edge cases and coverage on synthetic Bernoulli experiments.
//!
//! DESIGN §8's figures are Clopper–Pearson's: with every trial a success the one-sided 95%
//! bound is 0.05^(1/n), 0.7411 at 10/10 and 0.9505 at 59/59 (58/58 gives 0.9497). Wilson's
//! bound is n/(n + z²) there: 0.7871 at 10/10, and 52/52 (0.9505) already reach 0.95.

use irsbot::internals::stats::{
    binomial_tail, clopper_pearson_lower_bound, normal_cdf, normal_quantile, wilson_lower_bound,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn normal_quantile_matches_reference_values() {
    // Reference: Wichura's AS241 (Python's statistics.NormalDist.inv_cdf, ~1e-16). Acklam's
    // approximation is within 1.15e-9 relative.
    let cases: [(f64, f64); 10] = [
        (0.5, 0.0),
        (0.6, 0.2533471031357998),
        (0.9, 1.2815515655446008),
        (0.95, 1.6448536269514715),
        (0.975, 1.9599639845400536),
        (0.999, 3.090232306167813),
        (0.02425, -1.9729610513118845),
        (0.01, -2.3263478740408408),
        (1e-10, -6.361340902404056),
        (1.0 - 1e-10, 6.361340889697421),
    ];
    for (p, want) in cases {
        let got = normal_quantile(p);
        assert!(
            (got - want).abs() <= 1.2e-9 * want.abs().max(1e-9),
            "Φ⁻¹({p}) = {got}, want {want}"
        );
    }
    // Antisymmetry up to the approximation's error (1 − p is exact for these p).
    for p in [0.1, 0.3, 0.01, 1e-6] {
        let (a, b) = (normal_quantile(p), normal_quantile(1.0 - p));
        assert!((a + b).abs() <= 2.4e-9 * b.abs(), "{p}: {a} vs {b}");
    }
    assert_eq!(normal_quantile(0.0), f64::NEG_INFINITY);
    assert_eq!(normal_quantile(1.0), f64::INFINITY);
    assert!(normal_quantile(f64::NAN).is_nan());
}

/// Φ as the inverse of Φ⁻¹: a relative error ε in z moves p by at most φ(z)·|z|·ε ≤ 0.25·ε, so
/// 1e-9 absolute bounds it against reference values (Python's statistics.NormalDist.cdf).
#[test]
fn normal_cdf_matches_reference_values() {
    let cases: [(f64, f64); 6] = [
        (0.0, 0.5),
        (1.0, 0.8413447460685429),
        (-2.0, 0.022750131948179195),
        (2.5, 0.9937903346742238),
        (1.6448536269514715, 0.95),
        (-4.0, 3.167124183311992e-05),
    ];
    for (z, want) in cases {
        let got = normal_cdf(z);
        assert!((got - want).abs() <= 1e-9, "Φ({z}) = {got}, want {want}");
    }
    assert_eq!(normal_cdf(f64::INFINITY), 1.0);
    assert_eq!(normal_cdf(f64::NEG_INFINITY), 0.0);
    assert!(normal_cdf(f64::NAN).is_nan());
}

/// The binomial tail against reference values (Python: 1 − scipy.stats.binom.cdf(k − 1, n, p),
/// computed exactly with fractions) and its edge cases; then `verified_confidence`: at its P′
/// 1000 trials reach the fewest successes whose bound is ≥ 0.95 with probability ≥ 0.9, one
/// grid step below they do not.
#[test]
fn binomial_tail_and_the_verified_confidence() {
    let cases: [(usize, usize, f64, f64); 4] = [
        (10, 5, 0.5, 0.623046875),
        (10, 10, 0.5, 0.0009765625),
        (20, 3, 0.1, 0.323073194810534),
        (1000, 962, 0.9625, 0.5758807641445212),
    ];
    for (n, k, p, want) in cases {
        let got = binomial_tail(n, k, p);
        assert!(
            (got - want).abs() <= 1e-9,
            "P(Bin({n}, {p}) ≥ {k}) = {got}, want {want}"
        );
    }
    assert_eq!(binomial_tail(5, 0, 0.3), 1.0);
    assert_eq!(binomial_tail(5, 6, 0.3), 0.0);
    let k_star = (0..=1000)
        .find(|&k| clopper_pearson_lower_bound(k, 1000, 0.95) >= 0.95)
        .expect("reachable");
    assert_eq!(k_star, 962);
    let p = irsbot::internals::qos::verified_confidence(0.95, 1000).expect("certifiable");
    assert!(
        binomial_tail(1000, k_star, p) >= irsbot::internals::qos::VERIFY_POWER,
        "{p}"
    );
    assert!(
        binomial_tail(1000, k_star, p - 0.0005) < irsbot::internals::qos::VERIFY_POWER,
        "{p}"
    );
    assert!(p > irsbot::internals::qos::planning_confidence(0.95, 1000).unwrap());
}

/// No silent clamp (issue 19 §5): n trials certify P exactly when n of n successes do,
/// 0.05^(1/n) ≥ P, so the fewest trials are ⌈ln 0.05 / ln P⌉ (59 for 0.95, 1497 for 0.998,
/// 29 956 for 0.9999), checked on both sides of the edge; past it the calibrations refuse P
/// with that count, and just inside it (k* = n) they still give a P′ below 1 that reaches
/// k* with the asked probability (exactly where the 0.0005 grid has none below 1), not a
/// grid's end.
#[test]
fn a_confidence_the_trials_cannot_certify_is_refused_with_the_trials_it_needs() {
    use irsbot::internals::qos::{check_certifiable, planning_confidence, verified_confidence};
    use irsbot::internals::stats::clopper_pearson_trials_needed;
    for (p, want) in [(0.95, 59u64), (0.998, 1497), (0.9999, 29_956), (0.5, 5)] {
        let n = clopper_pearson_trials_needed(p, 0.95);
        assert_eq!(n, want, "P = {p}");
        let n = usize::try_from(n).unwrap();
        assert!(clopper_pearson_lower_bound(n, n, 0.95) >= p);
        assert!(clopper_pearson_lower_bound(n - 1, n - 1, 0.95) < p);
        assert!(check_certifiable(p, n).is_ok());
        let e = check_certifiable(p, n - 1).unwrap_err();
        assert_eq!((e.trials, e.needed), (n - 1, want));
        assert!(verified_confidence(p, n - 1).is_err());
        assert!(planning_confidence(p, n - 1).is_err());
    }
    let edge = 0.05f64.powf(1.0 / 1000.0); // 0.997009…: certified only by 1000 of 1000
    let e = check_certifiable(edge + 1e-6, 1000).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "P = {} cannot be certified by 1000 verification trials: even 1000 of 1000 \
             successes give a one-sided 95% Clopper–Pearson lower bound of 0.997009; it needs \
             at least 1001 trials (--qos-trials 1001)",
            edge + 1e-6
        )
    );
    let p = verified_confidence(edge, 1000).unwrap();
    // k* = 1000: P′^1000 ≥ 0.9, P′ = 0.9^(1/1000) = 0.999894644… to the last bits.
    assert!(p < 1.0 && binomial_tail(1000, 1000, p) >= 0.9, "{p}");
    assert!((p - 0.9f64.powf(1e-3)).abs() < 1e-12, "{p}");
    // The re-solves' calibration asks k* with probability ½ there: 0.5^(1/1000) = 0.999307
    // lies between grid points, so the grid's 0.9995 (0.9995^1000 = 0.606; 0.999 gives 0.368).
    let half = planning_confidence(edge, 1000).unwrap();
    assert_eq!(half, 0.9995);
    assert!(binomial_tail(1000, 1000, half) >= 0.5);
    assert!(binomial_tail(1000, 1000, half - 0.0005) < 0.5);
}

#[test]
fn known_values_and_design_section_8() {
    let close = |a: f64, b: f64, tol: f64| (a - b).abs() <= tol;
    // Wilson, one-sided 95% (z = 1.6449): n/(n + z²) at n/n.
    let w = wilson_lower_bound(10, 10, 0.95);
    assert!(close(w, 0.7870580299165931, 1e-8), "{w}");
    assert!(close(
        wilson_lower_bound(59, 59, 0.95),
        0.9561539644147508,
        1e-8
    ));
    assert!(wilson_lower_bound(52, 52, 0.95) >= 0.95);
    assert!(wilson_lower_bound(51, 51, 0.95) < 0.95);
    assert!(close(
        wilson_lower_bound(5, 10, 0.95),
        0.26927182113826736,
        1e-8
    ));
    assert!(close(
        wilson_lower_bound(1, 10, 0.95),
        0.02263490873086719,
        1e-8
    ));
    // Clopper–Pearson: α^(1/n) at n/n: DESIGN §8's 0.74 and 59/59.
    let cp = |s, n| clopper_pearson_lower_bound(s, n, 0.95);
    assert!(
        close(cp(10, 10), 0.05f64.powf(0.1), 1e-12),
        "{}",
        cp(10, 10)
    );
    assert!(cp(59, 59) >= 0.95 && cp(58, 58) < 0.95);
    // 1/10 (exact: 1 − 0.95^(1/10), the root of 1 − (1 − p)^10 = 0.05).
    assert!(
        close(cp(1, 10), 1.0 - 0.95f64.powf(0.1), 1e-12),
        "{}",
        cp(1, 10)
    );
    // Clopper–Pearson is the more conservative of the two here.
    for (s, n) in [(10, 10), (59, 59), (5, 10), (1, 10), (90, 100)] {
        assert!(cp(s, n) <= wilson_lower_bound(s, n, 0.95), "{s}/{n}");
    }
}

#[test]
fn edge_cases() {
    for f in [wilson_lower_bound, clopper_pearson_lower_bound] {
        assert_eq!(f(0, 0, 0.95), 0.0, "n = 0 bounds nothing");
        assert_eq!(f(0, 10, 0.95), 0.0, "0 successes");
        assert_eq!(f(0, 1000, 0.99), 0.0);
        for n in [1usize, 2, 10, 1000] {
            for s in 0..=n.min(20) {
                let b = f(s, n, 0.95);
                assert!((0.0..=s as f64 / n as f64).contains(&b), "{s}/{n}: {b}");
            }
            // More confidence, a lower bound; more successes, a higher one.
            assert!(f(n, n, 0.99) <= f(n, n, 0.95));
            if n >= 2 {
                assert!(f(n - 1, n, 0.95) <= f(n, n, 0.95));
            }
        }
    }
}

/// Σ of the binomial pmf over the s with bound(s) ≤ p: the exact coverage.
fn exact_coverage(bound: impl Fn(usize) -> f64, n: usize, p: f64) -> f64 {
    let mut ln_c = 0.0f64; // ln C(n, s)
    let mut cov = 0.0;
    for s in 0..=n {
        if s > 0 {
            ln_c += ((n - s + 1) as f64).ln() - (s as f64).ln();
        }
        if bound(s) <= p {
            cov += (ln_c + s as f64 * p.ln() + (n - s) as f64 * (1.0 - p).ln()).exp();
        }
    }
    cov
}

/// Coverage on synthetic Bernoulli experiments. Over N = 4000 seeded experiments per (p, n),
/// the Monte Carlo coverage has standard error √(c(1−c)/N) ≤ 0.0037 for c ≥ 0.94. Wilson's
/// coverage is approximate: its exact coverage (summed binomial pmf) here is 0.942 at
/// (0.5, 20) and (0.9, 100), 0.952–1 elsewhere; the test asks for ≥ 0.93 exact, ≥ 0.93 by
/// Monte Carlo (3.2 SE below the lowest exact value) and Monte Carlo within 4 SE of exact.
/// Clopper–Pearson is exact-conservative: its exact coverage is ≥ 0.95 for every (p, n).
#[test]
fn bounds_cover_the_true_probability() {
    const N: usize = 4000;
    let mut rng = ChaCha8Rng::seed_from_u64(20240607);
    for p in [0.5, 0.9, 0.97] {
        for n in [20usize, 100] {
            for (name, exact_min) in [("wilson", 0.93), ("clopper-pearson", 0.95 - 1e-12)] {
                let table: Vec<f64> = (0..=n)
                    .map(|s| match name {
                        "wilson" => wilson_lower_bound(s, n, 0.95),
                        _ => clopper_pearson_lower_bound(s, n, 0.95),
                    })
                    .collect();
                let exact = exact_coverage(|s| table[s], n, p);
                let mut covered = 0usize;
                for _ in 0..N {
                    let s = (0..n).filter(|_| rng.random::<f64>() < p).count();
                    covered += usize::from(table[s] <= p);
                }
                let mc = covered as f64 / N as f64;
                let se = (exact * (1.0 - exact) / N as f64)
                    .sqrt()
                    .max(1.0 / N as f64);
                assert!(
                    exact >= exact_min,
                    "{name} p = {p} n = {n}: exact coverage {exact}"
                );
                assert!(
                    mc >= 0.93,
                    "{name} p = {p} n = {n}: coverage {mc} (exact {exact})"
                );
                assert!(
                    (mc - exact).abs() <= 4.0 * se,
                    "{name} p = {p} n = {n}: Monte Carlo {mc} vs exact {exact} (SE {se})"
                );
            }
        }
    }
}

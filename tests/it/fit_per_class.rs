//! The per-class fit (segmented regression, DESIGN §6.1): on the exact map it recovers the
//! exact per-class coefficients, and on noise-free synthetic data of the eq. snr_max_est form it
//! recovers the generating parameters.
//!
//! Tolerance: noise-free data fit the model exactly, so the least-squares optimum *is* the
//! generating parameter vector; what separates the fit from it is rounding. Each map value and
//! each model value carries a relative error of a few ulp (~1e-15), and the solver stops once a
//! step would change the residuals by less than 1e-15 of their norm or they vanish to 1e-14 per
//! sample. First order, a parameter moves by that residual error times its sensitivity (the
//! equilibrated inverse Jacobian); 1e-6 relative leaves eight orders of magnitude for that
//! conditioning, which a wrong local minimum or a stalled solver (errors of 1e-3 and more) does
//! not fit in.
use std::path::Path;

use irsbot::internals::fit::{fit_map_per_class, fit_points};
use irsbot::internals::radio::{LosClass, RadioEnv};
use irsbot::internals::radiomap::build_exact;
use irsbot::internals::rate_model::exact_class_models;
use irsbot::internals::rate_model::SnrModel;
use irsbot::internals::world::{FitDomain, Overrides, World};
use proptest::prelude::*;

const REL: f64 = 1e-6;

fn world(name: &str, m: i64) -> World {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("worlds/{name}.toml"));
    World::from_file(&path)
        .expect("world")
        .with_overrides(&Overrides {
            irs_elements: Some(m),
            ..Overrides::default()
        })
        .expect("M override")
}

fn rel(got: f64, want: f64) -> f64 {
    if got == want {
        0.0
    } else {
        (got - want).abs() / want.abs()
    }
}

/// The identifiable coefficients: all five with the IRS, (Ĉ, μ̂) without.
fn assert_close(got: &SnrModel, want: &SnrModel, with_irs: bool, what: &str) {
    let mut pairs = vec![("c", got.c, want.c), ("mu", got.mu, want.mu)];
    if with_irs {
        pairs.extend([
            ("a", got.a, want.a),
            ("b", got.b, want.b),
            ("nu", got.nu, want.nu),
        ]);
    }
    for (name, g, w) in pairs {
        let r = rel(g, w);
        assert!(r < REL, "{what}: {name} = {g:e}, want {w:e} (rel {r:e})");
    }
}

#[test]
fn exact_map_recovers_exact_class_models() {
    for name in ["paper", "paper-calibrated"] {
        for m in [0, 64] {
            let w = world(name, m);
            let map = build_exact(&w);
            let exact = exact_class_models(&RadioEnv::new(&w));
            for domain in [FitDomain::Db, FitDomain::Linear] {
                let fit = fit_map_per_class(&w, &map, domain);
                for class in LosClass::ALL {
                    let cells = (0..map.len())
                        .filter(|&i| map.free[i] && map.class[i] == class)
                        .count();
                    let report = fit.reports[class as usize];
                    assert_eq!(report.is_some(), cells > 0, "{name} M={m} {class:?}");
                    let Some(report) = report else { continue };
                    assert_eq!(report.cells, cells);
                    let what = format!("{name} M={m} {domain:?} {class:?}");
                    assert_close(&report.model, exact.get(class), m > 0, &what);
                    assert_eq!(fit.models.get(class), &report.model);
                    assert!(report.rms_db < 1e-6, "{what}: rms {} dB", report.rms_db);
                }
            }
        }
    }
}

#[test]
fn per_class_fit_without_a_class_falls_back_to_the_los_blind_fit() {
    let w = world("paper", 16);
    let mut map = build_exact(&w);
    // Remove every NLOS-to-both cell, and leave NLOS-to-the-IRS only a few cells.
    let mut kept = 0;
    for i in 0..map.len() {
        match map.class[i] {
            LosClass::NlosBoth => map.free[i] = false,
            LosClass::NlosIrs if map.free[i] => {
                kept += 1;
                map.free[i] = kept <= 5;
            }
            _ => {}
        }
    }
    let fit = fit_map_per_class(&w, &map, FitDomain::Db);
    assert!(fit.reports[LosClass::NlosBoth as usize].is_none());
    let blind = irsbot::internals::fit::fit_map(&w, &map, FitDomain::Db).model;
    assert_eq!(fit.models.get(LosClass::NlosBoth), &blind);
    // Five cells: the exponents stay at the physical ones, the coefficients are still exact.
    let few = fit.reports[LosClass::NlosIrs as usize].expect("five cells");
    assert_eq!(few.cells, 5);
    let exact = exact_class_models(&RadioEnv::new(&w));
    assert_eq!(few.model.nu, w.radio.exponent_nlos);
    assert_eq!(few.model.mu, w.radio.exponent_los);
    assert!(rel(few.model.c, exact.get(LosClass::NlosIrs).c) < REL);
    assert!(few.rms_db < 1e-6);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Noise-free samples of a random eq. snr_max_est (terms of comparable size at 10 m, so
    /// each is identifiable; exponents off the integer grid) at random distances ≥ 1 m.
    #[test]
    fn fit_recovers_random_models(
        c_log in -7.0..-3.0f64,
        a_rel in -1.5..1.5f64,
        b_rel in -1.5..1.5f64,
        nu in 1.2..5.5f64,
        mu in 1.2..5.5f64,
        linear in any::<bool>(),
        seed in any::<u64>(),
    ) {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        // Coefficients such that each term is 10^rel of the direct term at d_i = d_a = 10 m.
        let c = 10f64.powf(c_log);
        let direct = c * 10f64.powf(-mu);
        let truth = SnrModel {
            a: direct * 10f64.powf(a_rel) * 10f64.powf(nu),
            b: direct * 10f64.powf(b_rel) * 10f64.powf(0.5 * (nu + mu)),
            c,
            nu,
            mu,
            snr_scale: 1e10,
            bandwidth_hz: 2e8,
        };
        let pts: Vec<(f64, f64, f64)> = (0..400)
            .map(|_| {
                let di = rng.random_range(1.0..60.0);
                let da = rng.random_range(1.0..60.0);
                (di, da, truth.snr(di, da))
            })
            .collect();
        let domain = if linear { FitDomain::Linear } else { FitDomain::Db };
        let r = fit_points(&pts, true, truth.snr_scale, truth.bandwidth_hz, domain);
        assert_close(&r.model, &truth, true, &format!("{domain:?} {truth:?}"));
    }
}

//! The Monte Carlo map (the paper's method) against the closed-form mean, and its
//! determinism whatever the thread count.
use irsbot::internals::radiomap::{build_exact, build_monte_carlo, MapMethod};
use irsbot::internals::world::{Overrides, World};

/// The paper world on a coarse grid (2 m cells: 25 × 15).
fn coarse_world(irs_elements: i64) -> World {
    let text = std::fs::read_to_string("worlds/paper.toml").expect("paper world");
    let text = text.replace("resolution_m = 0.1", "resolution_m = 2.0");
    let w = World::from_str_named(&text, std::path::Path::new("worlds/paper.toml")).expect("valid");
    w.with_overrides(&Overrides {
        irs_elements: Some(irs_elements),
        ..Default::default()
    })
    .expect("valid override")
}

#[test]
#[allow(clippy::needless_range_loop)] // four per-cell arrays indexed together
fn monte_carlo_agrees_with_exact_mean_within_four_standard_errors() {
    for m in [0, 1, 64] {
        let w = coarse_world(m);
        let exact = build_exact(&w);
        let mc = build_monte_carlo(&w, 1500, 7, None);
        assert_eq!(
            mc.method,
            MapMethod::MonteCarlo {
                realizations: 1500,
                seed: 7
            }
        );
        assert_eq!(mc.class, exact.class);
        assert_eq!(mc.free, exact.free);
        let se = mc.snr_std_err.as_ref().expect("standard errors");
        let mut worst: f64 = 0.0;
        for i in 0..exact.len() {
            assert!(se[i] > 0.0);
            let z = (mc.snr_mean[i] - exact.snr_mean[i]) / se[i];
            worst = worst.max(z.abs());
            assert!(
                z.abs() < 4.0,
                "M = {m}, cell {i}: MC {} vs exact {} ({z:.2} SE)",
                mc.snr_mean[i],
                exact.snr_mean[i]
            );
        }
        // 375 independent cells: the largest |z| should be well above zero (the errors are real).
        assert!(
            worst > 1.0,
            "M = {m}: suspiciously exact, worst |z| = {worst}"
        );
    }
}

#[test]
fn monte_carlo_map_is_bit_identical_for_one_and_two_threads() {
    let w = coarse_world(16);
    let build = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
            .install(|| build_monte_carlo(&w, 200, 42, None))
    };
    let (a, b) = (build(1), build(2));
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.snr_mean), bits(&b.snr_mean));
    assert_eq!(
        bits(a.snr_std_err.as_deref().unwrap_or_default()),
        bits(b.snr_std_err.as_deref().unwrap_or_default())
    );
    // A different seed gives a different map.
    let c = build_monte_carlo(&w, 200, 43, None);
    assert_ne!(bits(&a.snr_mean), bits(&c.snr_mean));
}

#[test]
fn monte_carlo_reports_progress_to_the_last_cell() {
    let w = coarse_world(4);
    let seen = std::sync::Mutex::new(Vec::new());
    let cb = |done: usize, total: usize| {
        seen.lock().unwrap().push((done, total));
    };
    let _ = build_monte_carlo(&w, 10, 1, Some(&cb));
    let seen = seen.into_inner().unwrap();
    // Reported at least once, always of the whole map, never beyond it, and to the last cell
    // (how often it is called is the implementation's choice).
    assert!(!seen.is_empty());
    assert!(
        seen.iter().all(|&(d, t)| t == 25 * 15 && d > 0 && d <= t),
        "{seen:?}"
    );
    assert_eq!(seen.iter().map(|&(d, _)| d).max(), Some(25 * 15));
}

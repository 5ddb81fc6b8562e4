//! The explicit complex-vector channel against the closed form of eq. snr_max.
//!
//! (a) closed form == `RadioEnv::snr` with the draw's statistics == explicit
//!     |(h_rᴴΦG + h_dᴴ)w|²·p_t/σ², to 1e-9 relative, for M ∈ {0, 1, 16, 128};
//! (b) no random choice of IRS phases and unit-norm combiner beats it;
//! (c) the paper's literal α = −arg(b̃ᴴh̃_d) (erratum 5, DESIGN §3.5) is worse.
use irsbot::internals::beamforming::{draw_cn, CVec, Channel};
use irsbot::internals::geometry::{Vec2, Vec3};
use irsbot::internals::radio::{Link, RadioEnv};
use irsbot::internals::world::{Overrides, World};
use nalgebra::Complex;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn env_with(m: i64) -> RadioEnv {
    let w = World::from_file("worlds/paper.toml").expect("paper world");
    let w = w
        .with_overrides(&Overrides {
            irs_elements: Some(m),
            ..Default::default()
        })
        .expect("valid");
    RadioEnv::new(&w)
}

/// γ² that makes the mean IRS term equal to the direct term at `link` (so that every term of
/// eq. snr_max matters in the comparison).
fn balanced_gamma2(env: &RadioEnv, link: &Link) -> f64 {
    let m = env.m.max(1) as f64;
    let e_l1 = m + m * (m - 1.0) * std::f64::consts::PI / 4.0;
    link.d_a_m.powf(-link.mu) / (link.d_i_m.powf(-link.nu) * e_l1)
}

fn random_axis(rng: &mut ChaCha8Rng) -> Vec3 {
    let t: f64 = rng.random_range(0.0..std::f64::consts::TAU);
    Vec3::new(t.cos(), t.sin(), rng.random_range(-0.3..0.3))
}

fn random_link(rng: &mut ChaCha8Rng, env: &RadioEnv) -> Link {
    let q = Vec2::new(rng.random_range(0.5..49.5), rng.random_range(0.5..29.5));
    env.link(q)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

#[test]
fn closed_form_equals_explicit_snr_for_many_draws() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for m in [0, 1, 16, 128] {
        let base = env_with(m);
        for trial in 0..150 {
            let link = random_link(&mut rng, &base);
            let mut env = base.clone();
            // Literal γ², balanced γ², and a strong IRS.
            env.gamma2 = match trial % 3 {
                0 => base.gamma2,
                1 => balanced_gamma2(&base, &link),
                _ => 1e3 * balanced_gamma2(&base, &link),
            };
            let (ia, aa) = (random_axis(&mut rng), random_axis(&mut rng));
            let ch = Channel::draw(&mut rng, &env, &link, ia, aa);
            let opt = ch.optimum();
            let closed = ch.snr_closed_form();
            let via_env = env.snr(&link, &ch.stats());
            assert!(
                rel(opt.snr, closed) < 1e-9,
                "M={m} trial {trial}: explicit {} vs closed {closed}",
                opt.snr
            );
            assert!(
                rel(via_env, closed) < 1e-9,
                "M={m}: env {via_env} vs {closed}"
            );
            // w* is unit norm and the IRS phases are unit modulus.
            assert!((opt.w.norm() - 1.0).abs() < 1e-12);
            assert!(opt.phi.iter().all(|p| (p.norm() - 1.0).abs() < 1e-12));
        }
    }
}

fn random_unit(rng: &mut ChaCha8Rng, n: usize) -> CVec {
    let v = draw_cn(rng, n);
    let norm = v.norm();
    v.map(|x| x / norm)
}

#[test]
fn no_random_phases_and_combiner_beat_the_closed_form() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for m in [1, 16, 128] {
        let base = env_with(m);
        for _ in 0..20 {
            let link = random_link(&mut rng, &base);
            let mut env = base.clone();
            env.gamma2 = balanced_gamma2(&base, &link) * rng.random_range(0.1..10.0);
            let (ia, aa) = (random_axis(&mut rng), random_axis(&mut rng));
            let ch = Channel::draw(&mut rng, &env, &link, ia, aa);
            let best = ch.optimum().snr;
            for _ in 0..100 {
                let phi = CVec::from_fn(m as usize, |_, _| {
                    Complex::from_polar(1.0, rng.random_range(0.0..std::f64::consts::TAU))
                });
                let w = random_unit(&mut rng, env.n);
                assert!(ch.snr(&phi, &w) <= best * (1.0 + 1e-12));
                // Even the best combiner for random phases does not beat it.
                assert!(ch.snr(&phi, &ch.w_for(&phi)) <= best * (1.0 + 1e-12));
            }
            // Nor do small perturbations of the optimum (it is a local maximum, too).
            let opt = ch.optimum();
            for _ in 0..50 {
                let phi = opt
                    .phi
                    .map(|p| p * Complex::from_polar(1.0, rng.random_range(-0.05..0.05)));
                assert!(ch.snr(&phi, &ch.w_for(&phi)) <= best * (1.0 + 1e-12));
                let alpha = opt.alpha + rng.random_range(-0.1..0.1);
                assert!(ch.with_alpha(alpha).snr <= best * (1.0 + 1e-12));
            }
        }
    }
}

#[test]
fn paper_literal_alpha_loses_snr_erratum_5() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let base = env_with(64);
    let mut worst_loss: f64 = 0.0;
    let mut mean_loss = 0.0;
    let trials = 300;
    for _ in 0..trials {
        let link = random_link(&mut rng, &base);
        let mut env = base.clone();
        env.gamma2 = balanced_gamma2(&base, &link);
        let (ia, aa) = (random_axis(&mut rng), random_axis(&mut rng));
        let ch = Channel::draw(&mut rng, &env, &link, ia, aa);
        let opt = ch.optimum().snr;
        let lit = ch.with_alpha(ch.alpha_paper_literal()).snr;
        assert!(lit <= opt * (1.0 + 1e-12));
        let loss = 1.0 - lit / opt;
        worst_loss = worst_loss.max(loss);
        mean_loss += loss / trials as f64;
    }
    // With balanced terms a misaligned cross term can cancel most of the SNR: with this seed
    // the literal form loses 73% at worst and 14% on average (DESIGN §3.5 found up to 76%).
    assert!(worst_loss > 0.5, "worst loss {worst_loss}");
    assert!(mean_loss > 0.05, "mean loss {mean_loss}");

    // With a real b̃ (broadside AP array) the two forms coincide: why the erratum is easy to miss.
    let link = base.link(Vec2::new(20.0, 12.0));
    let mut env = base.clone();
    env.gamma2 = balanced_gamma2(&base, &link);
    let ch = Channel::draw(&mut rng, &env, &link, Vec3::x(), Vec3::x());
    assert!(ch.b.iter().all(|x| x.im.abs() < 1e-12));
    assert!(
        rel(
            ch.with_alpha(ch.alpha_paper_literal()).snr,
            ch.optimum().snr
        ) < 1e-12
    );
}

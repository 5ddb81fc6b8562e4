//! The exact radio map: every cell agrees with [`RadioEnv`] evaluated at its centre.
use irsbot::internals::geometry::Vec2;
use irsbot::internals::radio::{LosClass, RadioEnv};
use irsbot::internals::radiomap::build_exact;
use irsbot::internals::world::World;

fn paper_at(resolution: f64) -> World {
    let text = std::fs::read_to_string("worlds/paper.toml").expect("paper world");
    let text = text.replace(
        "resolution_m = 0.1",
        &format!("resolution_m = {resolution}"),
    );
    World::from_str_named(&text, std::path::Path::new("worlds/paper.toml")).expect("valid")
}

#[test]
fn exact_map_matches_radio_env_at_every_cell() {
    let w = paper_at(0.1);
    let env = RadioEnv::new(&w);
    let map = build_exact(&w);
    assert_eq!((map.nx, map.ny), (500, 300));
    for i in 0..map.len() {
        let q = map.cell_center(i);
        let l = env.link(q);
        assert_eq!(map.class[i], LosClass::of(l.los), "cell {i} at {q:?}");
        assert_eq!(map.snr_mean[i].to_bits(), env.mean_snr(&l).to_bits());
        assert_eq!(map.distances_m[i], (l.d_i_m, l.d_a_m));
        let free = w.obstacles.iter().all(|o| o.quad_form(q) >= 1.0);
        assert_eq!(map.free[i], free);
    }
    // All four classes occur in the paper layout.
    for c in LosClass::ALL {
        assert!(map.class.contains(&c), "{c:?} missing");
    }
    assert_eq!(map.index_of(Vec2::new(0.05, 0.05)), Some(0));
    assert_eq!(map.index_of(Vec2::new(0.15, 0.15)), Some(501));
}

#[test]
fn db_fit_of_paper_map_is_unbiased_and_bounded() {
    // In the dB domain, scaling (A, B, C) by one factor shifts every residual by the same
    // amount, so at the least-squares optimum the mean residual is zero.
    let w = paper_at(0.25);
    let map = build_exact(&w);
    let r = irsbot::internals::fit::fit_map(&w, &map, irsbot::internals::world::FitDomain::Db);
    assert_eq!(r.cells, map.free.iter().filter(|f| **f).count());
    assert!(r.mean_db.abs() < 1e-6, "mean {}", r.mean_db);
    assert!(r.rms_db > 0.0 && r.rms_db.is_finite());
    // The reported RMS is the model's RMS against the map, and the fit is a minimum: no step
    // of any parameter (1% of Â, B̂, Ĉ; 0.01 of ν̂, μ̂, inside their box [0, 10]) lowers it.
    let rms = |m: &irsbot::internals::rate_model::SnrModel| {
        let (mut s, mut n) = (0.0, 0usize);
        for i in (0..map.len()).filter(|&i| map.free[i]) {
            let (di, da) = map.distances_m[i];
            let e = 10.0 * m.snr(di, da).log10() - 10.0 * map.snr_mean[i].log10();
            s += e * e;
            n += 1;
        }
        (s / n as f64).sqrt()
    };
    let m = r.model;
    assert!((rms(&m) - r.rms_db).abs() < 1e-9 * r.rms_db.max(1.0));
    let mut steps = Vec::new();
    for f in [0.99, 1.01] {
        steps.push(irsbot::internals::rate_model::SnrModel { a: m.a * f, ..m });
        steps.push(irsbot::internals::rate_model::SnrModel { b: m.b * f, ..m });
        steps.push(irsbot::internals::rate_model::SnrModel { c: m.c * f, ..m });
    }
    for d in [-0.01, 0.01] {
        if (0.0..=10.0).contains(&(m.nu + d)) {
            steps.push(irsbot::internals::rate_model::SnrModel { nu: m.nu + d, ..m });
        }
        if (0.0..=10.0).contains(&(m.mu + d)) {
            steps.push(irsbot::internals::rate_model::SnrModel { mu: m.mu + d, ..m });
        }
    }
    for s in &steps {
        assert!(
            rms(s) >= r.rms_db - 1e-9,
            "{s:?} has RMS {} < {}",
            rms(s),
            r.rms_db
        );
    }
    // The linear fit minimises relative residuals; its dB error is no smaller.
    let l = irsbot::internals::fit::fit_map(&w, &map, irsbot::internals::world::FitDomain::Linear);
    assert!(l.rms_db >= r.rms_db - 1e-9);
    assert!(r.rms_rel >= l.rms_rel - 1e-9);
}

mod fast_los {
    use irsbot::internals::geometry::{line_of_sight, EllipticCylinder, Vec2, Vec3};
    use irsbot::internals::radiomap::FastLos;
    use proptest::prelude::*;

    fn obstacle() -> impl Strategy<Value = EllipticCylinder> {
        (
            0.0..20.0f64,
            0.0..20.0f64,
            0.2..4.0f64,
            0.2..4.0f64,
            -3.2..3.2f64,
            0.1..4.0f64,
        )
            .prop_map(|(x, y, a, b, yaw, h)| EllipticCylinder::new(Vec2::new(x, y), [a, b], yaw, h))
    }

    fn point() -> impl Strategy<Value = Vec3> {
        (-1.0..21.0f64, -1.0..21.0f64, 0.0..5.0f64).prop_map(|(x, y, z)| Vec3::new(x, y, z))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        /// The prefiltered test gives exactly the answer of the plain test.
        #[test]
        fn fast_los_equals_line_of_sight(
            obs in prop::collection::vec(obstacle(), 0..8),
            a in point(),
            b in point(),
            axis_aligned in any::<bool>(),
        ) {
            // Axis-aligned and vertical segments exercise the slab test's degenerate branches.
            let b = if axis_aligned { Vec3::new(a.x, b.y, b.z) } else { b };
            let fast = FastLos::new(&obs);
            prop_assert_eq!(fast.clear(a, b), line_of_sight(&obs, a, b));
            let up = Vec3::new(a.x, a.y, a.z + 1.0);
            prop_assert_eq!(fast.clear(a, up), line_of_sight(&obs, a, up));
        }
    }
}

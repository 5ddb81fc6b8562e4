//! `world::units`, the dB/dBm conversions at the edge: known values, round trips and the
//! algebra (a sum of dB is a product of ratios; +30 dB turns dBm into dBW).
//!
//! Tolerances: x ↦ 10^(x/10) rounds x/10 (relative error ≤ ε = 2⁻⁵³), which the exponential
//! turns into a relative error ≤ ln 10·|x/10|·ε of the ratio, plus a few ulps of `powf`; going
//! back through 10·log10 adds 10·log10(1 + δ) ≈ 4.35·δ and the ulps of the logarithm. So a
//! round trip x → ratio → dB is within (ln 10·|x| + 64)·ε of x, and a ratio r → dB → ratio
//! within (ln 10·|10·log10 r|/10 + 64)·ε relative.

use irsbot::internals::world::units::{db_to_linear, dbm_to_w, linear_to_db};
use proptest::prelude::*;

const EPS: f64 = f64::EPSILON;

fn close_rel(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs()
}

#[test]
fn known_values() {
    // 30 dBm = 1 W, 0 dBm = 1 mW, −30 dBm = 1 µW, 20 dBm = 100 mW.
    assert!(close_rel(dbm_to_w(30.0), 1.0, 4.0 * EPS));
    assert!(close_rel(dbm_to_w(0.0), 1e-3, 4.0 * EPS));
    assert!(close_rel(dbm_to_w(-30.0), 1e-6, 8.0 * EPS));
    assert!(close_rel(dbm_to_w(20.0), 0.1, 4.0 * EPS));
    // Whole decades are exact ratios; 3 dB is the (not exact) doubling: 10·log10 2 =
    // 3.0102999566398120 dB.
    assert_eq!(db_to_linear(0.0), 1.0);
    assert!(close_rel(db_to_linear(10.0), 10.0, 4.0 * EPS));
    assert!(close_rel(db_to_linear(-10.0), 0.1, 4.0 * EPS));
    assert!(close_rel(db_to_linear(60.0), 1e6, 8.0 * EPS));
    assert!(close_rel(
        db_to_linear(3.0),
        1.995_262_314_968_879_6,
        4.0 * EPS
    ));
    assert!((linear_to_db(2.0) - 3.010_299_956_639_812).abs() <= 8.0 * EPS * 3.0);
    assert_eq!(linear_to_db(1.0), 0.0);
    assert!(close_rel(linear_to_db(1e-3), -30.0, 4.0 * EPS));
    // The edges: no power is −∞ dB, a negative ratio has no dB value.
    assert_eq!(linear_to_db(0.0), f64::NEG_INFINITY);
    assert!(linear_to_db(-1.0).is_nan());
    assert_eq!(db_to_linear(f64::NEG_INFINITY), 0.0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// dB → ratio → dB is the identity, within (ln 10·|x| + 64)·ε.
    #[test]
    fn db_round_trip(x in -300.0f64..300.0) {
        let back = linear_to_db(db_to_linear(x));
        let tol = (std::f64::consts::LN_10 * x.abs() + 64.0) * EPS;
        prop_assert!((back - x).abs() <= tol, "{x} → {back}");
    }

    /// ratio → dB → ratio is the identity, relative (ln 10·|dB|/10 + 64)·ε.
    #[test]
    fn ratio_round_trip(e in -30.0f64..30.0, m in 1.0f64..10.0) {
        let r = m * 10f64.powf(e);
        let db = linear_to_db(r);
        let tol = (std::f64::consts::LN_10 * db.abs() / 10.0 + 64.0) * EPS;
        prop_assert!(close_rel(db_to_linear(db), r, tol), "{r} → {db} dB");
    }

    /// Adding dB multiplies ratios: 10^((a+b)/10) = 10^(a/10)·10^(b/10).
    #[test]
    fn a_sum_of_db_is_a_product(a in -150.0f64..150.0, b in -150.0f64..150.0) {
        let tol = (std::f64::consts::LN_10 * (a.abs() + b.abs()) / 10.0 + 64.0) * EPS;
        prop_assert!(close_rel(db_to_linear(a + b), db_to_linear(a) * db_to_linear(b), tol));
    }

    /// dBm is dB above a milliwatt: P(x dBm) = 10^(x/10) mW, and x + 30 dBm is x dBW.
    #[test]
    fn dbm_is_db_above_a_milliwatt(x in -150.0f64..150.0) {
        let tol = (std::f64::consts::LN_10 * (x.abs() + 30.0) / 10.0 + 64.0) * EPS;
        prop_assert!(close_rel(dbm_to_w(x), 1e-3 * db_to_linear(x), 4.0 * EPS));
        prop_assert!(close_rel(dbm_to_w(x + 30.0), db_to_linear(x), tol));
        let back = linear_to_db(dbm_to_w(x) * 1e3);
        prop_assert!((back - x).abs() <= (std::f64::consts::LN_10 * x.abs() + 64.0) * EPS, "{x} dBm → {back}");
    }

    /// More dB is more power (1e-9 dB apart is far above the rounding).
    #[test]
    fn monotone(a in -300.0f64..300.0, d in 1e-9f64..100.0) {
        prop_assert!(db_to_linear(a + d) > db_to_linear(a));
        prop_assert!(dbm_to_w(a + d) > dbm_to_w(a));
    }
}

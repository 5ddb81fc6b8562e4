//! ln(1 + x) over a slice, for the loops over the planner's fading pool: B·log2(1 + SNR) of
//! each of the pool's 1 024 draws at every sample of a path was a fifth of the README plan's
//! CPU time (perf, issue 21), libm's `log1p` one opaque call per element.
//!
//! [`ln_1p_into`] is fdlibm's `log1p` (the algorithm glibc's double `log1p` is built from:
//! x = 2^k·(1 + f) with √2/2 ≤ 1 + f < √2, ln(1 + f) = 2·atanh(f/(2 + f)) by a degree-14
//! minimax polynomial in s = f/(2 + f), k·ln 2 in two parts, and the rounding of 1 + x put
//! back as c/u) written without branches, so that the compiler vectorises it: the exponent and
//! the halving at √2 are taken with float compares and bit masks, and its two paths (f = x
//! below √2 − 1, else the reduction of u = 1 + x) are both computed and one selected. fdlibm
//! bounds its error below 1 ulp; the tests hold every result within 2 ulp of `f64::ln_1p`
//! (which is within 1 ulp of the truth) and, on 10⁶ log-spaced points of the planner's range
//! (10⁻⁶..10⁴), within 1 ulp. Measured there against glibc 2.36's `log1p` (its FMA build, on
//! this machine): 999 818 of the 10⁶ results have the same bits, the others differ by 1 ulp.
//!
//! Results for positive arguments do not depend on the machine: the AVX2 build of the loop
//! (chosen at run time) uses separate multiplies and adds, as the baseline one does, so both
//! give the same bits (a test checks it). Arguments outside (0, ∞) (0, negatives, infinities,
//! NaN; the planner passes none) take `f64::ln_1p`, libm's.

/// fdlibm's ln 2 split: the high part's low 21 bits are zero, so k·LN2_HI is exact for every
/// exponent k.
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
/// ln 2 − LN2_HI.
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
/// fdlibm's Lp1..Lp7, the coefficients of R(z) in z = s² (its hex values).
const LP: [f64; 7] = [
    f64::from_bits(0x3fe5_5555_5555_5593),
    f64::from_bits(0x3fd9_9999_9997_fa04),
    f64::from_bits(0x3fd2_4924_9422_9359),
    f64::from_bits(0x3fcc_71c5_1d8e_78af),
    f64::from_bits(0x3fc7_4664_96cb_03de),
    f64::from_bits(0x3fc3_9a09_d078_c69f),
    f64::from_bits(0x3fc2_f112_df3e_5244),
];
/// Below this x (fdlibm's high word 0x3FDA827A, ≈ √2 − 1), f = x and k = 0.
const SMALL: f64 = f64::from_bits(0x3fda_827a_0000_0000);
/// fdlibm's halving threshold of the reduced 1 + f ∈ [1, 2): high word 0x3FF6A09E, ≈ √2.
const SQRT2_CUT: f64 = f64::from_bits(0x3ff6_a09e_0000_0000);
/// Exponent and mantissa masks of an f64.
const MANTISSA: u64 = 0x000f_ffff_ffff_ffff;
const ONE_BITS: u64 = 0x3ff0_0000_0000_0000;
/// 2^52 as bits: (e | TWO52_BITS) − 2^52 is the small integer e as an f64.
const TWO52_BITS: u64 = 0x4330_0000_0000_0000;
const TWO52: f64 = 4_503_599_627_370_496.0;

/// ln(1 + x) for 0 < x < ∞, without branches (see the module docs).
#[inline(always)]
fn ln_1p_positive(x: f64) -> f64 {
    // The reduction of u = 1 + x: u = 2^e·m, m ∈ [1, 2), halved above √2 (k = e + 1).
    let u = 1.0 + x;
    let bits = u.to_bits();
    let e = f64::from_bits((bits >> 52) | TWO52_BITS) - (TWO52 + 1023.0);
    // The rounding of 1 + x, as fdlibm takes it (on each side of u = 2).
    let c = if u >= 2.0 {
        1.0 - (u - x)
    } else {
        x - (u - 1.0)
    } / u;
    let m = f64::from_bits((bits & MANTISSA) | ONE_BITS);
    let halve = m >= SQRT2_CUT;
    let f_big = if halve { 0.5 * m } else { m } - 1.0;
    let k_big = if halve { e + 1.0 } else { e };
    // Below √2 − 1, fdlibm takes f = x itself (k = 0, no rounding to correct).
    let small = x < SMALL;
    let f = if small { x } else { f_big };
    let k = if small { 0.0 } else { k_big };
    let c = if small { 0.0 } else { c };
    let hfsq = 0.5 * f * f;
    let s = f / (2.0 + f);
    let z = s * s;
    let r = z
        * (LP[0] + z * (LP[1] + z * (LP[2] + z * (LP[3] + z * (LP[4] + z * (LP[5] + z * LP[6]))))));
    // fdlibm's k ≠ 0 form; at k = 0, c = 0 it is its k = 0 form f − (hfsq − s·(hfsq + R)) bit
    // for bit (negation is exact and rounding symmetric).
    k * LN2_HI - ((hfsq - (s * (hfsq + r) + (k * LN2_LO + c))) - f)
}

/// The branch-free loop over a slice; every x outside (0, ∞) is redone by
/// [`fix_outside_domain`].
#[inline(always)]
fn ln_1p_loop(xs: &[f64], out: &mut [f64]) {
    for (o, &x) in out.iter_mut().zip(xs) {
        *o = ln_1p_positive(x);
    }
}

/// The loop compiled for AVX2 (four lanes instead of SSE2's two); no FMA, so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn ln_1p_loop_avx2(xs: &[f64], out: &mut [f64]) {
    ln_1p_loop(xs, out);
}

/// `f64::ln_1p` for the arguments outside (0, ∞): 0 (±0 kept), (−1, 0), −1, below −1, ∞, NaN.
fn fix_outside_domain(xs: &[f64], out: &mut [f64]) {
    // A branch-free scan first, in float compares that vectorise (x·0 = 0 only for finite
    // x; written as a range test of the bits the compiler would scalarise it); the planner's
    // arguments are all inside.
    let inside = |x: f64| (x > 0.0) & (x * 0.0 == 0.0);
    let outside = |x: f64| !inside(x);
    if xs.iter().fold(true, |all, &x| all & inside(x)) {
        return;
    }
    for (o, &x) in out.iter_mut().zip(xs) {
        if outside(x) {
            *o = x.ln_1p();
        }
    }
}

/// `out[i] = ln(1 + xs[i])` for every i, within 2 ulp of `f64::ln_1p` (see the module docs);
/// for positive arguments the same bits on every x86-64 machine.
///
/// # Panics
/// If the slices differ in length.
pub fn ln_1p_into(xs: &[f64], out: &mut [f64]) {
    assert_eq!(
        xs.len(),
        out.len(),
        "ln_1p_into: slices of different lengths"
    );
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            unsafe { ln_1p_loop_avx2(xs, out) };
            fix_outside_domain(xs, out);
            return;
        }
    }
    ln_1p_loop(xs, out);
    fix_outside_domain(xs, out);
}

/// The baseline (non-AVX2) loop with its fix-up, for the test that both builds agree.
#[cfg(test)]
fn ln_1p_into_baseline(xs: &[f64], out: &mut [f64]) {
    ln_1p_loop(xs, out);
    fix_outside_domain(xs, out);
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Distance in ulps between two finite doubles of the same sign.
    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    fn one(x: f64) -> f64 {
        let mut o = [0.0];
        ln_1p_into(&[x], &mut o);
        o[0]
    }

    /// fdlibm's bound is < 1 ulp and libm's is too, so two correct results differ by ≤ 1
    /// ulp; 2 leaves room for libm's own worst cases.
    const MAX_ULPS: u64 = 2;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4096))]
        #[test]
        fn within_two_ulp_of_libm_over_the_whole_range(e in -1074.0f64..1023.0, t in 0.0f64..1.0) {
            // Log-uniform over (0, 2^1023·2): every binade is tried.
            let x = (1.0 + t) * e.exp2();
            prop_assume!(x > 0.0 && x.is_finite());
            let (got, want) = (one(x), x.ln_1p());
            prop_assert!(ulps(got, want) <= MAX_ULPS, "x = {x:e}: {got:e} vs libm {want:e}");
        }

        #[test]
        fn within_two_ulp_where_the_planner_calls_it(x in 0.0f64..1e4) {
            // SNRs of the pool's draws: from deep NLOS fades to a strong LOS path.
            let (got, want) = (one(x), x.ln_1p());
            prop_assert!(ulps(got, want) <= MAX_ULPS, "x = {x:e}: {got:e} vs libm {want:e}");
        }
    }

    #[test]
    fn the_branch_points_and_the_edges_of_the_domain() {
        // Each side of fdlibm's switches (x = √2 − 1, u = √2·2^k, u = 2), powers of two (f = 0,
        // the k·ln 2 part alone), the tiny and the huge.
        let mut xs = vec![
            SMALL,
            SMALL.next_down(),
            SMALL.next_up(),
            1.0,
            1.0f64.next_down(),
            3.0,
            SQRT2_CUT - 1.0,
            SQRT2_CUT * 2.0 - 1.0,
            f64::MIN_POSITIVE,
            5e-324,
            1e-300,
            1e-20,
            1e300,
            f64::MAX,
            2f64.powi(52),
            2f64.powi(53),
            2f64.powi(54) + 2.0,
        ];
        xs.extend((1..60).map(|k| 2f64.powi(k) - 1.0));
        for x in xs {
            let (got, want) = (one(x), x.ln_1p());
            assert!(
                ulps(got, want) <= MAX_ULPS,
                "x = {x:e}: {got:e} vs {want:e}"
            );
        }
        for x in [
            0.0,
            -0.0,
            -0.5,
            -1.0,
            -2.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            assert_eq!(one(x).to_bits(), x.ln_1p().to_bits(), "x = {x}");
        }
        assert!(one(f64::NAN).is_nan());
    }

    #[test]
    fn the_vector_builds_give_the_same_bits() {
        let xs: Vec<f64> = (0..4099)
            .map(|i| (i as f64 * 0.37).exp2() * 1e-6 + i as f64)
            .collect();
        let (mut a, mut b) = (vec![0.0; xs.len()], vec![0.0; xs.len()]);
        ln_1p_into(&xs, &mut a);
        ln_1p_into_baseline(&xs, &mut b);
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    }

    #[test]
    fn the_largest_difference_from_libm_is_at_most_one_ulp_on_a_dense_sweep() {
        // A measurement, asserted at fdlibm's bound: 10^6 log-spaced points over the planner's
        // range of SNRs.
        let xs: Vec<f64> = (0..1_000_000)
            .map(|i| 1e-6 * (i as f64 * 2.3e-5).exp())
            .collect();
        let mut out = vec![0.0; xs.len()];
        ln_1p_into(&xs, &mut out);
        let worst = xs
            .iter()
            .zip(&out)
            .map(|(x, o)| ulps(*o, x.ln_1p()))
            .max()
            .unwrap();
        assert!(worst <= 1, "largest difference {worst} ulp");
    }
}

//! Statistics of a success probability, with no knowledge of what succeeded: the exact
//! binomial tail, the standard normal cdf and quantile, and the one-sided lower confidence
//! bounds of a success probability that DESIGN §8 asks of every success fraction:
//! [`wilson_lower_bound`] (approximate) and [`clopper_pearson_lower_bound`] (exact,
//! conservative).
//!
//! DESIGN §8's figures are Clopper–Pearson's: with all n trials successes the one-sided 95%
//! bound is 0.05^(1/n), 0.741 at 10/10, and 59/59 are the fewest that reach 0.95 (0.9505).
//! Wilson's bound there is n/(n + z²): 0.787 at 10/10, 0.95 from 52/52 on.

use std::fmt;

use serde::{Deserialize, Serialize};

/// A probability strictly between 0 and 1: the confidence P of a QoS target (the fraction of
/// episodes that must meet r_min), or the P′ a chance constraint is set to. Every layer that
/// takes a confidence takes this type, so a bad one cannot be built: [`Confidence::new`]
/// refuses 0, 1, values outside them and NaN, and so does deserialising. It prints and
/// serialises as its number. (What a P becomes in the planner, P′, is
/// [`Confidence::verified`] for a verified plan and [`Confidence::for_resolves`] for the
/// re-solves of an episode, in [`qos`](crate::internals::qos).)
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize)]
#[serde(try_from = "f64", into = "f64")]
pub struct Confidence(f64);

/// A value given as a [`Confidence`] that is not a probability strictly between 0 and 1.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("{0} is not a probability strictly between 0 and 1")]
pub struct ConfidenceError(pub f64);

impl Confidence {
    /// `p` if 0 < p < 1, else the error.
    pub fn new(p: f64) -> Result<Confidence, ConfidenceError> {
        if p > 0.0 && p < 1.0 {
            Ok(Confidence(p))
        } else {
            Err(ConfidenceError(p))
        }
    }

    /// The probability, in (0, 1).
    pub fn get(self) -> f64 {
        self.0
    }
}

impl TryFrom<f64> for Confidence {
    type Error = ConfidenceError;

    fn try_from(p: f64) -> Result<Confidence, ConfidenceError> {
        Confidence::new(p)
    }
}

impl From<Confidence> for f64 {
    fn from(c: Confidence) -> f64 {
        c.0
    }
}

impl fmt::Display for Confidence {
    /// The number, as `f64` prints it (precision and width honoured).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.0, f)
    }
}

/// P(X ≥ k) for X ~ Binomial(n, p), exactly: the pmf summed in log space (ln pmf by the ratio
/// of consecutive terms from ln pmf(0) = n·ln(1 − p)), so no term underflows before it is
/// compared with the largest. 1 for k = 0, 0 for k > n.
pub fn binomial_tail(n: usize, k: usize, p: f64) -> f64 {
    if k == 0 {
        return 1.0;
    }
    if k > n || p <= 0.0 {
        return 0.0;
    }
    if p >= 1.0 {
        return 1.0;
    }
    let (lp, lq) = (p.ln(), (1.0 - p).ln());
    let mut ln_pmf = Vec::with_capacity(n + 1);
    let mut cur = n as f64 * lq;
    ln_pmf.push(cur);
    for j in 1..=n {
        cur += ((n - j + 1) as f64 / j as f64).ln() + lp - lq;
        ln_pmf.push(cur);
    }
    let top = ln_pmf.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let total: f64 = ln_pmf.iter().map(|l| (l - top).exp()).sum();
    let tail: f64 = ln_pmf[k..].iter().map(|l| (l - top).exp()).sum();
    (tail / total).clamp(0.0, 1.0)
}

/// Φ(z), the standard normal distribution function, as the inverse of [`normal_quantile`]
/// (bisection on p to the last bit: as accurate as the quantile, 1.15·10⁻⁹ relative).
/// Φ(−∞) = 0, Φ(+∞) = 1, NaN for NaN.
pub fn normal_cdf(z: f64) -> f64 {
    if z.is_nan() {
        return f64::NAN;
    }
    if z.is_infinite() {
        return if z > 0.0 { 1.0 } else { 0.0 };
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if !(mid > lo && mid < hi) {
            break;
        }
        if normal_quantile(mid) < z {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Φ⁻¹(p), the standard normal quantile, by Acklam's rational approximation (P. J. Acklam,
/// "An algorithm for computing the inverse normal cumulative distribution function", 2003):
/// a rational function in p − ½ on the centre [0.02425, 0.97575] and in √(−2 ln p) on the
/// tails, relative error below 1.15·10⁻⁹ on (0, 1). Φ⁻¹(0) = −∞, Φ⁻¹(1) = +∞, NaN outside
/// [0, 1].
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: f64 = 0.02425;
    if p.is_nan() || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p == 0.0 {
        return f64::NEG_INFINITY;
    }
    if p == 1.0 {
        return f64::INFINITY;
    }
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < P_LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - P_LOW {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// The arguments' check shared by the bounds: panics on `successes > n` or a `confidence`
/// outside (0, 1); true when the bound is 0 (no trial or no success).
fn trivial_bound(successes: usize, n: usize, confidence: f64) -> bool {
    assert!(successes <= n, "{successes} successes of {n} trials");
    assert!(
        confidence > 0.0 && confidence < 1.0,
        "confidence {confidence} is not in (0, 1)"
    );
    n == 0 || successes == 0
}

/// Wilson's one-sided lower confidence bound of a success probability from `successes` of
/// `n` trials: the smallest p with (p̂ − p)/√(p(1−p)/n) ≤ z, z = Φ⁻¹(`confidence`)
/// ([`normal_quantile`]; 1.6449 at 0.95):
/// (s + z²/2 − z·√(s(n−s)/n + z²/4)) / (n + z²). Approximate: its coverage can fall a little
/// below `confidence` (0.942 for n = 20, p = 0.5 at 95%). 0 when n = 0 or s = 0.
///
/// # Panics
/// If `successes > n` or `confidence` is not in (0, 1).
pub fn wilson_lower_bound(successes: usize, n: usize, confidence: f64) -> f64 {
    if trivial_bound(successes, n, confidence) {
        return 0.0;
    }
    let z = normal_quantile(confidence);
    let (s, n) = (successes as f64, n as f64);
    let z2 = z * z;
    let lower = (s + z2 / 2.0 - z * (s * (n - s) / n + z2 / 4.0).sqrt()) / (n + z2);
    lower.max(0.0)
}

/// The exact (Clopper–Pearson) one-sided lower confidence bound of a success probability
/// from `successes` of `n` trials: the p_L with P(X ≥ s | p_L) = α = 1 − `confidence`,
/// X ~ Binomial(n, p_L), i.e. the α-quantile of Beta(s, n − s + 1) (the binomial tail is
/// the regularized incomplete beta function, P(X ≥ s | p) = I_p(s, n − s + 1)). The tail is
/// summed in log space (O(n)) and p_L found by bisection to the last bit. α^(1/n) when
/// s = n; 0 when n = 0 or s = 0. Its coverage is at least `confidence` for every p.
///
/// # Panics
/// If `successes > n` or `confidence` is not in (0, 1).
pub fn clopper_pearson_lower_bound(successes: usize, n: usize, confidence: f64) -> f64 {
    if trivial_bound(successes, n, confidence) {
        return 0.0;
    }
    let alpha = 1.0 - confidence;
    if successes == n {
        return alpha.powf(1.0 / n as f64);
    }
    // ln C(n, k) for k = s..n.
    let mut ln_c = vec![0.0f64; n + 1];
    for k in 1..=n {
        ln_c[k] = ln_c[k - 1] + ((n - k + 1) as f64).ln() - (k as f64).ln();
    }
    // P(X ≥ s | p), increasing in p.
    let upper_tail = |p: f64| {
        let (lp, lq) = (p.ln(), (1.0 - p).ln());
        let terms: Vec<f64> = (successes..=n)
            .map(|k| ln_c[k] + k as f64 * lp + (n - k) as f64 * lq)
            .collect();
        let top = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        top.exp() * terms.iter().map(|t| (t - top).exp()).sum::<f64>()
    };
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    loop {
        let mid = 0.5 * (lo + hi);
        if !(mid > lo && mid < hi) {
            return lo;
        }
        if upper_tail(mid) < alpha {
            lo = mid;
        } else {
            hi = mid;
        }
    }
}

/// The fewest trials n whose best outcome, n successes of n, has a one-sided
/// [`clopper_pearson_lower_bound`] at `confidence` of at least `p`: that bound is α^(1/n),
/// α = 1 − `confidence`, so n is the smallest integer ≥ ln α / ln p (0.05^(1/n) ≥ 0.95 from
/// n = 59 on; 1000 trials certify no p above 0.05^(1/1000) = 0.997009). Computed in closed
/// form and checked against the bound itself, so the two never disagree by a rounding.
///
/// # Panics
/// If `p` or `confidence` is not in (0, 1).
pub fn clopper_pearson_trials_needed(p: f64, confidence: f64) -> u64 {
    assert!(p > 0.0 && p < 1.0, "probability {p} is not in (0, 1)");
    assert!(
        confidence > 0.0 && confidence < 1.0,
        "confidence {confidence} is not in (0, 1)"
    );
    let alpha = 1.0 - confidence;
    let reaches = |n: u64| alpha.powf(1.0 / n as f64) >= p;
    let mut n = ((alpha.ln() / p.ln()).ceil() as u64).max(1);
    while n > 1 && reaches(n - 1) {
        n -= 1;
    }
    while !reaches(n) {
        n += 1;
    }
    n
}

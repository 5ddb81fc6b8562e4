//! The DP's neighbour max over a node's list: the one formula of its candidates, and their
//! max on four accumulators (AVX2 gathers where the CPU has them).

/// The value of reaching a node from `u` along an edge of length `l`: prev\[u\] − (a·l + b)·l
/// (the one formula of the DP's forward pass and of its walk's recovery).
#[inline(always)]
pub(super) fn candidate(prev: &[f64], u: u32, l: f32, a: f64, b: f64) -> f64 {
    let l = f64::from(l);
    prev[u as usize] - (a * l + b) * l
}

/// max over a neighbour list of [`candidate`] (−∞ for none), on four independent
/// accumulators: the max is exact, so the order does not change the value (only the sign of
/// a zero maximum could differ from a fold in list order). The AVX2 build (chosen at run time)
/// gathers four neighbours at a time; it has no FMA, so its candidates and max are the
/// baseline build's bit for bit.
#[inline(always)]
pub(super) fn max_candidate(prev: &[f64], adj: &[u32], len: &[f32], a: f64, b: f64) -> f64 {
    debug_assert_eq!(adj.len(), len.len(), "a neighbour list and its lengths");
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { max_candidate_avx2(prev, adj, len, a, b) };
        }
    }
    max_candidate_lanes(prev, adj, len, a, b)
}

/// [`max_candidate_lanes`] in AVX2: the four accumulators are the four lanes of one register,
/// each chunk of four neighbours gathered at once, the tail and the reduction as there. Each
/// lane's candidate is [`candidate`]'s arithmetic (a multiply, an add, a multiply and a
/// subtract, no FMA) and `_mm256_max_pd(c, acc)` is `mx(acc, c)` (c if c > acc, else acc,
/// NaN included), so the value is the baseline's bit for bit.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn max_candidate_avx2(prev: &[f64], adj: &[u32], len: &[f32], a: f64, b: f64) -> f64 {
    use std::arch::x86_64::{
        _mm256_add_pd, _mm256_cvtps_pd, _mm256_i32gather_pd, _mm256_max_pd, _mm256_mul_pd,
        _mm256_set1_pd, _mm256_storeu_pd, _mm256_sub_pd, _mm_loadu_ps, _mm_loadu_si128,
        _mm_min_epu32, _mm_set1_epi32,
    };
    // The gather takes i32 indices: clamped to the last entry of `prev` (no node is beyond
    // it, so none changes; the clamp keeps every read in bounds whatever the lists hold).
    let Some(last) = prev.len().checked_sub(1) else {
        return f64::NEG_INFINITY;
    };
    let Ok(last) = i32::try_from(last) else {
        return max_candidate_lanes(prev, adj, len, a, b);
    };
    let n4 = adj.len().min(len.len()) / 4 * 4;
    let (va, vb) = (_mm256_set1_pd(a), _mm256_set1_pd(b));
    let vlast = _mm_set1_epi32(last);
    let mut acc = _mm256_set1_pd(f64::NEG_INFINITY);
    for i in (0..n4).step_by(4) {
        // SAFETY: i + 4 ≤ n4 ≤ both lengths, so the two unaligned loads of four 32-bit
        // values are in bounds; the gathered indices are at most `last` (unsigned min), so
        // every read of `prev` is in bounds.
        let c = unsafe {
            let idx = _mm_min_epu32(_mm_loadu_si128(adj.as_ptr().add(i).cast()), vlast);
            let p = _mm256_i32gather_pd::<8>(prev.as_ptr(), idx);
            let l = _mm256_cvtps_pd(_mm_loadu_ps(len.as_ptr().add(i)));
            _mm256_sub_pd(p, _mm256_mul_pd(_mm256_add_pd(_mm256_mul_pd(va, l), vb), l))
        };
        acc = _mm256_max_pd(c, acc);
    }
    let mut lanes = [0.0; 4];
    // SAFETY: `lanes` holds four f64.
    unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), acc) };
    let mx = |x: f64, y: f64| if y > x { y } else { x };
    let at = |u: u32, l: f32| {
        let l = f64::from(l);
        prev[(u as usize).min(last as usize)] - (a * l + b) * l
    };
    for (&u, &l) in adj[n4..].iter().zip(&len[n4..]) {
        lanes[0] = mx(lanes[0], at(u, l));
    }
    mx(mx(lanes[0], lanes[1]), mx(lanes[2], lanes[3]))
}

/// [`max_candidate`]'s loop. Each index is clamped to `prev`'s last entry, which changes none
/// (every neighbour is a node: `TimeGraph::edges_of` reads its position before listing it) but
/// proves the reads in bounds, so the loop needs no bounds check and vectorises.
#[inline(always)]
fn max_candidate_lanes(prev: &[f64], adj: &[u32], len: &[f32], a: f64, b: f64) -> f64 {
    #[inline(always)]
    fn mx(x: f64, y: f64) -> f64 {
        if y > x {
            y
        } else {
            x
        }
    }
    let Some(last) = prev.len().checked_sub(1) else {
        return f64::NEG_INFINITY;
    };
    let at = |u: u32, l: f32| {
        let l = f64::from(l);
        prev[(u as usize).min(last)] - (a * l + b) * l
    };
    let mut acc = [f64::NEG_INFINITY; 4];
    let (a4, at_tail) = adj.split_at(adj.len() / 4 * 4);
    let (l4, lt) = len.split_at(a4.len());
    for (u, l) in a4.chunks_exact(4).zip(l4.chunks_exact(4)) {
        for i in 0..4 {
            acc[i] = mx(acc[i], at(u[i], l[i]));
        }
    }
    for (&u, &l) in at_tail.iter().zip(lt) {
        acc[0] = mx(acc[0], at(u, l));
    }
    mx(mx(acc[0], acc[1]), mx(acc[2], acc[3]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The definition: a left fold of `mx` over the candidates in list order.
    fn fold_candidates(prev: &[f64], adj: &[u32], len: &[f32], a: f64, b: f64) -> f64 {
        adj.iter()
            .zip(len)
            .fold(f64::NEG_INFINITY, |acc, (&u, &l)| {
                let c = candidate(prev, u, l, a, b);
                if c > acc {
                    c
                } else {
                    acc
                }
            })
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(2000))]
        /// The machine's build (AVX2 where it has it) and the baseline build of the
        /// neighbour max give the same bits, and the value of the fold in list order: over
        /// list lengths 0..41 (every tail), values with −∞ (unreached nodes) and edge lengths
        /// of the graph's range.
        #[test]
        fn the_neighbour_max_is_the_fold_bit_for_bit_in_every_build(
            prev in proptest::collection::vec(
                proptest::prop_oneof![proptest::strategy::Just(f64::NEG_INFINITY), -1e4f64..1e4], 1..300),
            picks in proptest::collection::vec((0usize..1000, 0.0f32..3.0), 0..41),
            a in 0.0f64..500.0,
            b in 0.0f64..50.0,
        ) {
            let adj: Vec<u32> = picks.iter().map(|&(u, _)| (u % prev.len()) as u32).collect();
            let len: Vec<f32> = picks.iter().map(|&(_, l)| l).collect();
            let lanes = max_candidate_lanes(&prev, &adj, &len, a, b);
            proptest::prop_assert_eq!(max_candidate(&prev, &adj, &len, a, b).to_bits(), lanes.to_bits());
            proptest::prop_assert_eq!(lanes, fold_candidates(&prev, &adj, &len, a, b));
        }
    }
}

//! The memo of a [`Chance`](super::Chance) pool's evaluations: see [`Memo`].

use crate::rate_model::SnrModel;

/// The z-free moments of the last [`MEMO_ENTRIES`] evaluations of a [`Chance`](super::Chance) pool, each
/// under the exact bits of its samples: the planner asks for the same path's G more than
/// once (the start search's feasibility test, then the start's rate; an iterate's check, then
/// the polish's or the raise's linearisation at it, the raise's at another P; the same plan in
/// every open-loop episode of a sweep), and each costs 1 024 logarithms a sample. A hit
/// returns what the evaluation would compute, bit for bit (the same function of the same
/// bits), so the memo changes only the time.
#[derive(Debug, Default)]
pub(super) struct Memo(std::sync::Mutex<MemoEntries>);

/// A [`Memo`]'s entries, oldest first: each key and its moments.
type MemoEntries = std::collections::VecDeque<(Vec<u64>, std::sync::Arc<Moments>)>;

/// Evaluations a [`Memo`] keeps (the oldest is dropped).
const MEMO_ENTRIES: usize = 8;

/// The most 64-bit words a [`Memo`] keeps, keys and gradients (16 MiB): at K = 3 000 an
/// evaluation with derivatives takes 3.6 MB, one at K = 30 000 36 MB, which is not kept.
const MEMO_MAX_WORDS: usize = 1 << 21;

/// Σ_b E S_b and Σ_b Var S_b of one set of samples and, when evaluated with derivatives,
/// ∂(Σ E S)/∂d and ∂(Σ Var S)/∂d per sample.
#[derive(Debug)]
pub(super) struct Moments {
    pub sum_mean: f64,
    pub sum_var: f64,
    pub grads: Option<Gradients>,
}

/// ∂(Σ E S)/∂(d_i, d_a) and ∂(Σ Var S)/∂(d_i, d_a) per sample, in sample order.
pub(super) type Gradients = (Vec<[f64; 2]>, Vec<[f64; 2]>);

/// The memo key of `samples`: every bit of every input of the evaluation.
pub(super) fn memo_key(samples: &[(usize, f64, &SnrModel, f64, f64)]) -> Vec<u64> {
    let mut key = Vec::with_capacity(samples.len() * 11);
    for &(b, w, m, di, da) in samples {
        // Destructured, so that a new field of the model cannot be left out of the key.
        let SnrModel {
            a,
            b: bm,
            c,
            nu,
            mu,
            snr_scale,
            bandwidth_hz,
        } = *m;
        key.extend([b as u64, w.to_bits(), di.to_bits(), da.to_bits()]);
        key.extend([a, bm, c, nu, mu, snr_scale, bandwidth_hz].map(f64::to_bits));
    }
    key
}

impl Memo {
    /// The moments kept under `key`, if any (with derivatives when `grads` asks for them).
    pub(super) fn get(&self, key: &[u64], grads: bool) -> Option<std::sync::Arc<Moments>> {
        let entries = self
            .0
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        entries
            .iter()
            .find(|(k, m)| k == key && (!grads || m.grads.is_some()))
            .map(|(_, m)| m.clone())
    }

    /// Keeps `moments` under `key`, in place of what it held for the same key, dropping the
    /// oldest entries to stay within [`MEMO_ENTRIES`] and [`MEMO_MAX_WORDS`] (an entry above
    /// the budget alone is not kept).
    pub(super) fn put(&self, key: Vec<u64>, moments: std::sync::Arc<Moments>) {
        fn words(k: &[u64], m: &Moments) -> usize {
            k.len() + m.grads.as_ref().map_or(0, |g| 2 * (g.0.len() + g.1.len()))
        }
        if words(&key, &moments) > MEMO_MAX_WORDS {
            return;
        }
        let mut entries = self
            .0
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        entries.retain(|(k, _)| *k != key);
        entries.push_back((key, moments));
        while entries.len() > MEMO_ENTRIES
            || entries.iter().map(|(k, m)| words(k, m)).sum::<usize>() > MEMO_MAX_WORDS
        {
            entries.pop_front();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::chance::Chance;

    fn model() -> SnrModel {
        SnrModel {
            a: 3e-3,
            b: 2e-3,
            c: 1e-3,
            nu: 2.2,
            mu: 2.0,
            snr_scale: 1e9,
            bandwidth_hz: 2e8,
        }
    }

    /// 40 samples in 5 blocks at distances 5..25 m.
    fn samples(m: &SnrModel) -> Vec<(usize, f64, &SnrModel, f64, f64)> {
        (0..40)
            .map(|i| {
                (
                    i / 8,
                    0.5 + 0.01 * i as f64,
                    m,
                    5.0 + 0.5 * i as f64,
                    25.0 - 0.4 * i as f64,
                )
            })
            .collect()
    }

    fn fresh(p: f64) -> Chance {
        Chance::new(p, 64, 4, 256, 7)
    }

    fn bits(r: &(f64, Vec<[f64; 2]>)) -> Vec<u64> {
        std::iter::once(r.0)
            .chain(r.1.iter().flatten().copied())
            .map(f64::to_bits)
            .collect()
    }

    /// The memo's one entry.
    fn only_entry(ch: &Chance) -> std::sync::Arc<Moments> {
        let entries = ch.memo.0.lock().unwrap();
        assert_eq!(entries.len(), 1);
        entries[0].1.clone()
    }

    fn kept(ch: &Chance) -> usize {
        ch.memo.0.lock().unwrap().len()
    }

    #[test]
    fn what_the_memo_returns_is_the_evaluation_bit_for_bit() {
        let m = model();
        let s = samples(&m);
        let ch = fresh(0.95);
        let first = ch.evaluate(&s);
        let stored = only_entry(&ch);
        let again = ch.evaluate(&s);
        // A hit leaves the entry as it was; a miss would have put a new one in its place.
        assert!(std::sync::Arc::ptr_eq(&stored, &only_entry(&ch)), "a hit");
        assert_eq!(bits(&first), bits(&again));
        assert_eq!(bits(&again), bits(&fresh(0.95).evaluate(&s)));
        // Moments from an evaluation with derivatives: G = mean − z·σ bit for bit.
        let (mean, sigma) = ch.moments(&s);
        assert!(std::sync::Arc::ptr_eq(&stored, &only_entry(&ch)), "a hit");
        let want = fresh(0.95).moments(&s);
        assert_eq!(
            (mean.to_bits(), sigma.to_bits()),
            (want.0.to_bits(), want.1.to_bits())
        );
        // Another confidence shares the pool's moments, with its own z.
        let at99 = ch.at_confidence(0.99);
        assert_eq!(bits(&at99.evaluate(&s)), bits(&fresh(0.99).evaluate(&s)));
        assert!(std::sync::Arc::ptr_eq(&stored, &only_entry(&ch)), "a hit");
    }

    #[test]
    fn moments_kept_without_derivatives_do_not_serve_an_evaluation() {
        let m = model();
        let s = samples(&m);
        let ch = fresh(0.95);
        let _ = ch.moments(&s);
        let r = ch.evaluate(&s);
        assert_eq!(bits(&r), bits(&fresh(0.95).evaluate(&s)));
        assert_eq!(
            kept(&ch),
            1,
            "the evaluation replaces the moments under the same key"
        );
    }

    #[test]
    fn a_sample_one_ulp_away_or_another_model_is_another_entry() {
        let m = model();
        let mut s = samples(&m);
        let ch = fresh(0.95);
        let _ = ch.evaluate(&s);
        s[17].3 = s[17].3.next_up();
        assert_eq!(bits(&ch.evaluate(&s)), bits(&fresh(0.95).evaluate(&s)));
        let other = SnrModel {
            nu: m.nu.next_up(),
            ..m
        };
        s[3].2 = &other;
        assert_eq!(bits(&ch.evaluate(&s)), bits(&fresh(0.95).evaluate(&s)));
        assert_eq!(kept(&ch), 3);
        // The oldest entry goes once MEMO_ENTRIES are kept.
        for i in 0..MEMO_ENTRIES {
            s[0].1 = 0.25 + i as f64;
            let _ = ch.moments(&s);
        }
        assert_eq!(kept(&ch), MEMO_ENTRIES);
    }

    #[test]
    fn the_memo_keeps_within_its_word_budget() {
        let memo = Memo::default();
        let moments = || {
            std::sync::Arc::new(Moments {
                sum_mean: 1.0,
                sum_var: 2.0,
                grads: None,
            })
        };
        memo.put(vec![7; MEMO_MAX_WORDS + 1], moments());
        assert!(
            memo.0.lock().unwrap().is_empty(),
            "an entry above the budget is not kept"
        );
        memo.put(vec![1; MEMO_MAX_WORDS / 2 + 1], moments());
        memo.put(vec![2; MEMO_MAX_WORDS / 2 + 1], moments());
        let kept = memo.0.lock().unwrap();
        assert_eq!(
            kept.len(),
            1,
            "the older of two entries over the budget together goes"
        );
        assert_eq!(kept[0].0[0], 2);
    }
}

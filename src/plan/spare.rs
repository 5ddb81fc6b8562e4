//! Work of the caller's that the multi-start planner runs on a core it would otherwise leave
//! idle ([`plan_with_spare`](super::plan_with_spare)).
//!
//! The Lagrangian and MR runs of [`Starts::Multi`](super::Starts::Multi) run on two threads and
//! end at different times: at K = 100 on the paper world MR's SCO ended some 50–70 ms after
//! the Lagrangian run and its polish (`Instant` probes), and until then one core has nothing
//! to do. The first run to
//! end hands the spare work its own final path ([`SpareCall::path`]), the path the plan will
//! have if that run wins, so the caller can start on what it will do with the plan (the
//! `--qos-confidence` loop judges the path's time integral and re-solves it). The other run,
//! when it ends, raises [`SpareCall::futile`] if its result wins instead (or the plan was
//! cancelled): the work should stop at its next check, and whatever it made for that path
//! is of no use. The work comes in pieces, each run once: the second run to end takes the
//! pieces the first has not begun.
//!
//! The plan does not depend on the spare work: it runs beside the planner's own work, never
//! inside it, and the caller uses what it made only for the path the plan really has (the
//! same bits), doing the work itself otherwise.

use std::sync::atomic::{AtomicUsize, Ordering};

use crate::cancel::CancelToken;
use crate::geometry::Vec2;

/// What the planner hands its spare work.
#[derive(Debug, Clone, Copy)]
pub struct SpareCall<'c> {
    /// The final path of the run that ended first (its polished last iterate), when it has
    /// one: the plan's path if that run wins.
    pub path: Option<&'c [Vec2]>,
    /// Raised when the run still going ends with the winning result, or the plan is
    /// cancelled: work for `path` is then of no use.
    pub futile: &'c CancelToken,
}

/// One piece of spare work.
pub type SpareItem<'s> = &'s (dyn Fn(SpareCall<'_>) + Sync);

/// The spare work: pieces run at most once each, in order, by whichever of the two runs is
/// free ([`Spare::run`]): the first to end starts on them with its path; the second, when it
/// ends, takes the pieces not yet begun.
pub struct Spare<'s> {
    next: AtomicUsize,
    items: &'s [SpareItem<'s>],
}

impl<'s> Spare<'s> {
    /// `items` as the spare work, to be run in this order.
    pub fn new(items: &'s [SpareItem<'s>]) -> Spare<'s> {
        Spare {
            next: AtomicUsize::new(0),
            items,
        }
    }

    /// Runs here, with `call`, each piece not yet begun, in order; how many ran here.
    pub fn run(&self, call: SpareCall<'_>) -> usize {
        let mut ran = 0;
        loop {
            let i = self.next.fetch_add(1, Ordering::AcqRel);
            let Some(item) = self.items.get(i) else {
                return ran;
            };
            item(call);
            ran += 1;
        }
    }

    /// True once every piece was begun (it ran, or runs).
    pub fn claimed(&self) -> bool {
        self.next.load(Ordering::Acquire) >= self.items.len()
    }
}

impl std::fmt::Debug for Spare<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Spare")
            .field("items", &self.items.len())
            .field(
                "begun",
                &self.next.load(Ordering::Acquire).min(self.items.len()),
            )
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_piece_runs_once_in_order_whoever_calls() {
        let log = std::sync::Mutex::new(Vec::new());
        let piece = |i: usize| {
            let log = &log;
            move |c: SpareCall<'_>| {
                assert!(c.path.is_none());
                log.lock().expect("log").push(i);
            }
        };
        let (a, b, c) = (piece(0), piece(1), piece(2));
        let items: [SpareItem<'_>; 3] = [&a, &b, &c];
        let spare = Spare::new(&items);
        let token = CancelToken::new();
        let call = SpareCall {
            path: None,
            futile: &token,
        };
        let (x, y) = rayon::join(|| spare.run(call), || spare.run(call));
        assert_eq!(x + y, 3, "every piece ran, once");
        assert_eq!(spare.run(call), 0);
        assert!(spare.claimed());
        let mut ran = log.into_inner().expect("log");
        ran.sort_unstable();
        assert_eq!(ran, [0, 1, 2]);
        // One caller alone runs them in order.
        let log1 = std::sync::Mutex::new(Vec::new());
        let one = |i: usize| {
            let log1 = &log1;
            move |_: SpareCall<'_>| log1.lock().expect("log").push(i)
        };
        let (a, b) = (one(0), one(1));
        let items: [SpareItem<'_>; 2] = [&a, &b];
        assert_eq!(Spare::new(&items).run(call), 2);
        assert_eq!(log1.into_inner().expect("log"), [0, 1]);
    }
}

//! Cooperative cancellation: a token the library checks between stages and every physics
//! step. The binary raises it from its SIGINT/SIGTERM handler; a library user raises it from
//! wherever it likes (another thread, a timeout). A [`Watch`] adds progress reports to it: the
//! planner tells it each stage and SCO iteration, and checks its token between them.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A shared flag: clones see the same state. The default token can be cancelled too (it owns
/// its flag); [`CancelToken::never`] is a token nothing can raise, for callers that do not
/// cancel.
#[derive(Debug, Clone)]
pub struct CancelToken {
    flag: Option<Arc<AtomicBool>>,
    /// A token whose raising this one also reads ([`CancelToken::also_on`]).
    parent: Option<Arc<CancelToken>>,
}

impl Default for CancelToken {
    fn default() -> Self {
        CancelToken::new()
    }
}

impl CancelToken {
    /// A fresh token, not cancelled.
    pub fn new() -> CancelToken {
        CancelToken {
            flag: Some(Arc::new(AtomicBool::new(false))),
            parent: None,
        }
    }

    /// A token that is never cancelled (no allocation, no atomic load).
    pub const fn never() -> CancelToken {
        CancelToken {
            flag: None,
            parent: None,
        }
    }

    /// A token that reads as cancelled once this one or `other` is: [`CancelToken::cancel`]
    /// on it raises this one's flag (seen by its clones), never `other`'s. For work that must
    /// stop for either of two reasons (the planner's spare work: its own futility and the
    /// caller's Ctrl-C).
    pub fn also_on(&self, other: &CancelToken) -> CancelToken {
        CancelToken {
            flag: self.flag.clone(),
            parent: Some(Arc::new(match &self.parent {
                // Keep both parents: this one's and `other`.
                Some(p) => p.also_on(other),
                None => other.clone(),
            })),
        }
    }

    /// Raises the flag; every clone sees it. Only an atomic store, so it is safe to call
    /// from a signal handler.
    pub fn cancel(&self) {
        if let Some(f) = &self.flag {
            f.store(true, Ordering::SeqCst);
        }
    }

    /// True once [`CancelToken::cancel`] was called on this token or a clone, or on a token
    /// it was made to also read ([`CancelToken::also_on`]).
    pub fn is_cancelled(&self) -> bool {
        self.flag.as_ref().is_some_and(|f| f.load(Ordering::SeqCst))
            || self.parent.as_ref().is_some_and(|p| p.is_cancelled())
    }
}

/// One progress report of a long computation (the planner's stages and SCO iterations).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// What runs: `graph`, `initial paths`, `SCO`, `phase one`, `polish`.
    pub stage: &'static str,
    /// The SCO iteration just accepted (0 before the first).
    pub iteration: usize,
    /// The energy of the last accepted iterate (J), when there is one.
    pub energy_j: Option<f64>,
    /// Its QoS score: the promised average rate (bit/s), when there is one.
    pub score_bps: Option<f64>,
}

impl Progress {
    /// A report of `stage` alone (no iterate yet).
    pub const fn stage(stage: &'static str) -> Progress {
        Progress {
            stage,
            iteration: 0,
            energy_j: None,
            score_bps: None,
        }
    }
}

/// Where progress reports go; called from whichever thread makes progress.
pub type ProgressSink = std::sync::Arc<dyn Fn(&Progress) + Send + Sync>;

/// A cancellation token and, optionally, where progress reports go. The default watches
/// nothing: never cancelled, reports dropped.
#[derive(Clone)]
pub struct Watch {
    /// Raised to stop the computation at its next check.
    pub cancel: CancelToken,
    /// Receives the reports, when set.
    pub sink: Option<ProgressSink>,
}

impl Default for Watch {
    fn default() -> Self {
        Watch {
            cancel: CancelToken::never(),
            sink: None,
        }
    }
}

impl std::fmt::Debug for Watch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Watch")
            .field("cancel", &self.cancel)
            .field("sink", &self.sink.as_ref().map(|_| "Fn(&Progress)"))
            .finish()
    }
}

impl Watch {
    /// True once the token was raised.
    pub fn cancelled(&self) -> bool {
        self.cancel.is_cancelled()
    }

    /// Hands `p` to the sink, if any.
    pub fn report(&self, p: Progress) {
        if let Some(sink) = &self.sink {
            sink(&p);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_token_also_on_another_reads_both_and_raises_only_its_own() {
        let (own, user, third) = (CancelToken::new(), CancelToken::new(), CancelToken::new());
        let both = own.also_on(&user);
        assert!(!both.is_cancelled());
        user.cancel();
        assert!(
            both.is_cancelled() && !own.is_cancelled(),
            "the other's raise is read"
        );
        let (own, user) = (CancelToken::new(), CancelToken::new());
        let both = own.also_on(&user);
        both.cancel();
        assert!(
            own.is_cancelled() && !user.is_cancelled(),
            "only its own flag is raised"
        );
        let (own, user) = (CancelToken::new(), CancelToken::new());
        let all = own.also_on(&user).also_on(&third);
        third.cancel();
        assert!(all.is_cancelled(), "a second parent is read");
        let all = own.also_on(&user).also_on(&CancelToken::new());
        user.cancel();
        assert!(all.is_cancelled(), "the first parent is kept");
        assert!(CancelToken::never().also_on(&user).is_cancelled());
    }

    #[test]
    fn clones_share_the_flag_and_never_stays_clear() {
        let t = CancelToken::new();
        let c = t.clone();
        assert!(!c.is_cancelled());
        t.cancel();
        assert!(c.is_cancelled());
        let n = CancelToken::never();
        n.cancel();
        assert!(!n.is_cancelled());
    }

    #[test]
    fn a_watch_reports_to_its_sink_and_shares_its_token() {
        let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let s2 = seen.clone();
        let token = CancelToken::new();
        let w = Watch {
            cancel: token.clone(),
            sink: Some(std::sync::Arc::new(move |p: &Progress| {
                s2.lock().expect("not poisoned").push(p.stage);
            })),
        };
        w.report(Progress::stage("graph"));
        assert!(!w.cancelled());
        token.cancel();
        assert!(w.cancelled());
        assert_eq!(*seen.lock().expect("not poisoned"), vec!["graph"]);
        Watch::default().report(Progress::stage("dropped"));
        assert!(!Watch::default().cancelled());
    }
}

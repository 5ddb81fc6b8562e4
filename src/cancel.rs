//! Cooperative cancellation: a token the library checks between stages and every physics
//! step. The binary raises it from its SIGINT/SIGTERM handler; a library user raises it from
//! wherever it likes (another thread, a timeout).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A shared flag: clones see the same state. The default token can be cancelled too (it owns
/// its flag); [`CancelToken::never`] is a token nothing can raise, for callers that do not
/// cancel.
#[derive(Debug, Clone)]
pub struct CancelToken(Option<Arc<AtomicBool>>);

impl Default for CancelToken {
    fn default() -> Self {
        CancelToken::new()
    }
}

impl CancelToken {
    /// A fresh token, not cancelled.
    pub fn new() -> CancelToken {
        CancelToken(Some(Arc::new(AtomicBool::new(false))))
    }

    /// A token that is never cancelled (no allocation, no atomic load).
    pub const fn never() -> CancelToken {
        CancelToken(None)
    }

    /// Raises the flag; every clone sees it. Only an atomic store, so it is safe to call
    /// from a signal handler.
    pub fn cancel(&self) {
        if let Some(f) = &self.0 {
            f.store(true, Ordering::SeqCst);
        }
    }

    /// True once [`CancelToken::cancel`] was called on this token or a clone.
    pub fn is_cancelled(&self) -> bool {
        self.0.as_ref().is_some_and(|f| f.load(Ordering::SeqCst))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}

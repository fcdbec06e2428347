//! Stopping work from outside: a request past its timeout, a server shutting down. The work's
//! loops check a [`CancelFlag`] and return [`Cancelled`]; whoever gave up on the result raises
//! it. It sits below every layer, so geometry, matching, learning and render can all check it.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// A flag shared between a piece of work and whoever may stop it; cheap to clone.
#[derive(Debug, Clone, Default)]
pub struct CancelFlag(Arc<AtomicBool>);

/// The work stopped because its [`CancelFlag`] was raised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the work was cancelled")]
pub struct Cancelled;

impl CancelFlag {
    /// A flag that is not raised.
    pub fn new() -> Self {
        Self::default()
    }

    /// A flag nobody raises, for work that runs to completion (the CLI, tests).
    pub fn never() -> Self {
        Self::default()
    }

    /// Raises the flag: the work stops at its next check.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// True once [`CancelFlag::cancel`] was called.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// `Err(Cancelled)` once raised: `flag.check()?` in a loop.
    pub fn check(&self) -> Result<(), Cancelled> {
        if self.is_cancelled() { Err(Cancelled) } else { Ok(()) }
    }

    /// A guard that raises the flag when dropped: held by an async caller, it stops the
    /// blocking work when the caller's future is dropped (a request timeout, a disconnect).
    pub fn cancel_on_drop(&self) -> CancelOnDrop {
        CancelOnDrop(self.clone())
    }
}

/// Raises its flag when dropped ([`CancelFlag::cancel_on_drop`]).
#[derive(Debug)]
pub struct CancelOnDrop(CancelFlag);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.cancel();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dropped_guard_raises_the_flag_for_every_clone() {
        let flag = CancelFlag::new();
        let seen_by_work = flag.clone();
        assert_eq!(seen_by_work.check(), Ok(()));
        drop(flag.cancel_on_drop());
        assert_eq!(seen_by_work.check(), Err(Cancelled));
    }
}

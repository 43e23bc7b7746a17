//! Fault injection for the dataset-directory commit (test support, hidden from the docs).
//!
//! Every step of [`crate::io::dir::TrajectoryWriter::finish`] (each rename, each removal, each
//! manifest write) passes a numbered fault point. A test arms the hook for step `k` on its own
//! thread; at that point the commit fails either like an I/O error (cleanup runs) or like a
//! kill (nothing after it runs, temporary files stay). Unarmed, a point costs one thread-local
//! read.

use std::cell::Cell;

/// How an armed fault point fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    /// An I/O error: the writer returns it and its error paths run.
    Error,
    /// A kill: the writer stops at once; temporary files are left behind.
    Crash,
}

thread_local! {
    static ARMED: Cell<Option<(usize, FaultKind)>> = const { Cell::new(None) };
    static PASSED: Cell<usize> = const { Cell::new(0) };
}

/// Arms the hook on this thread: the `step`-th fault point (0-based, counted from now) fails
/// with `kind`.
pub fn arm(step: usize, kind: FaultKind) {
    ARMED.with(|a| a.set(Some((step, kind))));
    PASSED.with(|p| p.set(0));
}

/// Disarms the hook; returns how many fault points were passed since [`arm`].
pub fn disarm() -> usize {
    ARMED.with(|a| a.set(None));
    PASSED.with(|p| p.replace(0))
}

/// One fault point: `Some(kind)` when the armed step is reached.
pub(crate) fn point() -> Option<FaultKind> {
    let armed = ARMED.with(|a| a.get())?;
    let n = PASSED.with(|p| {
        let n = p.get();
        p.set(n + 1);
        n
    });
    (n == armed.0).then_some(armed.1)
}

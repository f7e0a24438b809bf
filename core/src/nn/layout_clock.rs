//! How long this thread spends laying out operands for the products (packing an operand into a
//! kernel's layout, refreshing packed weights), and how many products read a packed weight
//! instead: for `bench update`. Off unless [`start`]ed, and then one clock read per layout.

use std::cell::Cell;
use std::time::{Duration, Instant};

thread_local! {
    /// (nanoseconds so far, products served by packed weights), None while off.
    static CLOCK: Cell<Option<(u64, u64)>> = const { Cell::new(None) };
}

/// Starts (or restarts from zero) this thread's clock.
pub fn start() {
    CLOCK.with(|c| c.set(Some((0, 0))));
}

/// The time laid out and the products served by packed weights since [`start`], and stops
/// the clock (zeros if it was not running).
pub fn stop() -> (Duration, u64) {
    let (nanos, prepacked) = CLOCK.with(|c| c.take()).unwrap_or((0, 0));
    (Duration::from_nanos(nanos), prepacked)
}

/// Runs `f`, a layout, adding its time to the clock if it runs.
#[inline]
pub(crate) fn timed<R>(f: impl FnOnce() -> R) -> R {
    if CLOCK.with(|c| c.get()).is_none() {
        return f();
    }
    let t = Instant::now();
    let r = f();
    let nanos = t.elapsed().as_nanos() as u64;
    CLOCK.with(|c| c.set(c.get().map(|(n, p)| (n + nanos, p))));
    r
}

/// Counts a product that read a packed weight (no layout needed).
#[inline]
pub(crate) fn count_prepacked() {
    CLOCK.with(|c| c.set(c.get().map(|(n, p)| (n, p + 1))));
}

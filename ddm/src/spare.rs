//! Spare buffers for recorded time series, kept for the next run on the same thread.
//!
//! A recorded run writes about 20 columns of one number a step (1.3 MB on the 129.7 km
//! validation line). Handed back to the operating system when the result is dropped, that
//! memory is faulted in page by page again by the next run: on the virtual machines torpa's
//! benchmarks run on, ≈ 1 µs a page and ≈ 20 % of a recorded run (BENCHMARKS.md). So a
//! dropped [`Timeseries`](crate::sim::Timeseries) gives its columns back here, and the next
//! run on the thread takes them. What is kept is bounded (`MAX_BUFFERS`, `MAX_BYTES`); a
//! thread that never records keeps nothing.
//!
//! Invariant: a buffer taken is empty (its capacity is the only thing reused), so reuse
//! cannot change a result.

use std::cell::RefCell;

/// At most this many spare buffers a thread [E: a recorded run takes 13 columns and one to
/// six per power module].
const MAX_BUFFERS: usize = 64;
/// At most this many bytes of spare capacity a thread [E: 25 validation-line runs].
const MAX_BYTES: usize = 32 << 20;

thread_local! {
    static SPARE: RefCell<Vec<Vec<f64>>> = const { RefCell::new(Vec::new()) };
}

/// An empty buffer with room for at least `capacity` values: a spare one if the thread has
/// one large enough, else a new one.
pub(crate) fn take(capacity: usize) -> Vec<f64> {
    let spare = SPARE.try_with(|s| {
        let mut s = s.borrow_mut();
        let i = s.iter().position(|b| b.capacity() >= capacity)?;
        Some(s.swap_remove(i))
    });
    spare.ok().flatten().unwrap_or_else(|| Vec::with_capacity(capacity))
}

/// Keep `buffer`'s capacity for a later [`take`], within the bounds; else free it.
pub(crate) fn give(mut buffer: Vec<f64>) {
    if buffer.capacity() == 0 {
        return;
    }
    buffer.clear();
    let _ = SPARE.try_with(|s| {
        let Ok(mut s) = s.try_borrow_mut() else { return };
        let held: usize = s.iter().map(|b| b.capacity() * 8).sum();
        if s.len() < MAX_BUFFERS && held + buffer.capacity() * 8 <= MAX_BYTES {
            s.push(buffer);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_given_buffer_comes_back_empty_and_the_bounds_hold() {
        let mut b = take(1000);
        b.extend([1.0, 2.0, 3.0]);
        let ptr = b.as_ptr();
        give(b);
        let again = take(500);
        assert_eq!(again.as_ptr(), ptr, "the spare buffer is reused");
        assert!(again.is_empty() && again.capacity() >= 1000);
        // Too large for the byte bound: freed, not kept.
        give(Vec::with_capacity(MAX_BYTES / 8 + 1));
        assert!(SPARE.with(|s| s.borrow().iter().all(|b| b.capacity() <= MAX_BYTES / 8)));
        for _ in 0..2 * MAX_BUFFERS {
            give(Vec::with_capacity(16));
        }
        assert!(SPARE.with(|s| s.borrow().len()) <= MAX_BUFFERS);
    }
}

//! Queues bounded in bytes: a [`ByteBudget`] is reserved by whoever puts an item on a queue
//! and released when the item's [`Held`] guard is dropped, after the item has been used. The
//! service's sample, frame-set and plan queues each have one (`queues.*_mb`), beside their
//! bound in items, so that large camera images cannot fill memory however many are queued.

use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

/// A bound on the bytes a queue holds.
#[derive(Debug)]
pub struct ByteBudget {
    limit: usize,
    state: Mutex<Usage>,
    freed: Condvar,
}

#[derive(Debug, Default, Clone, Copy)]
struct Usage {
    used: usize,
    peak: usize,
}

/// Bytes reserved in a [`ByteBudget`]; released when dropped.
#[derive(Debug)]
pub struct Held {
    budget: Arc<ByteBudget>,
    bytes: usize,
}

impl Drop for Held {
    fn drop(&mut self) {
        let mut s = self.budget.state.lock().unwrap_or_else(PoisonError::into_inner);
        s.used = s.used.saturating_sub(self.bytes);
        drop(s);
        self.budget.freed.notify_all();
    }
}

/// A budget's use, as the status reports it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct QueueBytes {
    /// Held now.
    pub bytes: usize,
    /// The most held at once since the start.
    pub peak_bytes: usize,
    /// The bound.
    pub limit_bytes: usize,
}

impl ByteBudget {
    /// A budget of `limit` bytes.
    #[must_use]
    pub fn new(limit: usize) -> Arc<Self> {
        Arc::new(Self { limit, state: Mutex::new(Usage::default()), freed: Condvar::new() })
    }

    /// A budget of `mb` megabytes (10⁶ bytes).
    #[must_use]
    pub fn megabytes(mb: f64) -> Arc<Self> {
        Self::new((mb * 1e6) as usize)
    }

    /// Reserves `bytes` if they fit now. An item larger than the whole budget fits into an
    /// empty queue only, so that it is not refused for ever.
    #[must_use]
    pub fn try_reserve(self: &Arc<Self>, bytes: usize) -> Option<Held> {
        self.reserve(bytes, Duration::ZERO)
    }

    /// Reserves `bytes`, waiting up to `wait` for others to release theirs.
    #[must_use]
    pub fn reserve(self: &Arc<Self>, bytes: usize, wait: Duration) -> Option<Held> {
        let deadline = Instant::now().checked_add(wait);
        let mut s = self.state.lock().unwrap_or_else(PoisonError::into_inner);
        loop {
            if s.used == 0 || s.used.saturating_add(bytes) <= self.limit {
                s.used += bytes;
                s.peak = s.peak.max(s.used);
                return Some(Held { budget: Arc::clone(self), bytes });
            }
            let left = match deadline {
                Some(d) => d.saturating_duration_since(Instant::now()),
                None => Duration::from_secs(3600),
            };
            if left.is_zero() {
                return None;
            }
            s = self.freed.wait_timeout(s, left).unwrap_or_else(PoisonError::into_inner).0;
        }
    }

    /// Its use now.
    #[must_use]
    pub fn usage(&self) -> QueueBytes {
        let s = *self.state.lock().unwrap_or_else(PoisonError::into_inner);
        QueueBytes { bytes: s.used, peak_bytes: s.peak, limit_bytes: self.limit }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reservations_stay_within_the_limit_and_are_released_when_dropped() {
        let b = ByteBudget::new(100);
        let a = b.try_reserve(60).unwrap();
        assert!(b.try_reserve(50).is_none(), "110 of 100 bytes");
        let c = b.try_reserve(40).unwrap();
        assert_eq!(b.usage(), QueueBytes { bytes: 100, peak_bytes: 100, limit_bytes: 100 });
        drop(a);
        assert_eq!(b.usage().bytes, 40);
        let d = b.try_reserve(50).unwrap();
        assert_eq!(b.usage().bytes, 90);
        drop((c, d));
        assert_eq!(b.usage(), QueueBytes { bytes: 0, peak_bytes: 100, limit_bytes: 100 });
        // Larger than the whole budget: only into an empty queue.
        let big = b.try_reserve(500).unwrap();
        assert!(b.try_reserve(1).is_none());
        drop(big);
    }

    #[test]
    fn a_waiting_reservation_gets_the_bytes_another_thread_releases() {
        let b = ByteBudget::new(100);
        let held = b.try_reserve(100).unwrap();
        assert!(b.reserve(10, Duration::from_millis(20)).is_none(), "nothing was released");
        let b2 = Arc::clone(&b);
        let waiter = std::thread::spawn(move || b2.reserve(70, Duration::from_secs(60)).map(|h| h.bytes));
        std::thread::sleep(Duration::from_millis(50));
        drop(held);
        assert_eq!(waiter.join().unwrap(), Some(70));
    }
}

//! Decoded pixels, counted for the whole server: a PNG of 261 KB can
//! expand to 450 MB, and frames decode on blocking threads outside the
//! detector pool, so without a shared budget parallel sessions multiply
//! it. A frame takes its decoding cost (from the image header) before it
//! decodes and gives it back when its detection is done; one that needs
//! more than the whole budget is refused.

use std::sync::{Condvar, Mutex};

pub(super) struct DecodeBudget {
    total: u64,
    left: Mutex<u64>,
    freed: Condvar,
}

/// Bytes of the budget held by one frame until dropped.
pub(super) struct Taken<'a> {
    budget: &'a DecodeBudget,
    bytes: u64,
}

impl DecodeBudget {
    pub(super) fn new(total: u64) -> Self {
        DecodeBudget {
            total,
            left: Mutex::new(total),
            freed: Condvar::new(),
        }
    }

    /// Waits until `bytes` are free and takes them; `None` when they are
    /// more than the whole budget.
    pub(super) fn take(&self, bytes: u64) -> Option<Taken<'_>> {
        if bytes > self.total {
            return None;
        }
        let mut left = self.left.lock().unwrap_or_else(|p| p.into_inner());
        while *left < bytes {
            left = self.freed.wait(left).unwrap_or_else(|p| p.into_inner());
        }
        *left -= bytes;
        Some(Taken {
            budget: self,
            bytes,
        })
    }
}

impl Drop for Taken<'_> {
    fn drop(&mut self) {
        *self.budget.left.lock().unwrap_or_else(|p| p.into_inner()) += self.bytes;
        self.budget.freed.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::Arc;

    #[test]
    fn takers_wait_and_never_hold_more_than_the_budget() {
        let budget = Arc::new(DecodeBudget::new(100));
        assert!(budget.take(101).is_none());
        let held = Arc::new(AtomicU64::new(0));
        let peak = Arc::new(AtomicU64::new(0));
        let threads: Vec<_> = (0..8)
            .map(|_| {
                let (budget, held, peak) = (budget.clone(), held.clone(), peak.clone());
                std::thread::spawn(move || {
                    for _ in 0..20 {
                        let _taken = budget.take(40).expect("fits");
                        let now = held.fetch_add(40, Ordering::SeqCst) + 40;
                        peak.fetch_max(now, Ordering::SeqCst);
                        std::thread::yield_now();
                        held.fetch_sub(40, Ordering::SeqCst);
                    }
                })
            })
            .collect();
        for t in threads {
            t.join().unwrap();
        }
        assert!(peak.load(Ordering::SeqCst) <= 100);
        assert_eq!(*budget.left.lock().unwrap(), 100);
    }
}

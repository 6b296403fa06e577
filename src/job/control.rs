//! A run's link to the caller that started it in-process (the Python package): a cancel flag
//! the run checks before each object, and counters of the objects finished so far, which a
//! progress bar in another thread reads.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Shared between a running [`super::run_with`] and its caller. A cancelled run starts no
/// further object: the objects in progress finish and are written whole, the others are left
/// for a later run, and nothing is normalised.
#[derive(Debug, Default)]
pub struct RunControl {
    cancelled: AtomicBool,
    total: AtomicUsize,
    finished: AtomicUsize,
    grasps: AtomicUsize,
    pairs: AtomicUsize,
}

/// How far a run has come: objects to do and finished (done, failed or found complete by
/// then), and the grasps and pairs written so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    pub total: usize,
    pub finished: usize,
    pub grasps: usize,
    pub pairs: usize,
}

impl RunControl {
    /// Asks the run to start no further object.
    pub fn cancel(&self) {
        self.cancelled.store(true, Ordering::SeqCst);
    }

    /// Whether [`RunControl::cancel`] was called.
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::SeqCst)
    }

    /// The counts so far.
    pub fn counts(&self) -> Counts {
        Counts {
            total: self.total.load(Ordering::SeqCst),
            finished: self.finished.load(Ordering::SeqCst),
            grasps: self.grasps.load(Ordering::SeqCst),
            pairs: self.pairs.load(Ordering::SeqCst),
        }
    }

    pub(super) fn set_total(&self, total: usize) {
        self.total.store(total, Ordering::SeqCst);
    }

    /// One more object finished, with the run's grasp and pair totals after it.
    pub(super) fn object_finished(&self, grasps: usize, pairs: usize) {
        self.grasps.store(grasps, Ordering::SeqCst);
        self.pairs.store(pairs, Ordering::SeqCst);
        self.finished.fetch_add(1, Ordering::SeqCst);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_follow_the_finished_objects_and_cancel_sticks() {
        let c = RunControl::default();
        c.set_total(3);
        c.object_finished(5, 7);
        c.object_finished(9, 12);
        assert_eq!(
            c.counts(),
            Counts {
                total: 3,
                finished: 2,
                grasps: 9,
                pairs: 12
            }
        );
        assert!(!c.is_cancelled());
        c.cancel();
        assert!(c.is_cancelled());
    }
}

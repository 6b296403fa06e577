//! Stage clocks: the wall time a stage took on its object's thread, and the CPU time every
//! thread spent on it, its parallel items included.
//!
//! Each thread keeps a stack of the stages it is working for; its CPU time is charged to the
//! stage on top. A stage's parallel items push their stage while they run, on whatever thread
//! rayon gives them, and work a blocked thread steals (another object's stages) pushes its own
//! stage, so nothing is counted twice and stage CPU seconds add up to the run's CPU time spent
//! in stages.

use std::cell::{Cell, RefCell};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

thread_local! {
    /// The stages this thread works for, innermost last.
    static STACK: RefCell<Vec<Arc<AtomicU64>>> = const { RefCell::new(Vec::new()) };
    /// This thread's CPU time (ns) at the last push or pop.
    static LAST_NS: Cell<u64> = const { Cell::new(0) };
}

/// CPU time this thread has used (ns), or `None` where the platform gives no thread clock.
fn thread_cpu_ns() -> Option<u64> {
    #[cfg(unix)]
    {
        let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: clock_gettime only writes the timespec it is given.
        let ok = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) } == 0;
        ok.then(|| t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64)
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// Charges this thread's CPU time since the last switch to the stage on top, then changes the
/// stack.
fn switch(change: impl FnOnce(&mut Vec<Arc<AtomicU64>>)) {
    let now = thread_cpu_ns().unwrap_or(0);
    STACK.with(|stack| {
        let mut stack = stack.borrow_mut();
        if let Some(top) = stack.last() {
            top.fetch_add(now.saturating_sub(LAST_NS.get()), Ordering::Relaxed);
        }
        LAST_NS.set(now);
        change(&mut stack);
    });
}

/// One stage's clock on one object; started and finished (or dropped) on the same thread.
pub struct StageClock {
    started: Instant,
    token: StageToken,
    open: bool,
}

/// The stage a thread works for, to hand to parallel items ([`StageToken::item`]).
#[derive(Clone)]
pub struct StageToken(Arc<AtomicU64>);

impl StageToken {
    /// Runs one of the stage's parallel items, charging its CPU time to the stage whichever
    /// thread runs it.
    pub fn item<R>(&self, f: impl FnOnce() -> R) -> R {
        switch(|stack| stack.push(self.0.clone()));
        let out = f();
        switch(|stack| {
            stack.pop();
        });
        out
    }
}

/// The stage this thread works for now, if any: what a system's parallel items charge.
pub fn current_stage() -> Option<StageToken> {
    STACK.with(|stack| stack.borrow().last().cloned().map(StageToken))
}

/// Runs `f` as an item of `stage` when there is one.
pub fn charged<R>(stage: &Option<StageToken>, f: impl FnOnce() -> R) -> R {
    match stage {
        Some(token) => token.item(f),
        None => f(),
    }
}

impl StageClock {
    /// Starts the clock: this thread works for the stage until it is finished or dropped.
    pub fn start() -> Self {
        let token = StageToken(Arc::new(AtomicU64::new(0)));
        switch(|stack| stack.push(token.0.clone()));
        StageClock {
            started: Instant::now(),
            token,
            open: true,
        }
    }

    /// Runs one of the stage's parallel items (see [`StageToken::item`]).
    pub fn item<R>(&self, f: impl FnOnce() -> R) -> R {
        self.token.item(f)
    }

    fn close(&mut self) {
        if std::mem::replace(&mut self.open, false) {
            switch(|stack| {
                stack.pop();
            });
        }
    }

    /// Stops the clock: (wall seconds on this thread, CPU seconds on every thread; NaN where
    /// the platform has no thread clock).
    pub fn finish(mut self) -> (f64, f64) {
        self.close();
        let cpu = match thread_cpu_ns() {
            Some(_) => self.token.0.load(Ordering::Relaxed) as f64 * 1e-9,
            None => f64::NAN,
        };
        (self.started.elapsed().as_secs_f64(), cpu)
    }
}

impl Drop for StageClock {
    fn drop(&mut self) {
        self.close();
    }
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;
    use rayon::prelude::*;

    fn spin(ms: u64) -> u64 {
        let start = thread_cpu_ns().unwrap();
        let mut x = 0u64;
        while thread_cpu_ns().unwrap() - start < ms * 1_000_000 {
            x = x.wrapping_add(1);
        }
        x
    }

    /// Parallel items are charged to their stage on whatever thread runs them, and a nested
    /// stage's time is not charged to the stage around it.
    #[test]
    fn stage_cpu_counts_every_threads_items_once() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        pool.install(|| {
            let outer = StageClock::start();
            let items: Vec<u64> = (0..8).collect();
            let _: Vec<u64> = items.par_iter().map(|_| outer.item(|| spin(5))).collect();
            let inner = StageClock::start();
            spin(20);
            let (_, inner_cpu) = inner.finish();
            let (_, outer_cpu) = outer.finish();
            assert!(
                (0.018..0.035).contains(&inner_cpu),
                "inner stage {inner_cpu} s of 20 ms"
            );
            assert!(
                (0.038..0.060).contains(&outer_cpu),
                "outer stage {outer_cpu} s: 8 items of 5 ms, without the inner stage's 20 ms"
            );
        });
    }
}

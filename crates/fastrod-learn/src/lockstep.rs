//! Threads that run the steps of a loop together.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::thread::{ScopedJoinHandle, Thread};
use std::time::{Duration, Instant};

/// How long a waiting thread spins (pause hints, then yielding) before it parks: longer
/// than a training step's wait when every thread has a core (a few µs of imbalance, the
/// leader's Adam step), so that no step pays for a wake-up then; short enough that a
/// thread whose partner was preempted (a loaded machine) frees its core soon.
const SPIN: Duration = Duration::from_micros(100);

/// Longest single park; the wait re-checks its condition after it (a safety net, every
/// change is also signalled by `unpark`).
const PARK: Duration = Duration::from_millis(1);

/// Step-synchronisation of one leading thread and its workers:
/// ```text
/// leader:  start(s) ─ own part ─ wait_for(n) ─ serial part ─ start(s+1) …
/// worker:  next_step() → s ─ own part ─ finish() ─ next_step() …
/// ```
/// `generation` counts started steps (`STOP` ends the workers), `done` the workers that
/// finished the current one. Release/acquire on both orders each step's serial part before
/// every worker's next part and every worker's part before the serial part. A waiting
/// thread spins for up to [`SPIN`], then parks until the other side unparks it.
pub(crate) struct Lockstep {
    generation: AtomicUsize,
    done: AtomicUsize,
    leader: Thread,
}

const STOP: usize = usize::MAX;

/// Stops the workers when dropped (also when the leader returns early or panics).
pub(crate) struct StopOnDrop<'a, 'h, T> {
    sync: &'a Lockstep,
    workers: &'a [ScopedJoinHandle<'h, T>],
}

impl<T> Drop for StopOnDrop<'_, '_, T> {
    fn drop(&mut self) {
        self.sync.generation.store(STOP, Ordering::Release);
        for w in self.workers {
            w.thread().unpark();
        }
    }
}

impl Lockstep {
    /// Synchronisation led by the calling thread.
    pub fn new() -> Lockstep {
        Lockstep {
            generation: AtomicUsize::new(0),
            done: AtomicUsize::new(0),
            leader: std::thread::current(),
        }
    }

    /// A guard that stops `workers` when the leader leaves its scope.
    pub fn stop_on_drop<'a, 'h, T>(
        &'a self,
        workers: &'a [ScopedJoinHandle<'h, T>],
    ) -> StopOnDrop<'a, 'h, T> {
        StopOnDrop {
            sync: self,
            workers,
        }
    }

    /// Leader: starts step `step` (0-based) on `workers`.
    pub fn start<T>(&self, step: usize, workers: &[ScopedJoinHandle<'_, T>]) {
        self.done.store(0, Ordering::Relaxed);
        self.generation.store(step + 1, Ordering::Release);
        for w in workers {
            w.thread().unpark();
        }
    }

    /// Leader: waits until every worker finished the current step. A worker thread that
    /// ended (it can only have panicked) makes the leader panic too.
    pub fn wait_for<T>(&self, workers: &[ScopedJoinHandle<'_, T>]) {
        wait(|| {
            if workers.iter().any(ScopedJoinHandle::is_finished) {
                panic!("a training thread panicked");
            }
            self.done.load(Ordering::Acquire) >= workers.len()
        });
    }

    /// Worker: waits for the step after the one it saw last; `None` once stopped.
    pub fn next_step(&self, seen: &mut usize) -> Option<usize> {
        let mut g = 0;
        wait(|| {
            g = self.generation.load(Ordering::Acquire);
            g != *seen
        });
        if g == STOP {
            return None;
        }
        *seen = g;
        Some(g - 1)
    }

    /// Worker: the current step's part is done.
    pub fn finish(&self) {
        self.done.fetch_add(1, Ordering::Release);
        self.leader.unpark();
    }
}

/// Spins until `ready`: a few pause hints, then yielding the core (so that a partner
/// thread preempted onto the same core can run), for at most [`SPIN`]; then parks between
/// checks.
fn wait(mut ready: impl FnMut() -> bool) {
    const PAUSES: u32 = 64;
    let start = Instant::now();
    let mut spins = 0u32;
    while !ready() {
        spins = spins.saturating_add(1);
        if spins < PAUSES {
            std::hint::spin_loop();
        } else if start.elapsed() < SPIN {
            std::thread::yield_now();
        } else {
            std::thread::park_timeout(PARK);
        }
    }
}

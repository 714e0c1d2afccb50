//! Threads that run the steps of a loop together.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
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
/// leader:  start(s) ─ parts, finish() each ─ wait_for(n) ─ serial part ─ start(s+1) …
/// worker:  next_step() → s ─ parts, finish() each ─ next_step() …
/// ```
/// `generation` counts started steps (`STOP` ends the workers), `done` the parts of the
/// current one that are finished. Release/acquire on both orders each step's serial part before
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

    /// Leader: waits until `count` parts of the current step are finished (by any
    /// thread, the leader included). A worker thread that ended (it can only have
    /// panicked) makes the leader panic too.
    pub fn wait_for<T>(&self, count: usize, workers: &[ScopedJoinHandle<'_, T>]) {
        wait(|| {
            if workers.iter().any(ScopedJoinHandle::is_finished) {
                panic!("a training thread panicked");
            }
            self.done.load(Ordering::Acquire) >= count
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

    /// A part of the current step is done.
    pub fn finish(&self) {
        self.done.fetch_add(1, Ordering::Release);
        self.leader.unpark();
    }
}

/// The parts of a step, handed out one at a time to whichever thread asks first. The
/// counter carries the step in its upper half, so that a thread still looking at an
/// earlier step claims nothing of the current one.
pub(crate) struct Claims(AtomicU64);

impl Claims {
    pub fn new() -> Claims {
        Claims(AtomicU64::new(u64::MAX))
    }

    /// Leader, before starting `step`: its parts are free.
    pub fn open(&self, step: usize) {
        self.0.store((step as u64) << 32, Ordering::Relaxed);
    }

    /// The next free part of `step` (of `parts`), if any.
    pub fn claim(&self, step: usize, parts: usize) -> Option<usize> {
        let mut cur = self.0.load(Ordering::Relaxed);
        loop {
            let (s, p) = ((cur >> 32) as usize, (cur & 0xffff_ffff) as usize);
            if s != step || p >= parts {
                return None;
            }
            match self
                .0
                .compare_exchange_weak(cur, cur + 1, Ordering::Relaxed, Ordering::Relaxed)
            {
                Ok(_) => return Some(p),
                Err(v) => cur = v,
            }
        }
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

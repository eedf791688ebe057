//! Keeping rayon's workers awake through a run of steps.
//!
//! A step has a few short parallel sections (the force loop's blocks, the integration, the
//! rebuild's chunks) between serial ones (the schedule, the change check, the rebuild's counting
//! sorts). Between sections rayon's idle workers go to sleep, and waking one through the kernel
//! takes as long as a block of the force loop on this project's VMs: the work of a section was
//! then mostly done by the thread that started it. While a [`KeepWarm`] lives, every other
//! worker instead runs a job that looks for work without sleeping (`rayon::yield_now` in a
//! loop), as OpenMP runtimes do with an active wait policy. Which thread runs which task never
//! changes a result (see `docs/performance.md`, Threads): this is about time only.

use crate::neighbour::PairBlocks;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// See [`limit_threads`].
static LIMIT: AtomicUsize = AtomicUsize::new(usize::MAX);

/// The threads a step's parallel sections use: the current rayon pool's, at most the limit of
/// a live [`ThreadLimit`]. Every parallel section asks here, never rayon directly.
pub fn threads() -> usize {
    rayon::current_num_threads().min(LIMIT.load(Ordering::Relaxed))
}

/// Whether two threads share the work of a single force-loop block of `particles` (its pairs,
/// the die wall pass, the integration): with more than one thread, from
/// [`PairBlocks::SPLIT_FROM`] particles. Every stage that shares it asks here, so that they and
/// the pollers of [`KeepWarm`] agree.
pub fn shares_one_block(particles: usize) -> bool {
    threads() > 1 && particles >= PairBlocks::SPLIT_FROM
}

/// Whether the force loop's blocks of `particles` are shared by exactly two threads that each
/// keep their particles from step to step (`forces::owned_halves`): with more than one block.
/// The integration then splits the particles where the force loop did.
pub fn owns_halves(particles: usize) -> bool {
    threads() == 2 && particles >= PairBlocks::SEVERAL_FROM
}

/// While alive, the steps use at most this many of the pool's threads (the others sleep): the
/// thread comparison of `sinterdem bench` times several counts on one pool in turn. It is one
/// setting for the process; the previous one returns when the guard is dropped.
#[derive(Debug)]
pub struct ThreadLimit {
    previous: usize,
}

/// Use at most `n` (≥ 1) threads until the returned guard is dropped.
pub fn limit_threads(n: usize) -> ThreadLimit {
    ThreadLimit {
        previous: LIMIT.swap(n.max(1), Ordering::Relaxed),
    }
}

impl Drop for ThreadLimit {
    fn drop(&mut self) {
        LIMIT.store(self.previous, Ordering::Relaxed);
    }
}

/// Wait until `ready` gives a value that another task of the same join provides: spin briefly
/// (it is usually done), then yield, since with more threads than cores the other task's thread
/// may be waiting for this one's core.
pub(crate) fn wait_until<T>(mut ready: impl FnMut() -> Option<T>) -> T {
    let mut spins = 0u32;
    loop {
        if let Some(value) = ready() {
            return value;
        }
        if spins < 4096 {
            spins += 1;
            std::hint::spin_loop();
        } else {
            std::thread::yield_now();
        }
    }
}

/// While alive, rayon's other workers poll for work instead of sleeping (only with more than
/// one thread; a single thread has nothing to keep awake).
#[derive(Debug)]
pub struct KeepWarm {
    stop: Arc<AtomicBool>,
}

impl KeepWarm {
    /// Start polling on the current pool's other workers for a run of steps of `particles`;
    /// `None` unless two threads share the force loop ([`shares_one_block`]: with one thread,
    /// or below [`PairBlocks::SPLIT_FROM`] particles, the pollers would only compete with the
    /// working thread).
    pub fn start(particles: usize) -> Option<Self> {
        if !shares_one_block(particles) {
            return None;
        }
        let threads = threads();
        let stop = Arc::new(AtomicBool::new(false));
        let origin = rayon::current_thread_index();
        for _ in 0..threads - 1 {
            let stop = Arc::clone(&stop);
            rayon::spawn(move || {
                // the starting thread itself may pick a poller up while it waits in a join:
                // it must return to its own work at once
                if rayon::current_thread_index() == origin {
                    return;
                }
                while !stop.load(Ordering::Relaxed) {
                    if rayon::yield_now() != Some(rayon::Yield::Executed) {
                        std::hint::spin_loop();
                    }
                }
            });
        }
        Some(KeepWarm { stop })
    }
}

impl Drop for KeepWarm {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_thread_limit_caps_the_pool_and_is_lifted_when_dropped() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        pool.install(|| {
            assert_eq!(threads(), 2);
            {
                let _one = limit_threads(1);
                assert_eq!(threads(), 1);
                assert!(
                    KeepWarm::start(1 << 20).is_none(),
                    "no poller for one thread"
                );
            }
            assert_eq!(threads(), 2);
        });
    }
}

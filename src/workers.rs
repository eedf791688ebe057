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
use std::sync::atomic::{AtomicBool, Ordering};

/// Whether `threads` threads share the work of a single force-loop block of `particles` (its
/// pairs, the die wall pass, the integration): with more than one thread, from
/// [`PairBlocks::SPLIT_FROM`] particles. Every stage that shares it asks here, so that they and
/// the pollers of [`KeepWarm`] agree.
pub fn shares_one_block(threads: usize, particles: usize) -> bool {
    threads > 1 && particles >= PairBlocks::SPLIT_FROM
}

/// Whether the force loop's blocks of `particles` are shared by exactly two (of `threads`) threads that each
/// keep their particles from step to step (`forces::owned_halves`): with more than one block.
/// The integration then splits the particles where the force loop did.
pub fn owns_halves(threads: usize, particles: usize) -> bool {
    threads == 2 && particles >= PairBlocks::SEVERAL_FROM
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
    /// Start polling on `threads − 1` of the current pool's other workers for a run of steps of
    /// `particles`; `None` unless two threads share the force loop ([`shares_one_block`]: with
    /// one thread, or below [`PairBlocks::SPLIT_FROM`] particles, the pollers would only
    /// compete with the working thread).
    pub fn start(threads: usize, particles: usize) -> Option<Self> {
        if !shares_one_block(threads, particles) {
            return None;
        }
        let threads = threads.min(rayon::current_num_threads());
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
    fn one_thread_has_no_poller_and_two_sharing_a_block_have_one() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        pool.install(|| {
            assert!(
                KeepWarm::start(1, 1 << 20).is_none(),
                "no poller for one thread"
            );
            assert!(
                KeepWarm::start(2, 16).is_none(),
                "no poller below a shared block"
            );
            assert!(KeepWarm::start(2, 1 << 20).is_some());
        });
    }
}

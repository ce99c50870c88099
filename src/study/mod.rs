//! Studies over many runs: speed against accuracy, stability where methods fail, the
//! dispersion coefficients of a cell against the Peclet number, and a medium's properties
//! from one command.

pub mod characterize;
pub mod converge;
pub mod dispersion_pe;
pub mod speed_accuracy;
pub mod stability;

/// `f` over `items`, `jobs` at a time, each call alone on one thread of its own (its own
/// one-thread rayon pool, so the solver's parallel loops run serially), results in the items'
/// order. Plain threads, not a rayon pool of `jobs`: a rayon worker that waits on another pool
/// steals its own pool's next item meanwhile, so nested pools ran several items at once on one
/// thread's share of the machine and their wall times did not compare.
pub fn one_thread_each<T: Sync, R: Send>(
    items: &[T],
    jobs: usize,
    f: &(dyn Fn(&T) -> R + Sync),
) -> Vec<R> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, items.len().max(1)) {
            scope.spawn(|| {
                let single = rayon::ThreadPoolBuilder::new()
                    .num_threads(1)
                    .build()
                    .expect("thread pool");
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(item) = items.get(i) else { break };
                    let r = single.install(|| f(item));
                    results.lock().expect("no worker panicked")[i] = Some(r);
                }
            });
        }
    });
    results
        .into_inner()
        .expect("no worker panicked")
        .into_iter()
        .map(|r| r.expect("every item ran"))
        .collect()
}

#[cfg(test)]
mod tests {
    /// Each call runs alone on its thread: never more than `jobs` at once, each seeing a
    /// one-thread pool, the results in order.
    #[test]
    fn one_thread_each_runs_jobs_at_a_time_in_order() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        let (running, most) = (AtomicUsize::new(0), AtomicUsize::new(0));
        let items: Vec<usize> = (0..12).collect();
        let out = super::one_thread_each(&items, 2, &|&i| {
            let now = running.fetch_add(1, Ordering::SeqCst) + 1;
            most.fetch_max(now, Ordering::SeqCst);
            std::thread::sleep(std::time::Duration::from_millis(5));
            running.fetch_sub(1, Ordering::SeqCst);
            (i * 10, rayon::current_num_threads())
        });
        assert!(most.load(Ordering::SeqCst) <= 2);
        assert_eq!(out, items.iter().map(|&i| (i * 10, 1)).collect::<Vec<_>>());
    }
}

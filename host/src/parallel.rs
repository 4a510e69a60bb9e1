//! Independent runs spread over the machine's cores, their results kept in
//! order: a closed-loop run depends on nothing but its inputs, so running
//! the suite's movements side by side changes no number.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

/// `work(0) … work(jobs − 1)`, in that order, computed on up to one
/// thread per core; `done(k)` is called on this thread as job k finishes
/// (in the order they finish).
pub fn map_ordered<T: Send>(jobs: usize, work: impl Fn(usize) -> T + Sync, mut done: impl FnMut(usize)) -> Vec<T> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(jobs);
    let mut out: Vec<Option<T>> = (0..jobs).map(|_| None).collect();
    if threads <= 1 {
        for (k, slot) in out.iter_mut().enumerate() {
            *slot = Some(work(k));
            done(k);
        }
    } else {
        let next = AtomicUsize::new(0);
        let (tx, rx) = mpsc::channel();
        std::thread::scope(|s| {
            for _ in 0..threads {
                let (tx, next, work) = (tx.clone(), &next, &work);
                s.spawn(move || loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= jobs || tx.send((k, work(k))).is_err() {
                        return;
                    }
                });
            }
            drop(tx);
            for (k, result) in rx {
                out[k] = Some(result);
                done(k);
            }
        });
    }
    out.into_iter().map(|r| r.expect("every job ran")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_keep_the_jobs_order_and_every_job_is_reported_once() {
        let mut seen = Vec::new();
        // Later jobs finish first, so completion order differs from job order.
        let out = map_ordered(
            9,
            |k| {
                std::thread::sleep(std::time::Duration::from_millis(9 - k as u64));
                k * k
            },
            |k| seen.push(k),
        );
        assert_eq!(out, (0..9).map(|k| k * k).collect::<Vec<_>>());
        seen.sort();
        assert_eq!(seen, (0..9).collect::<Vec<_>>());
        assert!(map_ordered(0, |k| k, |_| panic!("no jobs")).is_empty());
    }
}

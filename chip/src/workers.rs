//! Persistent threads for the spiking phase. Each worker always gets the
//! same shard, so its cores' state stays in that CPU's cache from step to
//! step (spawning threads per step moved half the chip between caches and
//! was slower than one thread). Each step, a worker's shard travels to it by
//! channel and comes back when done: no locks, no unsafe, no allocation.
//! Waiting spins briefly before blocking, because a step of a large network
//! takes tens of microseconds and waking a parked thread takes about as long.

use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam::channel::{bounded, Receiver, Sender, TryRecvError};

use crate::core::Board;
use crate::shard::Shard;

struct Job {
    t: u32,
    shard: Shard,
}

struct Worker {
    to: Sender<Job>,
    from: Receiver<Shard>,
    handle: Option<JoinHandle<()>>,
}

/// How long a waiting thread spins before it blocks.
const SPIN: Duration = Duration::from_micros(200);

/// Receives from `rx`, spinning for up to [`SPIN`] first.
fn recv_soon<T>(rx: &Receiver<T>) -> Option<T> {
    let start = Instant::now();
    loop {
        match rx.try_recv() {
            Ok(v) => return Some(v),
            Err(TryRecvError::Disconnected) => return None,
            Err(TryRecvError::Empty) if start.elapsed() < SPIN => std::hint::spin_loop(),
            Err(TryRecvError::Empty) => return rx.recv().ok(),
        }
    }
}

/// One thread per shard after the first (the caller's thread steps that).
pub struct Workers {
    board: Arc<Board>,
    owner: Arc<Vec<u16>>,
    workers: Vec<Worker>,
}

impl Workers {
    /// Threads for `shards` shards; `owner` maps each core to its shard.
    pub fn new(board: Arc<Board>, owner: &[u16], shards: usize) -> Self {
        let owner = Arc::new(owner.to_vec());
        let workers = (1..shards)
            .map(|_| {
                let (to, jobs) = bounded::<Job>(1);
                let (done, from) = bounded::<Shard>(1);
                let (board, owner) = (Arc::clone(&board), Arc::clone(&owner));
                let handle = std::thread::spawn(move || {
                    while let Some(mut job) = recv_soon(&jobs) {
                        job.shard.spiking_phase(&board, &owner, job.t);
                        if done.send(job.shard).is_err() {
                            break;
                        }
                    }
                });
                Worker { to, from, handle: Some(handle) }
            })
            .collect();
        Workers { board, owner, workers }
    }

    /// Runs the spiking phase of step `t` on every shard.
    pub fn spiking_phase(&mut self, shards: &mut [Shard], t: u32) {
        let (mine, theirs) = shards.split_first_mut().expect("at least one shard");
        for (w, shard) in self.workers.iter().zip(theirs.iter_mut()) {
            let job = Job { t, shard: std::mem::take(shard) };
            w.to.send(job).expect("worker threads live as long as the chip");
        }
        mine.spiking_phase(&self.board, &self.owner, t);
        for (w, shard) in self.workers.iter().zip(theirs) {
            *shard = recv_soon(&w.from).expect("a shard's spiking phase never panics");
        }
    }
}

impl Drop for Workers {
    fn drop(&mut self) {
        for w in &mut self.workers {
            // Closing the job channel ends the worker's loop.
            let (dead, _) = bounded(0);
            drop(std::mem::replace(&mut w.to, dead));
            if let Some(h) = w.handle.take() {
                let _ = h.join();
            }
        }
    }
}

//! Persistent threads for the spiking phase. Each worker always gets the
//! same shard, so its cores' state stays in that CPU's cache from step to
//! step (spawning threads per step moved half the chip between caches and
//! was slower than one thread). Each step, a worker's shard travels to it by
//! channel and comes back when done, with the time it took: no locks, no
//! unsafe, no allocation.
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
    /// Every core's shard (it changes when the shards are rebalanced).
    owner: Arc<Vec<u16>>,
}

struct Worker {
    to: Sender<Job>,
    /// The shard back, and how long its spiking phase took.
    from: Receiver<(Shard, Duration)>,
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
        let workers = (1..shards)
            .map(|_| {
                let (to, jobs) = bounded::<Job>(1);
                let (done, from) = bounded::<(Shard, Duration)>(1);
                let board = Arc::clone(&board);
                let handle = std::thread::spawn(move || {
                    while let Some(mut job) = recv_soon(&jobs) {
                        let start = Instant::now();
                        job.shard.spiking_phase(&board, &job.owner, job.t);
                        if done.send((job.shard, start.elapsed())).is_err() {
                            break;
                        }
                    }
                });
                Worker { to, from, handle: Some(handle) }
            })
            .collect();
        Workers { board, owner: Arc::new(owner.to_vec()), workers }
    }

    /// The cores' shards after the shards were split anew.
    pub fn set_owner(&mut self, owner: &[u16]) {
        self.owner = Arc::new(owner.to_vec());
    }

    /// Runs the spiking phase of step `t` on every shard, adding the time
    /// each took to `busy` (one per shard).
    pub fn spiking_phase(&mut self, shards: &mut [Shard], t: u32, busy: &mut [Duration]) {
        let (mine, theirs) = shards.split_first_mut().expect("at least one shard");
        for (w, shard) in self.workers.iter().zip(theirs.iter_mut()) {
            let job = Job { t, shard: std::mem::take(shard), owner: Arc::clone(&self.owner) };
            w.to.send(job).expect("worker threads live as long as the chip");
        }
        let start = Instant::now();
        mine.spiking_phase(&self.board, &self.owner, t);
        busy[0] += start.elapsed();
        for ((w, shard), busy) in self.workers.iter().zip(theirs).zip(&mut busy[1..]) {
            let (back, took) = recv_soon(&w.from).expect("a shard's spiking phase never panics");
            *shard = back;
            *busy += took;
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

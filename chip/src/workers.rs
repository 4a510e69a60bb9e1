//! Persistent threads for the spiking phase. Each worker always gets the
//! same cores, so their state stays in that CPU's cache from step to step
//! (spawning threads per step moved half the chip between caches and was
//! slower than one thread). Each step, a worker's cores travel to it by
//! channel in a reused buffer and come back when done: no locks, no unsafe,
//! no allocation after the first step.

use std::sync::Arc;
use std::thread::JoinHandle;

use crossbeam::channel::{bounded, Receiver, Sender};

use crate::core::{CoreConfig, CoreState};

struct Job {
    t: u32,
    first: usize,
    states: Vec<CoreState>,
}

struct Worker {
    to: Sender<Job>,
    from: Receiver<Vec<CoreState>>,
    handle: Option<JoinHandle<()>>,
    buffer: Vec<CoreState>,
}

/// A fixed split of the cores over `threads` threads (the caller's thread
/// takes the first share).
pub struct Workers {
    configs: Arc<Vec<CoreConfig>>,
    /// Start index of each share; share k is `bounds[k]..bounds[k + 1]`.
    bounds: Vec<usize>,
    workers: Vec<Worker>,
}

impl Workers {
    /// Splits the cores into `threads` shares of about equal compartment count.
    pub fn new(configs: Arc<Vec<CoreConfig>>, threads: usize) -> Self {
        let total: usize = configs.iter().map(|c| c.n_cx).sum();
        let mut bounds = vec![0];
        let mut acc = 0;
        for (i, c) in configs.iter().enumerate() {
            acc += c.n_cx;
            if bounds.len() < threads && acc * threads >= total * bounds.len() && i + 1 < configs.len() {
                bounds.push(i + 1);
            }
        }
        bounds.push(configs.len());
        let workers = (1..bounds.len() - 1)
            .map(|_| {
                let (to, jobs) = bounded::<Job>(1);
                let (done, from) = bounded::<Vec<CoreState>>(1);
                let cfgs = Arc::clone(&configs);
                let handle = std::thread::spawn(move || {
                    while let Ok(mut job) = jobs.recv() {
                        for (i, st) in job.states.iter_mut().enumerate() {
                            st.spiking_phase(&cfgs[job.first + i], job.t);
                        }
                        if done.send(job.states).is_err() {
                            break;
                        }
                    }
                });
                Worker { to, from, handle: Some(handle), buffer: Vec::new() }
            })
            .collect();
        Workers { configs, bounds, workers }
    }

    /// Runs the spiking phase of step `t` on every core.
    pub fn spiking_phase(&mut self, states: &mut Vec<CoreState>, t: u32) {
        // Hand out the shares from the last one backwards, so that each
        // `drain(start..)` takes exactly one share off the end.
        for (k, w) in self.workers.iter_mut().enumerate().rev() {
            let (start, _) = (self.bounds[k + 1], self.bounds[k + 2]);
            let mut buf = std::mem::take(&mut w.buffer);
            buf.extend(states.drain(start..));
            w.to.send(Job { t, first: start, states: buf }).expect("worker threads live as long as the chip");
        }
        for (i, st) in states.iter_mut().enumerate() {
            st.spiking_phase(&self.configs[i], t);
        }
        for w in &mut self.workers {
            let mut back = w.from.recv().expect("a core's spiking phase never panics");
            states.append(&mut back);
            w.buffer = back;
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

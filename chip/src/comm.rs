//! How the ranks of a distributed run talk: three collectives over 32-bit
//! words, in the same order on every rank. [`LocalComm`] runs ranks as
//! threads of one process (for tests and for trying a split without MPI);
//! with the `mpi` feature, `MpiComm` runs them as MPI processes.

use crossbeam::channel::{unbounded, Receiver, Sender};

/// The collectives a distributed board uses. Every rank calls the same
/// collectives in the same order; a peer that is gone ends the process
/// (MPI's own behaviour) or, for [`LocalComm`], panics the thread.
pub trait Comm: Send {
    /// This rank, 0 … size − 1.
    fn rank(&self) -> usize;
    /// Ranks in the run.
    fn size(&self) -> usize;
    /// Sends `send[r]` to each rank r; `recv[r]` becomes what rank r sent
    /// here (`send[rank]` is ignored and `recv[rank]` left empty).
    fn all_to_all(&mut self, send: &[Vec<u32>], recv: &mut [Vec<u32>]);
    /// Rank 0's `buf` becomes every rank's `buf`.
    fn broadcast(&mut self, buf: &mut Vec<u32>);
    /// On rank 0, `recv[r]` becomes rank r's `send` (`recv[0]` its own);
    /// elsewhere `recv` is left alone.
    fn gather(&mut self, send: &[u32], recv: &mut [Vec<u32>]);
}

/// Ranks as threads of one process, joined by channels.
pub struct LocalComm {
    rank: usize,
    to: Vec<Sender<Vec<u32>>>,
    from: Vec<Receiver<Vec<u32>>>,
}

impl LocalComm {
    /// `n` connected ranks, to be moved to one thread each.
    pub fn group(n: usize) -> Vec<LocalComm> {
        // channel[i][j] carries i → j.
        let mut senders: Vec<Vec<Sender<Vec<u32>>>> = (0..n).map(|_| Vec::new()).collect();
        let mut receivers: Vec<Vec<Receiver<Vec<u32>>>> = (0..n).map(|_| Vec::new()).collect();
        for s in senders.iter_mut() {
            for r in receivers.iter_mut() {
                let (tx, rx) = unbounded();
                s.push(tx);
                r.push(rx);
            }
        }
        senders.into_iter().zip(receivers).enumerate().map(|(rank, (to, from))| LocalComm { rank, to, from }).collect()
    }

    fn send(&self, to: usize, words: Vec<u32>) {
        self.to[to].send(words).expect("a rank of the local group is gone");
    }

    fn recv(&self, from: usize) -> Vec<u32> {
        self.from[from].recv().expect("a rank of the local group is gone")
    }
}

impl Comm for LocalComm {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.to.len()
    }

    fn all_to_all(&mut self, send: &[Vec<u32>], recv: &mut [Vec<u32>]) {
        for (r, words) in send.iter().enumerate() {
            if r != self.rank {
                self.send(r, words.clone());
            }
        }
        for (r, slot) in recv.iter_mut().enumerate() {
            if r != self.rank {
                *slot = self.recv(r);
            }
        }
    }

    fn broadcast(&mut self, buf: &mut Vec<u32>) {
        if self.rank == 0 {
            for r in 1..self.size() {
                self.send(r, buf.clone());
            }
        } else {
            *buf = self.recv(0);
        }
    }

    fn gather(&mut self, send: &[u32], recv: &mut [Vec<u32>]) {
        if self.rank == 0 {
            recv[0] = send.to_vec();
            for (r, slot) in recv.iter_mut().enumerate().skip(1) {
                *slot = self.recv(r);
            }
        } else {
            self.send(0, send.to_vec());
        }
    }
}

#[cfg(feature = "mpi")]
pub use self::mpi_comm::MpiComm;

#[cfg(feature = "mpi")]
mod mpi_comm {
    use mpi::datatype::{Partition, PartitionMut};
    use mpi::topology::{Communicator, SimpleCommunicator};
    use mpi::traits::*;
    use mpi::Count;

    /// Ranks as MPI processes (`mpirun -n R …`).
    pub struct MpiComm {
        world: SimpleCommunicator,
    }

    // SAFETY of Send: the communicator is used by one thread at a time (the
    // chip that owns it); MPI is initialised with at least funneled threading.
    unsafe impl Send for MpiComm {}

    impl MpiComm {
        /// The world communicator of an initialised MPI universe.
        pub fn new(universe: &mpi::environment::Universe) -> Self {
            MpiComm { world: universe.world() }
        }
    }

    fn displacements(counts: &[Count]) -> Vec<Count> {
        counts.iter().scan(0, |acc, &c| Some(std::mem::replace(acc, *acc + c))).collect()
    }

    impl super::Comm for MpiComm {
        fn rank(&self) -> usize {
            self.world.rank() as usize
        }

        fn size(&self) -> usize {
            self.world.size() as usize
        }

        fn all_to_all(&mut self, send: &[Vec<u32>], recv: &mut [Vec<u32>]) {
            let me = self.rank();
            let send_counts: Vec<Count> =
                send.iter().enumerate().map(|(r, s)| if r == me { 0 } else { s.len() as Count }).collect();
            let mut recv_counts = vec![0 as Count; send.len()];
            self.world.all_to_all_into(&send_counts[..], &mut recv_counts[..]);
            let flat: Vec<u32> =
                send.iter().enumerate().filter(|(r, _)| *r != me).flat_map(|(_, s)| s.iter().copied()).collect();
            let mut flat_recv = vec![0u32; recv_counts.iter().map(|&c| c as usize).sum()];
            {
                let send_displs = displacements(&send_counts);
                let recv_displs = displacements(&recv_counts);
                let p = Partition::new(&flat[..], &send_counts[..], &send_displs[..]);
                let mut q = PartitionMut::new(&mut flat_recv[..], &recv_counts[..], &recv_displs[..]);
                self.world.all_to_all_varcount_into(&p, &mut q);
            }
            let mut at = 0;
            for (r, slot) in recv.iter_mut().enumerate() {
                let n = recv_counts[r] as usize;
                slot.clear();
                slot.extend_from_slice(&flat_recv[at..at + n]);
                at += n;
            }
        }

        fn broadcast(&mut self, buf: &mut Vec<u32>) {
            let root = self.world.process_at_rank(0);
            let mut len = buf.len() as u64;
            root.broadcast_into(&mut len);
            buf.resize(len as usize, 0);
            root.broadcast_into(&mut buf[..]);
        }

        fn gather(&mut self, send: &[u32], recv: &mut [Vec<u32>]) {
            let root = self.world.process_at_rank(0);
            let n = send.len() as Count;
            if self.rank() == 0 {
                let mut counts = vec![0 as Count; self.size()];
                root.gather_into_root(&n, &mut counts[..]);
                let displs = displacements(&counts);
                let mut flat = vec![0u32; counts.iter().map(|&c| c as usize).sum()];
                {
                    let mut q = PartitionMut::new(&mut flat[..], &counts[..], &displs[..]);
                    root.gather_varcount_into_root(send, &mut q);
                }
                for (r, slot) in recv.iter_mut().enumerate() {
                    let (a, b) = (displs[r] as usize, (displs[r] + counts[r]) as usize);
                    slot.clear();
                    slot.extend_from_slice(&flat[a..b]);
                }
            } else {
                root.gather_into(&n);
                root.gather_varcount_into(send);
            }
        }
    }
}

//! A board split over ranks (processes, or threads with [`LocalComm`]):
//! each rank steps the cores of its chips and, at every step, the spikes
//! that cross a rank boundary travel in one all-to-all exchange. SNIPs and
//! the host's side stay on rank 0, which owns the management core and the
//! channels. Results are bit-identical to one process.
//!
//! **Assignment.** The image's chips, in chip order, are split into `R`
//! runs of whole chips with about equal compartment counts; rank r steps
//! run r. An image's cores must be in chip order (the compiler's are).
//!
//! **Per step** (rank 0 leads, every other rank follows in [`follow`]):
//!
//! 1. rank 0 broadcasts the step command with the host's and the SNIPs'
//!    writes to other ranks' compartments since the last step (bias writes,
//!    spike-counter clears, injected spikes); their owners apply them;
//! 2. every rank runs the spiking phase of its own cores;
//! 3. spikes for other ranks' cores are exchanged (one all-to-all, sized by
//!    what crosses: a route is two words, a single synapse two);
//! 4. the *touch set*, the compartments rank 0 may read (the image's named
//!    compartments, ports and probes, plus whatever the host asks to probe),
//!    is gathered to rank 0, with each core's counts for the timing model;
//! 5. rank 0 runs the management phase (SNIPs) and the barrier.
//!
//! A SNIP that reads another rank's compartment outside the touch set gets
//! an error rather than a stale value.

use std::ops::Range;
use std::time::Duration;

pub use crate::comm::{Comm, LocalComm};
use crate::core::CoreCounts;
use crate::image::Image;
use crate::types::CxAddr;

/// Commands rank 0 broadcasts; the first word of every broadcast.
pub(crate) mod cmd {
    pub const STEP: u32 = 1;
    pub const RESET: u32 = 2;
    pub const TOUCH: u32 = 3;
    pub const SYNC_ALL: u32 = 4;
    pub const LOAD: u32 = 5;
    pub const EXIT: u32 = 6;
    pub const TIMING: u32 = 7;
}

/// Writes from rank 0 to other ranks' compartments, four words each.
pub(crate) mod op {
    /// [BIAS, core, cx, mant as u16 | exp << 16]
    pub const BIAS: u32 = 1;
    /// [COUNT, core, cx, value]
    pub const COUNT: u32 = 2;
    /// [INJECT, core, axon, 0]
    pub const INJECT: u32 = 3;
}

/// Most ranks a board is split over.
pub const MAX_RANKS: usize = 1024;

/// Why a board cannot be split.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SplitError {
    /// No ranks, or more than [`MAX_RANKS`].
    #[error("{ranks} ranks for an image on {chips} chip(s): a board runs on 1 to 1024 ranks")]
    TooManyRanks {
        /// Ranks asked for.
        ranks: usize,
        /// Chips the image uses.
        chips: usize,
    },
    /// The image's cores are not in chip order.
    #[error("image '{0}': its cores are not in chip order, so they cannot be split by chip")]
    NotInChipOrder(String),
}

/// The first core index of each rank's run of whole chips, then the core
/// count: chips in order, split into `ranks` runs of about equal
/// compartment count. With more ranks than chips, the ranks past the last
/// chip hold none (they take part in the exchange with nothing to step).
pub fn assign(image: &Image, ranks: usize) -> Result<Vec<usize>, SplitError> {
    if image.cores.windows(2).any(|w| w[0].addr.chip > w[1].addr.chip) {
        return Err(SplitError::NotInChipOrder(image.name.clone()));
    }
    // (first core, compartments) of each chip in use.
    let mut chips: Vec<(usize, usize)> = Vec::new();
    for (i, c) in image.cores.iter().enumerate() {
        match chips.last_mut() {
            Some(last) if image.cores[last.0].addr.chip == c.addr.chip => last.1 += c.compartments.len(),
            _ => chips.push((i, c.compartments.len())),
        }
    }
    if ranks == 0 || ranks > MAX_RANKS {
        return Err(SplitError::TooManyRanks { ranks, chips: chips.len() });
    }
    let total: usize = chips.iter().map(|c| c.1).sum::<usize>().max(1);
    let mut bounds = vec![0];
    let mut acc = 0;
    for (k, &(_, n)) in chips.iter().enumerate() {
        acc += n;
        let left_chips = chips.len() - (k + 1);
        let left_ranks = ranks - bounds.len();
        let due = acc * ranks >= total * bounds.len() || left_chips == left_ranks;
        if bounds.len() < ranks && due && k + 1 < chips.len() {
            bounds.push(chips[k + 1].0);
        }
    }
    bounds.resize(ranks, image.cores.len());
    bounds.push(image.cores.len());
    Ok(bounds)
}

/// A distributed chip's share of the board and its traffic.
pub(crate) struct Dist {
    pub comm: Box<dyn Comm>,
    pub rank: usize,
    /// First core of each rank, then the core count.
    pub bounds: Vec<usize>,
    /// Compartments rank 0 may read, as (core index, compartment), sorted.
    pub touch: Vec<(u32, u16)>,
    /// Rank 0: writes to other ranks' compartments, for the next step.
    pub ops: Vec<u32>,
    /// Whether ranks send their cores' counts (the timing model is on).
    pub timing: bool,
    /// Rank 0: other ranks' cores' counts in the last step.
    pub remote_counts: Vec<CoreCounts>,
    /// Rank 0: other ranks' cores' (spikes, synaptic operations).
    pub remote_activity: Vec<(u32, u32)>,
    /// Wall-clock time spent in the exchange collectives.
    pub exchange_time: Duration,
    /// Words sent by this rank in the spike exchange, in the last step.
    pub exchanged_words: u64,
    /// Rank 0: words sent by all ranks in the last step's spike exchange.
    pub total_exchanged_words: u64,
    pub send: Vec<Vec<u32>>,
    pub recv: Vec<Vec<u32>>,
    /// Rank 0, until the comm is handed back: tell the others to exit on drop.
    pub lead: bool,
    /// Rank 0 holds every compartment's state (after a full sync, until the next step).
    pub all_synced: bool,
}

impl Drop for Dist {
    fn drop(&mut self) {
        if self.lead {
            self.comm.broadcast(&mut vec![cmd::EXIT]);
        }
    }
}

impl Dist {
    pub fn new(comm: Box<dyn Comm>, bounds: Vec<usize>, touch: Vec<(u32, u16)>) -> Self {
        let (rank, n) = (comm.rank(), comm.size());
        let cores = *bounds.last().expect("bounds end with the core count");
        Dist {
            comm,
            rank,
            bounds,
            touch,
            ops: Vec::new(),
            timing: false,
            remote_counts: vec![CoreCounts::default(); cores],
            remote_activity: vec![(0, 0); cores],
            exchange_time: Duration::ZERO,
            exchanged_words: 0,
            total_exchanged_words: 0,
            send: vec![Vec::new(); n],
            recv: vec![Vec::new(); n],
            lead: rank == 0,
            all_synced: false,
        }
    }

    /// The comm, leaving a stand-in; the others are not told to exit.
    pub fn take_comm(&mut self) -> Box<dyn Comm> {
        self.lead = false;
        std::mem::replace(&mut self.comm, Box::new(Detached))
    }

    /// The cores rank `r` steps.
    pub fn cores_of(&self, r: usize) -> Range<usize> {
        self.bounds[r]..self.bounds[r + 1]
    }

    /// The rank that steps core `c`.
    pub fn rank_of(&self, c: usize) -> usize {
        self.bounds.partition_point(|&b| b <= c) - 1
    }

    /// Whether this rank steps core `c`.
    pub fn owns(&self, c: usize) -> bool {
        self.cores_of(self.rank).contains(&c)
    }

    /// Whether rank 0 may read compartment `i` of core `c`.
    pub fn touches(&self, c: usize, i: usize) -> bool {
        self.owns(c) || self.all_synced || self.touch.binary_search(&(c as u32, i as u16)).is_ok()
    }

    /// Rank 0 broadcasts `words` (a command); elsewhere, receives it.
    pub fn broadcast(&mut self, words: &mut Vec<u32>) {
        let t = std::time::Instant::now();
        self.comm.broadcast(words);
        self.exchange_time += t.elapsed();
    }
}

/// The touch set an image starts with: its named compartments, bias ports
/// and spike probes, as (core index, compartment), sorted.
pub(crate) fn image_touch(image: &Image, core_of: impl Fn(CxAddr) -> Option<usize>) -> Vec<(u32, u16)> {
    let mut t: Vec<(u32, u16)> = image
        .symbols
        .iter()
        .chain(&image.bias_ports)
        .chain(&image.spike_probes)
        .filter_map(|s| core_of(s.cx).map(|c| (c as u32, s.cx.cx)))
        .collect();
    t.sort_unstable();
    t.dedup();
    t
}

/// Image bytes as words for a broadcast: the byte count, then the bytes.
pub(crate) fn bytes_to_words(bytes: &[u8], out: &mut Vec<u32>) {
    out.push(bytes.len() as u32);
    out.extend(bytes.chunks(4).map(|c| {
        let mut w = [0u8; 4];
        w[..c.len()].copy_from_slice(c);
        u32::from_le_bytes(w)
    }));
}

/// The bytes [`bytes_to_words`] packed.
pub(crate) fn words_to_bytes(words: &[u32]) -> Option<Vec<u8>> {
    let n = *words.first()? as usize;
    let mut bytes: Vec<u8> = words.get(1..)?.iter().flat_map(|w| w.to_le_bytes()).collect();
    (bytes.len() >= n).then(|| {
        bytes.truncate(n);
        bytes
    })
}

/// What a following rank did when rank 0 finished.
#[derive(Debug, thiserror::Error)]
pub enum FollowError {
    /// Rank 0 sent an image this rank could not load (rank 0 loaded it,
    /// so the ranks disagree about the registry or the build).
    #[error("rank {rank}: the image from rank 0 does not load here: {err}")]
    Image {
        /// This rank.
        rank: usize,
        /// Why.
        err: String,
    },
    /// Rank 0 sent something this build does not understand.
    #[error("rank {rank}: command {cmd} from rank 0 is not one this build knows (are all ranks the same binary?)")]
    Protocol {
        /// This rank.
        rank: usize,
        /// The command word.
        cmd: u32,
    },
}

/// The loop of every rank but 0: loads, steps, resets and syncs as rank 0
/// says, until rank 0 sends its exit command (see [`Leader`]).
pub fn follow(mut comm: Box<dyn Comm>, registry: &crate::SnipRegistry) -> Result<(), FollowError> {
    let rank = comm.rank();
    let mut chip: Option<crate::Chip> = None;
    let mut buf = Vec::new();
    loop {
        match chip.as_mut() {
            Some(c) => c.dist_mut().broadcast(&mut buf),
            None => comm.broadcast(&mut buf),
        }
        let (&cmd, rest) = buf.split_first().ok_or(FollowError::Protocol { rank, cmd: 0 })?;
        match cmd {
            cmd::EXIT => return Ok(()),
            cmd::LOAD => {
                if let Some(old) = chip.take() {
                    comm = old.into_comm().expect("a distributed chip holds its comm");
                }
                let bytes = words_to_bytes(rest).ok_or(FollowError::Protocol { rank, cmd })?;
                let image = Image::from_bytes(&bytes).map_err(|e| FollowError::Image { rank, err: e.to_string() })?;
                let c =
                    crate::Chip::join(&image, registry, comm).map_err(|(e, _)| FollowError::Image { rank, err: e })?;
                // Placeholder comm until the chip hands it back.
                comm = Box::new(Detached);
                chip = Some(c);
            }
            _ => match chip.as_mut() {
                Some(c) => c.follow_command(cmd, rest).map_err(|()| FollowError::Protocol { rank, cmd })?,
                None => return Err(FollowError::Protocol { rank, cmd }),
            },
        }
    }
}

/// A comm that is never used: stands in while a chip holds the real one.
struct Detached;

impl Comm for Detached {
    fn rank(&self) -> usize {
        unreachable!("a detached comm is never used")
    }
    fn size(&self) -> usize {
        unreachable!("a detached comm is never used")
    }
    fn all_to_all(&mut self, _: &[Vec<u32>], _: &mut [Vec<u32>]) {
        unreachable!("a detached comm is never used")
    }
    fn broadcast(&mut self, _: &mut Vec<u32>) {
        unreachable!("a detached comm is never used")
    }
    fn gather(&mut self, _: &[u32], _: &mut [Vec<u32>]) {
        unreachable!("a detached comm is never used")
    }
}

/// Rank 0's comm between chips, which tells the other ranks to exit when
/// dropped (so they never wait for a rank 0 that has finished).
pub struct Leader {
    comm: Option<Box<dyn Comm>>,
}

impl Leader {
    /// Rank 0's comm.
    pub fn new(comm: Box<dyn Comm>) -> Self {
        assert_eq!(comm.rank(), 0, "rank 0 leads");
        Leader { comm: Some(comm) }
    }

    /// Ranks in the run.
    pub fn ranks(&self) -> usize {
        self.comm.as_ref().map_or(1, |c| c.size())
    }

    /// Loads `image` on every rank, split by [`assign`].
    pub fn load(&mut self, image: &Image, registry: &crate::SnipRegistry) -> Result<crate::Chip, crate::ImageError> {
        let comm = self.comm.take().expect("the leader's comm is home between chips");
        crate::Chip::lead(image, registry, comm).map_err(|(e, comm)| {
            self.comm = Some(comm);
            e
        })
    }

    /// Takes the comm back from a chip made by [`Leader::load`].
    pub fn unload(&mut self, chip: crate::Chip) {
        if let Some(c) = chip.into_comm() {
            self.comm = Some(c);
        }
    }
}

impl Drop for Leader {
    fn drop(&mut self) {
        if let Some(c) = self.comm.as_mut() {
            c.broadcast(&mut vec![cmd::EXIT]);
        }
    }
}

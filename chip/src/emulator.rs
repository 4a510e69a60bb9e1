//! The emulated board: its cores, the mesh between them, the management
//! core's SNIPs and channels, and the timestep in chip order (spec §4):
//! spiking, pre-learning management, learning, management, barrier.

use crate::core::{Board, CoreConfig, CoreCounts, OverflowLog};
use crate::distributed::{cmd, op, Comm, Dist};
use crate::image::{ChannelDir, Image, ImageError, Stimulus, Symbol};
use crate::shard::Cores;
use crate::snip::{ChannelError, Channels, MgmtCounts, Phase, RunState, Snip, SnipCtx, SnipError, SnipRegistry};
use crate::spec::CORES_PER_CHIP;
use crate::timing::{CoreTiming, CostTable, StepTiming};
use crate::types::{AxonAddr, BiasExp, BiasMant, CoreAddr, CxAddr};
use crate::workers::Workers;
use std::sync::Arc;
use std::time::Duration;

/// Networks with fewer compartments than this step on one thread: below it,
/// starting a thread costs more than it saves (measured with `chipemu bench`).
pub const PARALLEL_MIN_CX: usize = 2_048;

/// What a loaded board costs in memory, next to what the chip itself spends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct MemoryUse {
    /// Compartments on the board.
    pub compartments: usize,
    /// Synapses on the board.
    pub synapses: usize,
    /// Bytes of compartment state, accumulators, queues and mail.
    pub state_bytes: usize,
    /// Bytes of configuration: dynamics tables, axon tables and routes.
    pub config_bytes: usize,
    /// Bytes of the synapse store.
    pub synapse_bytes: usize,
    /// Bytes the chip's own synapse memory uses for the same synapses (its
    /// 64-bit words).
    pub chip_synapse_bytes: usize,
}

impl MemoryUse {
    /// State and configuration per compartment.
    pub fn bytes_per_compartment(&self) -> f64 {
        (self.state_bytes + self.config_bytes) as f64 / self.compartments.max(1) as f64
    }

    /// Store bytes per synapse.
    pub fn bytes_per_synapse(&self) -> f64 {
        self.synapse_bytes as f64 / self.synapses.max(1) as f64
    }

    /// The chip's synapse-memory bytes per synapse.
    pub fn chip_bytes_per_synapse(&self) -> f64 {
        self.chip_synapse_bytes as f64 / self.synapses.max(1) as f64
    }
}

/// A SNIP failed during a step.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("SNIP '{snip}' failed at step {time_step}: {error}")]
pub struct SnipFault {
    /// The SNIP's name.
    pub snip: String,
    /// The step.
    pub time_step: u32,
    /// What went wrong.
    pub error: SnipError,
}

/// Compartments resolved for bulk reads ([`Chip::sampler`]), grouped by core.
#[derive(Debug, Clone)]
pub struct Sampler {
    /// (core index, [(compartment, output position)]) in the order given.
    by_core: Vec<(usize, Vec<(u16, u32)>)>,
    len: usize,
}

impl Sampler {
    /// Compartments sampled.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether it samples nothing.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// A compartment's state variable that [`Chip::sample`] reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    /// The synaptic current u.
    U,
    /// The voltage v.
    V,
    /// 1 if it spiked in the last step, else 0.
    Spike,
}

/// The host addressed something that is not on the chip.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AddrError {
    /// No such compartment.
    #[error("{0} does not exist on this chip")]
    Compartment(CxAddr),
    /// No such input axon.
    #[error("{0} does not exist on this chip")]
    Axon(AxonAddr),
    /// In a distributed run: a compartment of another rank that rank 0
    /// does not receive (not in the touch set).
    #[error("{0} is stepped by rank {1} and is not among the compartments rank 0 receives; probe it (Chip::touch)")]
    Remote(CxAddr, usize),
}

/// Where each configured core sits in the chip's core list: the one lookup
/// from a core or compartment address to state, shared by the host-side
/// accessors and [`SnipCtx`].
pub(crate) struct CoreTable(Vec<u32>);

impl CoreTable {
    fn new(image: &Image) -> Self {
        let mut table = vec![u32::MAX; image.chips as usize * CORES_PER_CHIP];
        for (i, c) in image.cores.iter().enumerate() {
            table[Self::slot(c.addr)] = i as u32;
        }
        CoreTable(table)
    }

    fn slot(a: CoreAddr) -> usize {
        a.chip as usize * CORES_PER_CHIP + a.core as usize
    }

    /// Index of the core at `a`, if it is configured.
    pub(crate) fn core(&self, a: CoreAddr) -> Option<usize> {
        let i = *self.0.get(Self::slot(a))?;
        (i != u32::MAX).then_some(i as usize)
    }

    /// (core index, compartment index) of `cx`, if the compartment exists.
    pub(crate) fn locate(&self, cx: CxAddr, configs: &[CoreConfig]) -> Option<(usize, usize)> {
        let c = self.core(cx.core)?;
        ((cx.cx as usize) < configs[c].n_cx).then_some((c, cx.cx as usize))
    }
}

struct LoadedSnip {
    name: String,
    snip: Box<dyn Snip>,
}

/// An emulated board of one or more chips, loaded with an image.
pub struct Chip {
    image: Image,
    board: Arc<Board>,
    cores: Cores,
    core_table: CoreTable,
    snips: Vec<LoadedSnip>,
    registry: SnipRegistry,
    channels: Channels,
    stimuli: Vec<Stimulus>,
    next_stimulus: usize,
    time: u32,
    initialized: bool,
    threads: usize,
    parallel_min_cx: usize,
    total_cx: usize,
    workers: Option<Workers>,
    balance: Balance,
    mgmt: MgmtCounts,
    timing: Option<Timing>,
    /// Set when the board is split over ranks (see `distributed`).
    dist: Option<Dist>,
}

/// Each shard's spiking-phase time since its cores were last split, to
/// move cores from a thread that runs slower to one that runs faster (on
/// a shared machine, two CPUs' speeds can differ by half, and change).
#[derive(Debug, Default)]
struct Balance {
    busy: Vec<Duration>,
    steps: u32,
    /// The window before, if it asked for a new split.
    last: Option<Vec<Duration>>,
}

/// Steps and time of the first shard after which the split is judged:
/// long enough to average a shared machine's noise, short enough to
/// follow its changes.
const BALANCE_STEPS: u32 = 64;
const BALANCE_TIME: Duration = Duration::from_millis(20);

/// The cost model while it is on: the table, the last step, the run so far.
struct Timing {
    table: &'static CostTable,
    tiles: u64,
    chips: u64,
    last: StepTiming,
    total: StepTiming,
    steps: u64,
}

impl Chip {
    /// Validates `image` and loads it, resolving its SNIPs in `registry`.
    pub fn new(image: &Image, registry: &SnipRegistry) -> Result<Self, ImageError> {
        image.validate()?;
        let core_table = CoreTable::new(image);
        let lookup = |a: CoreAddr| core_table.core(a).expect("validate() checked every target core") as u32;
        let regions = crate::routing::layout(image).ok_or_else(|| ImageError::Invalid {
            element: format!("image '{}'", image.name),
            rule: format!(
                "its cores' dendritic accumulators (compartments × delay slots) pass the emulator's {} entries",
                crate::routing::MAX_ACC_ENTRIES
            ),
        })?;
        let board = Arc::new(Board::new(image, regions, lookup));
        let cores = Cores::new(image, &board);
        let channels = Channels::new(&image.channels);
        registry.check(image)?;
        let snips = image
            .snips
            .iter()
            .map(|name| LoadedSnip { name: name.clone(), snip: registry.create(name).expect("checked") })
            .collect();
        let mut stimuli = image.stimuli.clone();
        stimuli.sort_by_key(|s| s.time); // stable: same-step spikes keep image order
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        let mut chip = Chip {
            image: image.clone(),
            board,
            cores,
            core_table,
            snips,
            registry: registry.clone(),
            channels,
            stimuli,
            next_stimulus: 0,
            time: 0,
            initialized: false,
            threads,
            parallel_min_cx: PARALLEL_MIN_CX,
            total_cx: image.cores.iter().map(|c| c.compartments.len()).sum(),
            workers: None,
            balance: Balance::default(),
            mgmt: MgmtCounts::default(),
            timing: None,
            dist: None,
        };
        chip.set_threads(threads);
        Ok(chip)
    }

    // ---- a board split over ranks (see `distributed`) ------------------------

    /// Rank 0: sends `image` to every rank and loads its own share. On
    /// failure the comm comes back with the error.
    pub(crate) fn lead(
        image: &Image,
        registry: &SnipRegistry,
        mut comm: Box<dyn Comm>,
    ) -> Result<Chip, (ImageError, Box<dyn Comm>)> {
        if let Err(e) = image.validate().and_then(|()| registry.check(image)) {
            return Err((e, comm));
        }
        if let Err(e) = crate::distributed::assign(image, comm.size()) {
            return Err((
                ImageError::Invalid { element: format!("image '{}'", image.name), rule: e.to_string() },
                comm,
            ));
        }
        let mut words = vec![cmd::LOAD];
        crate::distributed::bytes_to_words(&image.to_bytes(), &mut words);
        comm.broadcast(&mut words);
        let element = format!("image '{}'", image.name);
        Chip::join(image, registry, comm).map_err(|(rule, c)| (ImageError::Invalid { element, rule }, c))
    }

    /// Every rank: loads `image` and keeps the share `assign` gives this rank.
    pub(crate) fn join(
        image: &Image,
        registry: &SnipRegistry,
        mut comm: Box<dyn Comm>,
    ) -> Result<Chip, (String, Box<dyn Comm>)> {
        let built = crate::distributed::assign(image, comm.size())
            .map_err(|e| e.to_string())
            .and_then(|bounds| Chip::new(image, registry).map(|c| (c, bounds)).map_err(|e| e.to_string()));
        // Every rank says whether it loaded, so that rank 0 goes on (and a
        // server answers) only once all have.
        let mut loaded = vec![Vec::new(); comm.size()];
        comm.gather(&[u32::from(built.is_err())], &mut loaded);
        let failed = loaded.iter().position(|s| s.first().is_some_and(|&f| f != 0));
        let (mut chip, bounds) = match (built, failed) {
            (Err(e), _) => return Err((e, comm)),
            (Ok(_), Some(r)) if comm.rank() == 0 => {
                return Err((format!("rank {r} could not load the image (its error is on its standard error)"), comm))
            }
            (Ok(b), _) => b,
        };
        chip.threads = 1;
        chip.workers = None;
        chip.cores.reshard_at(&bounds, 0);
        let touch = crate::distributed::image_touch(image, |cx| chip.core_table.core(cx.core));
        chip.dist = Some(Dist::new(comm, bounds, touch));
        Ok(chip)
    }

    /// The comm of a distributed chip (the other ranks keep waiting for
    /// rank 0's next command).
    pub(crate) fn into_comm(mut self) -> Option<Box<dyn Comm>> {
        self.dist.as_mut().map(Dist::take_comm)
    }

    pub(crate) fn dist_mut(&mut self) -> &mut Dist {
        self.dist.as_mut().expect("a distributed chip")
    }

    /// The ranks this board is split over (1 when it is not).
    pub fn ranks(&self) -> usize {
        self.dist.as_ref().map_or(1, |d| d.bounds.len() - 1)
    }

    /// Wall-clock time this rank has spent in the exchange collectives,
    /// and the words all ranks sent in the last step's spike exchange (on
    /// rank 0).
    pub fn exchange_stats(&self) -> (std::time::Duration, u64) {
        self.dist.as_ref().map_or((std::time::Duration::ZERO, 0), |d| (d.exchange_time, d.total_exchanged_words))
    }

    /// Adds `cxs` to the compartments rank 0 receives every step, so that
    /// the host can read them (probes); a no-op on an undivided board.
    pub fn touch(&mut self, cxs: &[CxAddr]) -> Result<(), AddrError> {
        if self.dist.is_none() {
            return Ok(());
        }
        let mut words = vec![cmd::TOUCH];
        for &cx in cxs {
            let (c, i) = self.locate(cx)?;
            words.extend([c as u32, i as u32]);
        }
        self.dist_mut().broadcast(&mut words);
        self.apply_touch(&words[1..]);
        Ok(())
    }

    fn apply_touch(&mut self, words: &[u32]) {
        let d = self.dist_mut();
        d.touch.extend(words.chunks_exact(2).map(|w| (w[0], w[1] as u16)));
        d.touch.sort_unstable();
        d.touch.dedup();
    }

    /// Brings every compartment's state, and every core's overflow log, to
    /// rank 0 (for a final state, a full dump or [`Chip::overflow`]); a
    /// no-op on an undivided board.
    pub fn sync_all(&mut self) {
        if self.dist.is_none() {
            return;
        }
        self.dist_mut().broadcast(&mut vec![cmd::SYNC_ALL]);
        self.gather_all();
    }

    fn gather_all(&mut self) {
        let Some(d) = self.dist.as_mut() else { return };
        let mine = d.cores_of(d.rank);
        let mut words = Vec::new();
        for c in mine {
            let st = self.cores.state(c);
            for i in 0..st.u.len() {
                words.extend([
                    st.u[i] as u32,
                    st.v[i] as u32,
                    st.spike_count[i],
                    st.refractory[i] as u32,
                    st.bias_mant[i] as u16 as u32 | (st.bias_exp[i] as u32) << 16,
                    u32::from(st.fired.binary_search(&(i as u16)).is_ok()),
                ]);
            }
            words.extend(overflow_words(&st.overflow));
        }
        let t = std::time::Instant::now();
        let d = self.dist.as_mut().expect("checked");
        let mut recv = std::mem::take(&mut d.recv);
        d.comm.gather(&words, &mut recv);
        d.exchange_time += t.elapsed();
        if d.rank == 0 {
            d.all_synced = true;
            for (r, words) in recv.iter().enumerate().skip(1) {
                let mut w = words.chunks_exact(6);
                for c in d.cores_of(r) {
                    let st = self.cores.state_mut(c);
                    st.fired.clear();
                    for i in 0..st.u.len() {
                        let x = w.next().expect("every rank sends its whole state");
                        st.u[i] = x[0] as i32;
                        st.v[i] = x[1] as i32;
                        st.spike_count[i] = x[2];
                        st.refractory[i] = x[3] as u8;
                        st.set_bias(i, x[4] as u16 as i16, (x[4] >> 16) as u8);
                        if x[5] != 0 {
                            st.fired.push(i as u16);
                        }
                    }
                    let o: Vec<u32> = w.by_ref().take(2).flatten().copied().collect();
                    st.overflow = overflow_from_words(o.try_into().expect("every rank sends its cores' logs"));
                }
            }
        }
        self.dist.as_mut().expect("checked").recv = recv;
    }

    /// A following rank: carries out rank 0's command `cmd` (`Err` if it
    /// is not one).
    pub(crate) fn follow_command(&mut self, command: u32, rest: &[u32]) -> Result<(), ()> {
        match command {
            cmd::STEP => {
                self.apply_ops(rest);
                self.step_parts().map_err(|_| ())
            }
            cmd::RESET => {
                self.reset_local();
                Ok(())
            }
            cmd::TOUCH => {
                self.apply_touch(rest);
                Ok(())
            }
            cmd::SYNC_ALL => {
                self.gather_all();
                Ok(())
            }
            cmd::TIMING => {
                self.dist_mut().timing = rest.first() == Some(&1);
                Ok(())
            }
            _ => Err(()),
        }
    }

    /// Applies rank 0's writes to this rank's compartments.
    fn apply_ops(&mut self, words: &[u32]) {
        let d = self.dist.as_ref().expect("distributed");
        let mine = d.cores_of(d.rank);
        for w in words.chunks_exact(4) {
            let c = w[1] as usize;
            if !mine.contains(&c) {
                continue;
            }
            let st = self.cores.state_mut(c);
            match w[0] {
                op::BIAS => st.set_bias(w[2] as usize, w[3] as u16 as i16, (w[3] >> 16) as u8),
                op::COUNT => st.spike_count[w[2] as usize] = w[3],
                op::INJECT => st.push_inbox(w[2] as u16),
                _ => {}
            }
        }
    }

    /// Rank 0: notes a write to another rank's compartment for the next step.
    fn remote_op(&mut self, c: usize, words: [u32; 4]) -> bool {
        match self.dist.as_mut() {
            Some(d) if !d.owns(c) => {
                d.ops.extend(words);
                true
            }
            _ => false,
        }
    }

    /// Spikes for other ranks out, spikes from them in.
    fn exchange_spikes(&mut self) {
        let d = self.dist.as_mut().expect("distributed");
        let (rank, n) = (d.rank, d.send.len());
        let (shard, _) = self.cores.shard_mut(rank);
        let mut sent = 0;
        for r in 0..n {
            if r != rank {
                shard.pack_mail(r, &mut d.send[r]);
                sent += d.send[r].len() as u64;
            }
        }
        let t = std::time::Instant::now();
        d.comm.all_to_all(&d.send, &mut d.recv);
        d.exchange_time += t.elapsed();
        d.exchanged_words = sent;
        for r in 0..n {
            if r != rank {
                shard.unpack_mail(r, &d.recv[r], &self.board).expect("the ranks of one run exchange well-formed mail");
            }
        }
    }

    /// Every rank's touched compartments (and core counts) to rank 0.
    fn gather_touch(&mut self) {
        let d = self.dist.as_mut().expect("distributed");
        let mine = d.cores_of(d.rank);
        let mut words = std::mem::take(&mut d.send[0]);
        words.clear();
        words.push(d.exchanged_words.min(u32::MAX as u64) as u32);
        for c in mine.clone() {
            let st = self.cores.state(c);
            let (spikes, syn_ops) = st.activity();
            words.extend([spikes, syn_ops]);
            if d.timing {
                let k = st.counts(&self.board.cores[c], &self.board);
                words.extend([
                    k.axons_in,
                    k.syn_ops,
                    k.delayed_syn_ops,
                    k.cx_updates,
                    k.update_slots,
                    k.active_updates,
                    k.spikes,
                    k.msgs_out,
                    k.hops_east_west,
                    k.hops_north_south,
                    k.chip_hops_east_west,
                    k.chip_hops_north_south,
                ]);
            }
        }
        let lo = d.touch.partition_point(|t| (t.0 as usize) < mine.start);
        let hi = d.touch.partition_point(|t| (t.0 as usize) < mine.end);
        for &(c, i) in &d.touch[lo..hi] {
            let st = self.cores.state(c as usize);
            let i = i as usize;
            let fired = st.fired.binary_search(&(i as u16)).is_ok();
            words.extend([st.u[i] as u32, st.v[i] as u32, st.spike_count[i], u32::from(fired)]);
        }
        let t = std::time::Instant::now();
        d.comm.gather(&words, &mut d.recv);
        d.exchange_time += t.elapsed();
        d.send[0] = words;
        if d.rank != 0 {
            return;
        }
        d.total_exchanged_words = d.exchanged_words;
        for r in 1..d.recv.len() {
            let cores = d.cores_of(r);
            let mut w = d.recv[r].iter().copied();
            let mut next = || w.next().expect("each rank sends what its share holds");
            d.total_exchanged_words += u64::from(next());
            for c in cores.clone() {
                d.remote_activity[c] = (next(), next());
                if d.timing {
                    let mut k = [0u32; 12];
                    k.iter_mut().for_each(|x| *x = next());
                    d.remote_counts[c] = CoreCounts {
                        axons_in: k[0],
                        syn_ops: k[1],
                        delayed_syn_ops: k[2],
                        cx_updates: k[3],
                        update_slots: k[4],
                        active_updates: k[5],
                        spikes: k[6],
                        msgs_out: k[7],
                        hops_east_west: k[8],
                        hops_north_south: k[9],
                        chip_hops_east_west: k[10],
                        chip_hops_north_south: k[11],
                    };
                }
                self.cores.state_mut(c).fired.clear();
            }
            let lo = d.touch.partition_point(|t| (t.0 as usize) < cores.start);
            let hi = d.touch.partition_point(|t| (t.0 as usize) < cores.end);
            for &(c, i) in &d.touch[lo..hi] {
                let st = self.cores.state_mut(c as usize);
                let i = i as usize;
                st.u[i] = next() as i32;
                st.v[i] = next() as i32;
                st.spike_count[i] = next();
                if next() != 0 {
                    st.fired.push(i as u16);
                }
            }
        }
    }

    /// The loaded image.
    pub fn image(&self) -> &Image {
        &self.image
    }

    /// Threads the spiking phase may use (1 = always sequential). Networks
    /// under the parallel threshold step on one thread whatever this says.
    /// Results do not depend on it.
    pub fn set_threads(&mut self, threads: usize) {
        if self.dist.is_some() {
            return; // one thread per rank
        }
        self.threads = threads.max(1);
        self.workers = None;
        self.balance = Balance::default();
        let parallel = self.total_cx >= self.parallel_min_cx;
        let shards = if parallel { self.threads.min(self.board.cores.len()) } else { 1 };
        self.cores.reshard(&self.board, shards, self.time);
    }

    /// Networks with fewer compartments than `cx` step on one thread
    /// (default [`PARALLEL_MIN_CX`]); 0 splits any network over the threads,
    /// which is how the tests check that splitting never changes a result.
    pub fn set_parallel_threshold(&mut self, cx: usize) {
        self.parallel_min_cx = cx;
        self.set_threads(self.threads);
    }

    /// Steps completed.
    pub fn time(&self) -> u32 {
        self.time
    }

    /// Back to the state just after loading: zero state, image biases, empty channels.
    pub fn reset(&mut self) {
        if let Some(d) = self.dist.as_mut() {
            d.broadcast(&mut vec![cmd::RESET]);
        }
        self.reset_local();
    }

    /// Resets this rank's share; on a distributed board every rank then
    /// reports, so that rank 0 goes on only once all have reset.
    fn reset_local(&mut self) {
        self.rebuild();
        if let Some(d) = self.dist.as_mut() {
            let mut done = std::mem::take(&mut d.recv);
            d.comm.gather(&[0], &mut done);
            d.recv = done;
        }
    }

    fn rebuild(&mut self) {
        if let Some(mut d) = self.dist.take() {
            let fresh = Chip::new(&self.image, &self.registry).expect("the image was valid when loaded");
            let timing = self.timing.as_ref().map(|t| t.table);
            *self = fresh;
            self.threads = 1;
            self.cores.reshard_at(&d.bounds, 0);
            d.ops.clear();
            self.dist = Some(d);
            self.set_timing_local(timing);
            return;
        }
        let fresh = Chip::new(&self.image, &self.registry).expect("the image was valid when loaded");
        let (threads, min_cx, table) = (self.threads, self.parallel_min_cx, self.timing.as_ref().map(|t| t.table));
        *self = fresh;
        self.parallel_min_cx = min_cx;
        self.set_threads(threads);
        self.set_timing(table);
    }

    fn locate(&self, cx: CxAddr) -> Result<(usize, usize), AddrError> {
        self.core_table.locate(cx, &self.board.cores).ok_or(AddrError::Compartment(cx))
    }

    /// Like `locate`, for reading state: on a distributed board, only what
    /// rank 0 receives.
    fn locate_read(&self, cx: CxAddr) -> Result<(usize, usize), AddrError> {
        let (c, i) = self.locate(cx)?;
        match &self.dist {
            Some(d) if !d.touches(c, i) => Err(AddrError::Remote(cx, d.rank_of(c))),
            _ => Ok((c, i)),
        }
    }

    /// Runs one timestep.
    pub fn step(&mut self) -> Result<(), SnipFault> {
        if let Some(d) = self.dist.as_mut() {
            let mut words = Vec::with_capacity(1 + d.ops.len());
            words.push(cmd::STEP);
            words.append(&mut d.ops);
            d.broadcast(&mut words);
        }
        self.step_parts()
    }

    /// The phases of one step (on a distributed board, every rank's part).
    fn step_parts(&mut self) -> Result<(), SnipFault> {
        if let Some(d) = self.dist.as_mut() {
            d.all_synced = false;
        }
        if !self.initialized {
            self.initialized = true;
            self.phase_management(Phase::Init)?;
        }
        self.time += 1;
        self.mgmt = MgmtCounts::default();
        self.phase_spiking();
        self.phase_management(Phase::PreLearnMgmt)?;
        self.phase_learning();
        self.phase_management(Phase::Mgmt)?;
        self.phase_barrier();
        self.rebalance();
        if let Some(t) = &mut self.timing {
            let dist = self.dist.as_ref();
            let cores = self.board.cores.iter().zip(self.cores.states()).enumerate().map(|(k, (c, s))| match dist {
                Some(d) if !d.owns(k) => (c.addr, d.remote_counts[k]),
                _ => (c.addr, s.counts(c, &self.board)),
            });
            t.last = t.table.step(cores, &self.mgmt, t.tiles, t.chips);
            t.total.accumulate(&t.last);
            t.steps += 1;
        }
        Ok(())
    }

    /// Turns the cost model on with `table` (or off with `None`); totals
    /// restart. The counts behind it are always kept, so this costs little.
    pub fn set_timing(&mut self, table: Option<&'static CostTable>) {
        if let Some(d) = self.dist.as_mut() {
            d.broadcast(&mut vec![cmd::TIMING, u32::from(table.is_some())]);
        }
        self.set_timing_local(table);
    }

    fn set_timing_local(&mut self, table: Option<&'static CostTable>) {
        if let Some(d) = self.dist.as_mut() {
            d.timing = table.is_some();
        }
        self.timing = table.map(|table| {
            let mut tiles: Vec<(u16, usize)> = self
                .board
                .cores
                .iter()
                .map(|c| (c.addr.chip, c.addr.core as usize / crate::spec::CORES_PER_TILE))
                .collect();
            tiles.sort_unstable();
            tiles.dedup();
            let mut chips: Vec<u16> = tiles.iter().map(|t| t.0).collect();
            chips.dedup();
            Timing {
                table,
                tiles: tiles.len() as u64,
                chips: chips.len() as u64,
                last: StepTiming::default(),
                total: StepTiming::default(),
                steps: 0,
            }
        });
    }

    /// The last step's modelled time and energy, when timing is on.
    pub fn step_timing(&self) -> Option<&StepTiming> {
        self.timing.as_ref().map(|t| &t.last)
    }

    /// Totals since timing was turned on, and the number of steps.
    pub fn timing_totals(&self) -> Option<(&StepTiming, u64)> {
        self.timing.as_ref().map(|t| (&t.total, t.steps))
    }

    /// Each core's modelled spiking phase in the last step, when timing is on.
    pub fn core_timings(&self) -> Vec<CoreTiming> {
        let Some(t) = &self.timing else { return Vec::new() };
        self.core_counts().map(|(addr, k)| t.table.core(addr, &k)).collect()
    }

    /// Runs `steps` timesteps.
    pub fn run(&mut self, steps: u32) -> Result<(), SnipFault> {
        for _ in 0..steps {
            self.step()?;
        }
        Ok(())
    }

    /// SPK: every core delivers last step's spikes and updates its compartments.
    fn phase_spiking(&mut self) {
        let t = self.time;
        if let Some(d) = &self.dist {
            let (shard, owner) = self.cores.shard_mut(d.rank);
            shard.spiking_phase(&self.board, owner, t);
            self.exchange_spikes();
            self.gather_touch();
            return;
        }
        let (shards, owner) = self.cores.shards_mut();
        if let [shard] = shards {
            shard.spiking_phase(&self.board, owner, t);
            return;
        }
        let board = &self.board;
        let workers = self.workers.get_or_insert_with(|| Workers::new(Arc::clone(board), owner, shards.len()));
        let b = &mut self.balance;
        b.busy.resize(shards.len(), Duration::ZERO);
        workers.spiking_phase(shards, t, &mut b.busy);
        b.steps += 1;
    }

    /// After a step: once a window of steps is over, splits the cores anew
    /// if the threads' speeds call for that in it and in the window before
    /// (one slow window is as often a neighbour's burst as a slow CPU).
    /// Results never depend on the split, so this changes only the time a
    /// step takes.
    fn rebalance(&mut self) {
        let b = &mut self.balance;
        if self.workers.is_none() || b.steps < BALANCE_STEPS || b.busy.first().is_none_or(|d| *d < BALANCE_TIME) {
            return;
        }
        let busy = std::mem::take(&mut b.busy);
        let wanted = self.split_for(&busy).is_some();
        match self.balance.last.take() {
            // Both windows ask for it: split by their sum.
            Some(last) if wanted => {
                let both: Vec<Duration> = busy.iter().zip(&last).map(|(a, b)| *a + *b).collect();
                self.rebalance_to(&both);
                self.balance = Balance::default();
            }
            _ => self.balance = Balance { last: wanted.then_some(busy), ..Balance::default() },
        }
    }

    /// The split that the shards' times `busy` over the same steps call
    /// for, if any ([`crate::shard::rebalanced`]).
    fn split_for(&self, busy: &[Duration]) -> Option<Vec<usize>> {
        let cores: Vec<usize> = self.board.cores.iter().map(|c| c.n_cx).collect();
        crate::shard::rebalanced(&cores, &self.cores.bounds(), busy)
    }

    /// Splits the cores for shards that took `busy` over the same steps.
    fn rebalance_to(&mut self, busy: &[Duration]) -> bool {
        let Some(bounds) = self.split_for(busy) else {
            return false;
        };
        self.cores.reshard_at(&bounds, self.time);
        let (_, owner) = self.cores.shards_mut();
        if let Some(w) = &mut self.workers {
            w.set_owner(owner);
        }
        true
    }

    /// LRN: images carry no learning rules, so there is nothing to update.
    fn phase_learning(&mut self) {}

    /// Runs the SNIPs attached to `phase` whose guard holds.
    fn phase_management(&mut self, phase: Phase) -> Result<(), SnipFault> {
        if self.snips.is_empty() || self.dist.as_ref().is_some_and(|d| d.rank != 0) {
            return Ok(());
        }
        let time_step = if phase == Phase::Init { 0 } else { self.time };
        let run = RunState { time_step };
        for loaded in &mut self.snips {
            if loaded.snip.phase() != phase || !loaded.snip.guard(&run) {
                continue;
            }
            self.mgmt.runs += 1;
            let mut ctx = SnipCtx {
                time_step,
                configs: &self.board.cores,
                states: &mut self.cores,
                cores: &self.core_table,
                channels: &mut self.channels,
                bias_ports: &self.image.bias_ports,
                spike_probes: &self.image.spike_probes,
                counts: &mut self.mgmt,
                dist: self.dist.as_mut(),
            };
            loaded.snip.run(&mut ctx).map_err(|error| SnipFault { snip: loaded.name.clone(), time_step, error })?;
        }
        Ok(())
    }

    /// Barrier: spikes of this step and stimuli stamped with it move to the
    /// input queues of the next step.
    fn phase_barrier(&mut self) {
        if self.dist.is_none() {
            self.cores.exchange(); // a distributed board exchanged its mail after the spiking phase
        }
        while let Some(s) = self.stimuli.get(self.next_stimulus) {
            if s.time > self.time {
                break;
            }
            let s = *s;
            self.next_stimulus += 1;
            if s.time == self.time {
                let c = self.core_table.core(s.axon.core).expect("validated");
                if self.dist.as_ref().is_none_or(|d| d.owns(c)) {
                    self.cores.state_mut(c).push_inbox(s.axon.axon);
                }
            }
        }
    }

    // ---- host-side access, between steps --------------------------------

    /// Whether `cx` is a compartment of the image whose state this rank
    /// can read and write (every compartment, unless the board is split
    /// over ranks).
    pub fn has_compartment(&self, cx: CxAddr) -> bool {
        self.locate_read(cx).is_ok()
    }

    /// Compartment `cx`'s current u.
    pub fn u(&self, cx: CxAddr) -> Result<i32, AddrError> {
        let (c, i) = self.locate_read(cx)?;
        Ok(self.cores.state(c).u[i])
    }

    /// Compartment `cx`'s voltage v.
    pub fn v(&self, cx: CxAddr) -> Result<i32, AddrError> {
        let (c, i) = self.locate_read(cx)?;
        Ok(self.cores.state(c).v[i])
    }

    /// Whether `cx` spiked in the last step.
    pub fn spiked(&self, cx: CxAddr) -> Result<bool, AddrError> {
        let (c, i) = self.locate_read(cx)?;
        Ok(self.cores.state(c).fired.binary_search(&(i as u16)).is_ok())
    }

    /// Compartment `cx`'s spike counter.
    pub fn spike_count(&self, cx: CxAddr) -> Result<u32, AddrError> {
        let (c, i) = self.locate_read(cx)?;
        Ok(self.cores.state(c).spike_count[i])
    }

    /// Resolves `cxs` once, for [`Chip::sample`] to read every step.
    pub fn sampler(&self, cxs: &[CxAddr]) -> Result<Sampler, AddrError> {
        let mut by_core: Vec<(usize, Vec<(u16, u32)>)> = Vec::new();
        for (k, &cx) in cxs.iter().enumerate() {
            let (c, i) = self.locate_read(cx)?;
            match by_core.last_mut() {
                Some((last, list)) if *last == c => list.push((i as u16, k as u32)),
                _ => by_core.push((c, vec![(i as u16, k as u32)])),
            }
        }
        Ok(Sampler { by_core, len: cxs.len() })
    }

    /// Writes `field` of the sampler's compartments into `out` (one value
    /// per compartment, in the order they were given).
    ///
    /// # Panics
    /// If `out` is not as long as the sampler, or the sampler was made for
    /// another image.
    pub fn sample(&self, sampler: &Sampler, field: Field, out: &mut [i32]) {
        assert_eq!(out.len(), sampler.len, "one output value per sampled compartment");
        for (c, list) in &sampler.by_core {
            let s = self.cores.state(*c);
            match field {
                Field::U => list.iter().for_each(|&(i, k)| out[k as usize] = s.u[i as usize]),
                Field::V => list.iter().for_each(|&(i, k)| out[k as usize] = s.v[i as usize]),
                Field::Spike => {
                    list.iter().for_each(|&(i, k)| out[k as usize] = i32::from(s.fired.binary_search(&i).is_ok()))
                }
            }
        }
    }

    /// Writes `cx`'s bias registers; effective from the next step.
    pub fn set_bias(&mut self, cx: CxAddr, mant: BiasMant, exp: BiasExp) -> Result<(), AddrError> {
        let (c, i) = self.locate(cx)?;
        self.cores.state_mut(c).set_bias(i, mant.get(), exp.get());
        let packed = mant.get() as u16 as u32 | (exp.get() as u32) << 16;
        self.remote_op(c, [op::BIAS, c as u32, i as u32, packed]);
        Ok(())
    }

    /// Sends a spike into `axon` as if stamped with the last completed step:
    /// it reaches the targets' u in the next step (plus the synapse delay).
    pub fn inject(&mut self, axon: AxonAddr) -> Result<(), AddrError> {
        match self.core_table.core(axon.core) {
            Some(c) if (axon.axon as usize) < self.board.cores[c].n_input_axons() => {
                match self.dist.as_mut() {
                    // A spike into another rank's core travels with the
                    // next step command, as an op its owner applies.
                    Some(d) if !d.owns(c) => d.ops.extend([op::INJECT, c as u32, axon.axon as u32, 0]),
                    _ => self.cores.state_mut(c).push_inbox(axon.axon),
                }
                Ok(())
            }
            _ => Err(AddrError::Axon(axon)),
        }
    }

    /// Host side of a channel: writes to a host → chip channel.
    pub fn write_channel(&mut self, name: &str, msg: &[u32]) -> Result<(), ChannelError> {
        self.channels.write(name, ChannelDir::ToChip, msg)
    }

    /// Host side of a channel: reads from a chip → host channel.
    pub fn read_channel(&mut self, name: &str) -> Result<Option<Vec<u32>>, ChannelError> {
        self.channels.read(name, ChannelDir::ToHost)
    }

    /// Like [`Chip::read_channel`], into `msg` and reusing its buffer;
    /// says whether there was a message.
    pub fn read_channel_into(&mut self, name: &str, msg: &mut Vec<u32>) -> Result<bool, ChannelError> {
        self.channels.read_into(name, ChannelDir::ToHost, msg)
    }

    /// The image's bias ports.
    pub fn bias_ports(&self) -> &[Symbol] {
        &self.image.bias_ports
    }

    /// The image's spike probes.
    pub fn spike_probes(&self) -> &[Symbol] {
        &self.image.spike_probes
    }

    /// Wrap and clip events over all cores since loading.
    ///
    /// On a board split over ranks, other ranks' cores count as of the
    /// last [`Chip::sync_all`].
    pub fn overflow(&self) -> OverflowLog {
        let mut total = OverflowLog::default();
        for s in self.cores.states() {
            total.add(&s.overflow);
        }
        total
    }

    /// What each core did in the last step, in image core order.
    pub fn core_counts(&self) -> impl Iterator<Item = (CoreAddr, CoreCounts)> + '_ {
        let dist = self.dist.as_ref();
        self.board.cores.iter().zip(self.cores.states()).enumerate().map(move |(k, (c, s))| match dist {
            Some(d) if !d.owns(k) => (c.addr, d.remote_counts[k]),
            _ => (c.addr, s.counts(c, &self.board)),
        })
    }

    /// Memory the loaded board holds (queues at their current size).
    pub fn memory(&self) -> MemoryUse {
        let usage: Vec<_> = self.image.cores.iter().map(|c| c.usage()).collect();
        MemoryUse {
            compartments: self.total_cx,
            synapses: usage.iter().map(|u| u.synapses).sum(),
            state_bytes: self.cores.bytes(),
            config_bytes: self.board.config_bytes(),
            synapse_bytes: self.board.synapse_bytes(),
            chip_synapse_bytes: usage.iter().map(|u| u.synapse_words as usize * 8).sum(),
        }
    }

    /// Spikes and synaptic operations over all cores in the last step.
    pub fn activity(&self) -> (u64, u64) {
        let dist = self.dist.as_ref();
        self.cores
            .states()
            .enumerate()
            .map(|(c, s)| match dist {
                Some(d) if !d.owns(c) => d.remote_activity[c],
                _ => s.activity(),
            })
            .fold((0, 0), |(a, b), (x, y)| (a + x as u64, b + y as u64))
    }

    /// Management-core work in the last step.
    pub fn mgmt_counts(&self) -> MgmtCounts {
        self.mgmt
    }

    /// Compartments on the board.
    pub fn n_compartments(&self) -> usize {
        self.total_cx
    }

    /// Every compartment on the board, core by core in image order.
    pub fn compartments(&self) -> impl Iterator<Item = CxAddr> + '_ {
        self.board.cores.iter().flat_map(|c| (0..c.n_cx).map(move |i| CxAddr { core: c.addr, cx: i as u16 }))
    }
}

/// An overflow log as two of [`Chip::sync_all`]'s six-word chunks: each
/// count's low and high halves, then two zero words.
fn overflow_words(o: &OverflowLog) -> [u32; 12] {
    let mut w = [0u32; 12];
    for (k, v) in [o.q_wraps, o.u_wraps, o.u2_wraps, o.v_clips_high, o.v_clips_low].into_iter().enumerate() {
        w[2 * k] = v as u32;
        w[2 * k + 1] = (v >> 32) as u32;
    }
    w
}

/// The log [`overflow_words`] packed.
fn overflow_from_words(w: [u32; 12]) -> OverflowLog {
    let at = |k: usize| w[2 * k] as u64 | (w[2 * k + 1] as u64) << 32;
    OverflowLog { q_wraps: at(0), u_wraps: at(1), u2_wraps: at(2), v_clips_high: at(3), v_clips_low: at(4) }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Cores moved between threads mid-run, as a measured imbalance moves
    /// them, change nothing: state after every step equals one thread's.
    #[test]
    fn rebalancing_keeps_results() {
        let img = crate::networks::random(12_000, 5);
        let run = |threads: usize, skew: bool| {
            let mut chip = Chip::new(&img, &SnipRegistry::builtin()).unwrap();
            chip.set_threads(threads);
            let mut trace = Vec::new();
            let mut moved = 0;
            for k in 0..30u64 {
                chip.step().unwrap();
                if skew && k % 5 == 2 {
                    // Pretend the first or the last thread ran three times slower.
                    let mut busy = vec![Duration::from_millis(10); chip.cores.bounds().len() - 1];
                    let i = if k % 10 == 2 { 0 } else { busy.len() - 1 };
                    busy[i] *= 3;
                    moved += usize::from(chip.rebalance_to(&busy));
                }
                trace
                    .push(chip.compartments().map(|cx| (chip.u(cx).unwrap(), chip.v(cx).unwrap())).collect::<Vec<_>>());
            }
            (trace, moved)
        };
        let (one, _) = run(1, false);
        for threads in [2, 3] {
            let (trace, moved) = run(threads, true);
            assert!(moved >= 4, "{threads} threads: the cores moved only {moved} times");
            assert!(trace == one, "{threads} threads, rebalanced, differ from one");
        }
    }
}

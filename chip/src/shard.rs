//! The board's cores split into shards, one per thread of the spiking
//! phase, and the spike traffic between them (spec §4's mesh and
//! chip-to-chip links, as data movement).
//!
//! A shard is a run of consecutive cores. A spike whose target core is in
//! the source's shard is delivered the moment its source has updated (see
//! `core`); one bound for another shard waits in that pair's mailbox until
//! the barrier hands the mailbox over, and is delivered at the start of the
//! next step. Both give the same sums, so results never depend on how the
//! cores are split. The barrier moves mailboxes, not spikes: no copies, and
//! no allocation once the mailboxes have grown to the traffic.

use crate::core::{Board, CoreConfig, CoreState, Dendrites};
use crate::image::Image;
use crate::routing::{Route, SynapseEntry};

/// Spikes from one shard to another in one step: routes that hold their
/// one synapse apart from those to longer lists, so that delivering either
/// kind is a loop without a branch per spike.
///
/// Aligned to two cache lines so that no two threads' boxes, nor a box and
/// another thread's data, share a line: the sender writes a box's length
/// with every spike.
#[derive(Debug, Default)]
#[repr(align(128))]
struct Mailbox {
    singles: Vec<(u32, SynapseEntry)>,
    routes: Vec<Route>,
}

impl Mailbox {
    #[inline(always)]
    fn post(&mut self, r: Route) {
        match r.single() {
            Some(syn) => self.singles.push((r.core() as u32, syn)),
            None => self.routes.push(r),
        }
    }

    /// Queues everything for step `t` on the receiver's cores (`first` is
    /// its first core) and empties the box.
    fn deliver(&mut self, dendrites: &mut [Dendrites], first: usize, t: u32) {
        for &(core, syn) in &self.singles {
            dendrites[core as usize - first].add_one(syn, t);
        }
        for r in &self.routes {
            dendrites[r.core() - first].queue_list(r.list(), t);
        }
        self.singles.clear();
        self.routes.clear();
    }

    /// Appends the box as words (the single-synapse count and each as
    /// core and synapse, then the route count and each route's two words)
    /// and empties it.
    fn pack(&mut self, out: &mut Vec<u32>) {
        out.push(self.singles.len() as u32);
        out.extend(self.singles.iter().flat_map(|(core, s)| [*core, s.to_word()]));
        out.push(self.routes.len() as u32);
        out.extend(self.routes.iter().flat_map(|r| r.to_words()));
        self.singles.clear();
        self.routes.clear();
    }

    /// Fills the box from [`Mailbox::pack`]'s words; `None` if they are
    /// malformed or name a core of another shard (`cores` are the shard's).
    fn unpack(&mut self, words: &[u32], cores: std::ops::Range<usize>, store: &[SynapseEntry]) -> Option<()> {
        let n = *words.first()? as usize;
        let singles = words.get(1..1 + 2 * n)?;
        let rest = &words[1 + 2 * n..];
        let m = *rest.first()? as usize;
        let routes = rest.get(1..)?;
        if routes.len() != 2 * m {
            return None;
        }
        for w in singles.chunks_exact(2) {
            cores.contains(&(w[0] as usize)).then_some(())?;
            self.singles.push((w[0], SynapseEntry::from_word(w[1])));
        }
        for w in routes.chunks_exact(2) {
            let r = Route::from_words([w[0], w[1]], cores.end, store)?;
            cores.contains(&r.core()).then_some(())?;
            self.routes.push(r);
        }
        Some(())
    }
}

/// Consecutive cores stepped by one thread, and their mail (aligned like
/// [`Mailbox`]: the thread writes its shard's fields as it steps).
#[derive(Debug, Default)]
#[repr(align(128))]
pub struct Shard {
    /// Index of the first core in the board's core list.
    first: usize,
    states: Vec<CoreState>,
    dendrites: Vec<Dendrites>,
    /// Spikes this step sent to each shard (empty for this one).
    outgoing: Vec<Mailbox>,
    /// Spikes each shard sent here last step, delivered at this step's start.
    incoming: Vec<Mailbox>,
    /// This step's spikes as (core in the shard, compartment).
    sends: Vec<(u32, u32)>,
}

impl Shard {
    /// Packs this step's mail for shard `to` into `out` and empties it.
    pub fn pack_mail(&mut self, to: usize, out: &mut Vec<u32>) {
        out.clear();
        self.outgoing[to].pack(out);
    }

    /// Takes shard `from`'s mail from its packed words, for delivery at the
    /// start of the next step; `None` if the words are malformed.
    pub fn unpack_mail(&mut self, from: usize, words: &[u32], store: &[SynapseEntry]) -> Option<()> {
        let cores = self.first..self.first + self.states.len();
        self.incoming[from].unpack(words, cores, store)
    }

    /// Runs the spiking phase of step `t` on this shard's cores; `owner`
    /// maps every core of the board to its shard.
    pub fn spiking_phase(&mut self, board: &Board, owner: &[u16], t: u32) {
        let (first, store) = (self.first, &board.synapses[..]);
        for mail in &mut self.incoming {
            mail.deliver(&mut self.dendrites, first, t);
        }
        self.sends.clear();
        for (local, st) in self.states.iter_mut().enumerate() {
            let cfg = &board.cores[first + local];
            // The next core's input arrives while this one updates.
            if let Some(next) = self.dendrites.get(local + 1) {
                next.prefetch(t, store);
            }
            st.spiking_phase(cfg, store, &mut self.dendrites[local], t);
            self.sends.extend(st.fired.iter().map(|&cx| (local as u32, cx as u32)));
        }
        // Every spike of the shard in one pass, so that the routes of
        // spikes further on, scattered over the table, can be fetched while
        // this one is sent: the compartment's route range 2·AHEAD spikes on,
        // its routes AHEAD on. Sending reads no synapse list: the target
        // core reads it when it adds the spike in.
        let routes = |c: u32| &board.cores[first + c as usize].routes;
        let all = &board.routes[..];
        let sends = &self.sends;
        for (i, &(c, cx)) in sends.iter().enumerate() {
            if let Some(&(c, cx)) = sends.get(i + 2 * AHEAD) {
                routes(c).prefetch_range(cx as usize);
            }
            if let Some(&(c, cx)) = sends.get(i + AHEAD) {
                let out = routes(c).out(cx as usize, all);
                prefetch(out.as_ptr());
                prefetch(out.as_ptr_range().end);
            }
            for &r in routes(c).out(cx as usize, all) {
                // Shards are runs of cores: one compare tells ours from theirs.
                match self.dendrites.get_mut(r.core().wrapping_sub(first)) {
                    Some(d) => d.queue(r, t + 1),
                    None => self.outgoing[owner[r.core()] as usize].post(r),
                }
            }
        }
    }
}

/// The send loop's prefetch distance, in spikes.
const AHEAD: usize = 4;

/// Asks the CPU to bring `p`'s cache line in; a no-op where there is no
/// prefetch instruction.
#[inline(always)]
pub(crate) fn prefetch<T>(p: *const T) {
    // SAFETY: SSE is part of x86_64, and a prefetch is only a hint: it
    // never faults and never reads memory into the program, whatever `p` is.
    #[cfg(target_arch = "x86_64")]
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p.cast())
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Every core's state, split into shards.
#[derive(Debug)]
pub struct Cores {
    shards: Vec<Shard>,
    /// Per core, its shard.
    owner: Vec<u16>,
}

impl Cores {
    /// Zero state for every core of `image`, in one shard.
    pub fn new(image: &Image) -> Self {
        let shard = Shard {
            first: 0,
            states: image.cores.iter().map(CoreState::new).collect(),
            dendrites: image.cores.iter().map(Dendrites::new).collect(),
            outgoing: vec![Mailbox::default()],
            incoming: vec![Mailbox::default()],
            sends: Vec::new(),
        };
        Cores { shards: vec![shard], owner: vec![0; image.cores.len()] }
    }

    /// Cores on the board.
    pub fn len(&self) -> usize {
        self.owner.len()
    }

    /// Whether the board has no cores.
    pub fn is_empty(&self) -> bool {
        self.owner.is_empty()
    }

    /// Splits the cores into up to `n` shards of about equal compartment
    /// count. Mail in flight is delivered first, as the next step would.
    pub fn reshard(&mut self, board: &Board, n: usize, time: u32) {
        self.reshard_at(&split(&board.cores, n), time);
    }

    /// Splits the cores into shards starting at `bounds` (ascending, from
    /// 0, ending with the core count).
    pub fn reshard_at(&mut self, bounds: &[usize], time: u32) {
        for shard in &mut self.shards {
            let first = shard.first;
            for mail in &mut shard.incoming {
                mail.deliver(&mut shard.dendrites, first, time + 1);
            }
        }
        let (mut states, mut dendrites) = (Vec::new(), Vec::new());
        for shard in self.shards.drain(..) {
            states.extend(shard.states);
            dendrites.extend(shard.dendrites);
        }
        let k = bounds.len() - 1;
        for w in bounds.windows(2).rev() {
            self.shards.push(Shard {
                first: w[0],
                states: states.drain(w[0]..).collect(),
                dendrites: dendrites.drain(w[0]..).collect(),
                outgoing: (0..k).map(|_| Mailbox::default()).collect(),
                incoming: (0..k).map(|_| Mailbox::default()).collect(),
                sends: Vec::new(),
            });
        }
        self.shards.reverse();
        for (s, w) in bounds.windows(2).enumerate() {
            self.owner[w[0]..w[1]].fill(s as u16);
        }
    }

    /// The shards, for the threads that step them, and the core-to-shard map.
    pub fn shards_mut(&mut self) -> (&mut [Shard], &[u16]) {
        (&mut self.shards, &self.owner)
    }

    /// Shard `s`, for a process that steps only its own.
    pub fn shard_mut(&mut self, s: usize) -> (&mut Shard, &[u16]) {
        (&mut self.shards[s], &self.owner)
    }

    /// Barrier: each shard's mail for another becomes that one's input.
    pub fn exchange(&mut self) {
        let k = self.shards.len();
        for from in 0..k {
            for to in 0..k {
                if from != to {
                    let mail = std::mem::take(&mut self.shards[from].outgoing[to]);
                    // The receiver emptied last step's mail, so the sender
                    // gets its capacity back.
                    let emptied = std::mem::replace(&mut self.shards[to].incoming[from], mail);
                    self.shards[from].outgoing[to] = emptied;
                }
            }
        }
    }

    fn at(&self, core: usize) -> (usize, usize) {
        let s = self.owner[core] as usize;
        (s, core - self.shards[s].first)
    }

    /// Core `core`'s state.
    pub fn state(&self, core: usize) -> &CoreState {
        let (s, i) = self.at(core);
        &self.shards[s].states[i]
    }

    /// Core `core`'s state, to change between steps.
    pub fn state_mut(&mut self, core: usize) -> &mut CoreState {
        let (s, i) = self.at(core);
        &mut self.shards[s].states[i]
    }

    /// Bytes of state: compartments, accumulators, queues and mail.
    pub fn bytes(&self) -> usize {
        let mail = |m: &Mailbox| {
            m.routes.capacity() * std::mem::size_of::<Route>()
                + m.singles.capacity() * std::mem::size_of::<(u32, SynapseEntry)>()
        };
        self.shards
            .iter()
            .map(|s| {
                s.states.iter().map(CoreState::bytes).sum::<usize>()
                    + s.dendrites.iter().map(Dendrites::bytes).sum::<usize>()
                    + s.outgoing.iter().chain(&s.incoming).map(mail).sum::<usize>()
                    + s.sends.capacity() * 8
            })
            .sum::<usize>()
            + self.owner.capacity() * 2
    }

    /// Every core's state, in board order.
    pub fn states(&self) -> impl Iterator<Item = &CoreState> + '_ {
        self.shards.iter().flat_map(|s| &s.states)
    }
}

/// Start index of each of up to `n` runs of cores with about equal
/// compartment counts, then the core count.
fn split(cfgs: &[CoreConfig], n: usize) -> Vec<usize> {
    let total: usize = cfgs.iter().map(|c| c.n_cx).sum();
    let mut bounds = vec![0];
    let mut acc = 0;
    for (i, c) in cfgs.iter().enumerate() {
        acc += c.n_cx;
        if bounds.len() < n && acc * n >= total * bounds.len() && i + 1 < cfgs.len() {
            bounds.push(i + 1);
        }
    }
    bounds.push(cfgs.len());
    bounds
}

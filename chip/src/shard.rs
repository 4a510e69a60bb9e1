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

use crate::core::{Accumulators, Board, CoreConfig, CoreState, Dendrites};
use crate::image::Image;
use crate::routing::{Route, Single};

/// Spikes from one shard to another in one step: single synapses apart
/// from routes to longer lists, so that delivering either kind is a loop
/// without a branch per spike.
///
/// Aligned to two cache lines so that no two threads' boxes, nor a box and
/// another thread's data, share a line: the sender writes a box's length
/// with every spike.
#[derive(Debug, Default)]
#[repr(align(128))]
struct Mailbox {
    singles: Vec<Single>,
    lists: Vec<Route>,
}

impl Mailbox {
    /// Adds everything in for step `t` on the receiver's cores (`first` is
    /// its first core) and empties the box.
    fn deliver(&mut self, dendrites: &mut [Dendrites], acc: &mut Accumulators, first: usize, t: u32) {
        for &s in &self.singles {
            let ours = acc.add_single(s, t);
            debug_assert!(ours, "mail reaches the shard that holds its core");
        }
        for r in &self.lists {
            let (core, list) = r.list();
            dendrites[core - first].queue_list(list, t);
        }
        self.singles.clear();
        self.lists.clear();
    }

    /// Appends the box as words (the single count and each single as its
    /// route's two words, then the same for the lists) and empties it.
    fn pack(&mut self, out: &mut Vec<u32>) {
        out.push(self.singles.len() as u32);
        out.extend(self.singles.iter().flat_map(|&s| Route::from(s).to_words()));
        out.push(self.lists.len() as u32);
        out.extend(self.lists.iter().flat_map(|r| r.to_words()));
        self.singles.clear();
        self.lists.clear();
    }

    /// Fills the box from [`Mailbox::pack`]'s words; `None` if they are
    /// malformed or reach a core of another shard (`cores` are the shard's).
    fn unpack(&mut self, words: &[u32], cores: std::ops::Range<usize>, board: &Board) -> Option<()> {
        let route = |w: &[u32]| {
            let (regions, block_core, store) = (&board.regions, &board.block_core, &board.synapses[..]);
            Route::from_words([w[0], w[1]], cores.clone(), regions, block_core, store)
        };
        let n = *words.first()? as usize;
        let singles = words.get(1..1 + 2 * n)?;
        let rest = &words[1 + 2 * n..];
        let m = *rest.first()? as usize;
        let lists = rest.get(1..)?;
        if lists.len() != 2 * m {
            return None;
        }
        for w in singles.chunks_exact(2) {
            self.singles.push(route(w)?.single()?);
        }
        for w in lists.chunks_exact(2) {
            let r = route(w)?;
            r.single().is_none().then_some(())?;
            self.lists.push(r);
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
    acc: Accumulators,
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
    pub fn unpack_mail(&mut self, from: usize, words: &[u32], board: &Board) -> Option<()> {
        let cores = self.first..self.first + self.states.len();
        self.incoming[from].unpack(words, cores, board)
    }

    /// Runs the spiking phase of step `t` on this shard's cores; `owner`
    /// maps every core of the board to its shard.
    pub fn spiking_phase(&mut self, board: &Board, owner: &[u16], t: u32) {
        let (first, store) = (self.first, &board.synapses[..]);
        for mail in &mut self.incoming {
            mail.deliver(&mut self.dendrites, &mut self.acc, first, t);
        }
        self.sends.clear();
        for (local, st) in self.states.iter_mut().enumerate() {
            let cfg = &board.cores[first + local];
            // The next core's input arrives while this one updates.
            if let Some(next) = self.dendrites.get(local + 1) {
                next.prefetch(&self.acc, t, store);
            }
            st.spiking_phase(cfg, store, &mut self.dendrites[local], &mut self.acc, t);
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
                match r.single() {
                    // Its entry tells ours from theirs, with no lookup.
                    Some(s) => {
                        if !self.acc.add_single(s, t + 1) {
                            let core = board.block_core[s.block()] as usize;
                            self.outgoing[owner[core] as usize].singles.push(s);
                        }
                    }
                    None => {
                        // Shards are runs of cores: one compare tells ours from theirs.
                        let (core, list) = r.list();
                        match self.dendrites.get_mut(core.wrapping_sub(first)) {
                            Some(d) => d.queue_list(list, t + 1),
                            None => self.outgoing[owner[core] as usize].lists.push(r),
                        }
                    }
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
    /// Zero state for every core of `image`, expanded as `board`, in one shard.
    pub fn new(image: &Image, board: &Board) -> Self {
        let shard = Shard {
            first: 0,
            states: image.cores.iter().map(CoreState::new).collect(),
            dendrites: board.regions.iter().map(|&r| Dendrites::new(r)).collect(),
            acc: Accumulators::new(&board.regions),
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
                mail.deliver(&mut shard.dendrites, &mut shard.acc, first, time + 1);
            }
        }
        let (mut states, mut dendrites, mut acc) = (Vec::new(), Vec::new(), Accumulators::default());
        for shard in self.shards.drain(..) {
            states.extend(shard.states);
            dendrites.extend(shard.dendrites);
            acc.append(shard.acc);
        }
        let k = bounds.len() - 1;
        for w in bounds.windows(2).rev() {
            let tail = match dendrites.get(w[0]) {
                Some(d) => acc.split_off(d.region()),
                None => Accumulators::default(),
            };
            self.shards.push(Shard {
                first: w[0],
                states: states.drain(w[0]..).collect(),
                dendrites: dendrites.drain(w[0]..).collect(),
                acc: tail,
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

    /// Where each shard starts in the board's core list, then the core count.
    pub fn bounds(&self) -> Vec<usize> {
        self.shards.iter().map(|s| s.first).chain([self.owner.len()]).collect()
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
            m.lists.capacity() * std::mem::size_of::<Route>() + m.singles.capacity() * std::mem::size_of::<Single>()
        };
        self.shards
            .iter()
            .map(|s| {
                s.states.iter().map(CoreState::bytes).sum::<usize>()
                    + s.dendrites.iter().map(Dendrites::bytes).sum::<usize>()
                    + s.acc.bytes()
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

/// Shard bounds that give each shard a share of the compartments in
/// proportion to the speed it showed under `bounds`: its compartments per
/// second of `busy` time. `None` when that would not shorten the busiest
/// shard's time by a tenth (so that noise does not move cores back and
/// forth), or when a time is zero.
/// `cores` holds each core's compartment count.
pub fn rebalanced(cores: &[usize], bounds: &[usize], busy: &[std::time::Duration]) -> Option<Vec<usize>> {
    let k = busy.len();
    if k < 2 || bounds.len() != k + 1 || busy.iter().any(|b| b.is_zero()) {
        return None;
    }
    // Compartments before each core, then the total.
    let mut before = Vec::with_capacity(cores.len() + 1);
    before.push(0usize);
    for &n in cores {
        before.push(before.last().copied().unwrap_or(0) + n);
    }
    let cx = |a: usize, b: usize| (before[b] - before[a]) as f64;
    let speed: Vec<f64> = (0..k).map(|s| cx(bounds[s], bounds[s + 1]) / busy[s].as_secs_f64()).collect();
    let total_speed: f64 = speed.iter().sum();
    if speed.iter().any(|v| !v.is_finite()) || total_speed <= 0.0 {
        return None;
    }
    let total = cx(0, cores.len());
    let mut out = vec![0];
    let mut share = 0.0;
    for j in 1..k {
        share += speed[j - 1] / total_speed;
        let target = total * share;
        // The bound nearest the target that leaves a core for every shard.
        let (lo, hi) = (out[j - 1] + 1, cores.len().checked_sub(k - j)?);
        let b = (lo..=hi)
            .min_by(|&a, &b| (before[a] as f64 - target).abs().total_cmp(&(before[b] as f64 - target).abs()))?;
        out.push(b);
    }
    out.push(cores.len());
    let time = |bs: &[usize]| (0..k).map(|s| cx(bs[s], bs[s + 1]) / speed[s]).fold(0.0, f64::max);
    (time(&out) <= 0.9 * time(bounds)).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::rebalanced;
    use std::time::Duration;

    fn ms(x: u64) -> Duration {
        Duration::from_millis(x)
    }

    #[test]
    fn a_slower_shard_gets_fewer_compartments() {
        // 8 cores of 100; shard 1 took twice as long for the same work.
        let cores = [100; 8];
        let b = rebalanced(&cores, &[0, 4, 8], &[ms(10), ms(20)]).expect("a third faster");
        // Speeds 2:1, so about 2/3 of the compartments go to shard 0.
        assert_eq!(b, vec![0, 5, 8]);
    }

    #[test]
    fn balanced_or_barely_unbalanced_shards_stay() {
        let cores = [100; 8];
        assert_eq!(rebalanced(&cores, &[0, 4, 8], &[ms(10), ms(10)]), None);
        assert_eq!(rebalanced(&cores, &[0, 4, 8], &[ms(10), ms(11)]), None);
        assert_eq!(rebalanced(&cores, &[0, 4, 8], &[ms(0), ms(11)]), None);
    }

    #[test]
    fn every_shard_keeps_a_core() {
        let cores = [100; 6];
        let b = rebalanced(&cores, &[0, 2, 4, 6], &[ms(1), ms(1), ms(1000)]).expect("the slow one sheds work");
        assert_eq!(b, vec![0, 3, 5, 6]);
        // With one core each there is nothing to move.
        assert_eq!(rebalanced(&cores[..3], &[0, 1, 2, 3], &[ms(1), ms(1), ms(1000)]), None);
    }

    #[test]
    fn bounds_follow_compartments_not_core_counts() {
        // One big core and many small ones: equal speeds split by compartments.
        let cores = [1000, 10, 10, 10, 10, 10, 10, 10, 10, 10];
        // Shard 0 held the big core and took ten times as long.
        let b = rebalanced(&cores, &[0, 5, 10], &[ms(100), ms(10)]);
        assert_eq!(b, None, "the big core cannot be split, so no bound helps");
    }
}

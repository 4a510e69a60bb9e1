//! SNIPs: management code on the chip's embedded x86 core (spec §5). A SNIP
//! is Rust code registered by name in a [`SnipRegistry`]; an image names the
//! SNIPs it uses and never carries code. Each runs at one [`Phase`] of the
//! timestep, when its guard says so, and touches the chip only through
//! [`SnipCtx`], which counts every call for the timing model.

use std::collections::{BTreeMap, VecDeque};

use crate::core::CoreConfig;
use crate::image::{ChannelDir, ChannelSpec, Symbol};
use crate::types::{BiasExp, BiasMant, CxAddr};

/// The timestep phase a SNIP runs in (spec §5; discriminants are NxSDK's values).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
pub enum Phase {
    /// Once, before the first step.
    Init = 1,
    /// After the spiking phase, before learning.
    PreLearnMgmt = 3,
    /// After learning: neuron state may be read and written safely.
    Mgmt = 4,
}

/// What a guard sees.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunState {
    /// The step being run; steps count from 1 (0 during [`Phase::Init`]).
    pub time_step: u32,
}

/// Management-core work done in one step (input to the timing model).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MgmtCounts {
    /// SNIP runs.
    pub runs: u32,
    /// Calls through [`SnipCtx`] other than channel calls.
    pub api_calls: u32,
    /// Channel messages read or written (by SNIPs or the host).
    pub channel_messages: u32,
    /// 32-bit words in those messages.
    pub channel_words: u32,
}

/// A channel refused a read or a write.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ChannelError {
    /// No channel of that name is declared in the image.
    #[error("no channel named '{0}' in the image")]
    Unknown(String),
    /// The caller is on the wrong end.
    #[error("channel '{name}' carries messages {dir:?}; it cannot be {op} from this side")]
    WrongDirection {
        /// Channel.
        name: String,
        /// Its direction.
        dir: ChannelDir,
        /// "read" or "written".
        op: &'static str,
    },
    /// A message longer than the channel's message size.
    #[error("channel '{name}': message of {words} words exceeds its {max}-word message size")]
    TooLong {
        /// Channel.
        name: String,
        /// Words offered.
        words: usize,
        /// Largest message.
        max: u32,
    },
    /// The channel already holds its slack of messages.
    #[error("channel '{name}' is full ({slack} messages waiting)")]
    Full {
        /// Channel.
        name: String,
        /// Its slack.
        slack: u32,
    },
}

/// A SNIP's run failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SnipError {
    /// A compartment address that is not on the chip.
    #[error("{0} does not exist on this chip")]
    NoSuchCompartment(CxAddr),
    /// A channel refused.
    #[error(transparent)]
    Channel(#[from] ChannelError),
    /// A message that does not follow the SNIP's protocol.
    #[error("bad message: {0}")]
    BadMessage(String),
    /// On a board split over ranks: a compartment of another rank that
    /// rank 0 does not receive (SNIPs reach the image's named compartments,
    /// ports and probes).
    #[error("{0} is stepped by rank {1}; in a distributed run a SNIP reaches the image's named compartments, ports and probes")]
    Remote(CxAddr, usize),
}

/// One channel's messages, and emptied message buffers kept for reuse so
/// that a steady stream of messages allocates nothing.
#[derive(Debug, Clone, Default)]
struct Fifo {
    queue: VecDeque<Vec<u32>>,
    spare: Vec<Vec<u32>>,
}

/// The named FIFOs of one chip.
#[derive(Debug, Clone, Default)]
pub struct Channels {
    list: Vec<(ChannelSpec, Fifo)>,
}

impl Channels {
    /// Channels as the image declares them, all empty.
    pub fn new(specs: &[ChannelSpec]) -> Self {
        Self { list: specs.iter().map(|s| (s.clone(), Fifo::default())).collect() }
    }

    fn find(&mut self, name: &str) -> Result<&mut (ChannelSpec, Fifo), ChannelError> {
        self.list.iter_mut().find(|(s, _)| s.name == name).ok_or_else(|| ChannelError::Unknown(name.into()))
    }

    /// The declared channel called `name`, if any.
    pub fn spec(&self, name: &str) -> Option<&ChannelSpec> {
        self.list.iter().map(|(s, _)| s).find(|s| s.name == name)
    }

    /// Appends a message; `from` is the writer's side.
    pub fn write(&mut self, name: &str, from: ChannelDir, msg: &[u32]) -> Result<(), ChannelError> {
        let (spec, q) = self.find(name)?;
        if spec.dir != from {
            return Err(ChannelError::WrongDirection { name: name.into(), dir: spec.dir, op: "written" });
        }
        if msg.len() > spec.message_words as usize {
            return Err(ChannelError::TooLong { name: name.into(), words: msg.len(), max: spec.message_words });
        }
        if q.queue.len() >= spec.slack as usize {
            return Err(ChannelError::Full { name: name.into(), slack: spec.slack });
        }
        let mut buf = q.spare.pop().unwrap_or_default();
        buf.clear();
        buf.extend_from_slice(msg);
        q.queue.push_back(buf);
        Ok(())
    }

    /// Takes the oldest message; `to` is the reader's side (the direction it reads).
    pub fn read(&mut self, name: &str, to: ChannelDir) -> Result<Option<Vec<u32>>, ChannelError> {
        let mut msg = Vec::new();
        Ok(self.read_into(name, to, &mut msg)?.then_some(msg))
    }

    /// Moves the oldest message into `msg` (whose old buffer the channel
    /// keeps for a later message) and says whether there was one.
    pub fn read_into(&mut self, name: &str, to: ChannelDir, msg: &mut Vec<u32>) -> Result<bool, ChannelError> {
        let (spec, q) = self.find(name)?;
        if spec.dir != to {
            return Err(ChannelError::WrongDirection { name: name.into(), dir: spec.dir, op: "read" });
        }
        let Some(next) = q.queue.pop_front() else { return Ok(false) };
        let old = std::mem::replace(msg, next);
        if q.spare.len() < spec.slack as usize {
            q.spare.push(old);
        }
        Ok(true)
    }

    /// Empties every channel.
    pub fn clear(&mut self) {
        for (_, q) in &mut self.list {
            q.spare.extend(q.queue.drain(..));
        }
    }
}

/// The chip state a SNIP may touch, and the only door to it.
pub struct SnipCtx<'a> {
    pub(crate) time_step: u32,
    pub(crate) configs: &'a [CoreConfig],
    pub(crate) states: &'a mut crate::shard::Cores,
    pub(crate) cores: &'a crate::emulator::CoreTable,
    pub(crate) channels: &'a mut Channels,
    pub(crate) bias_ports: &'a [Symbol],
    pub(crate) spike_probes: &'a [Symbol],
    pub(crate) counts: &'a mut MgmtCounts,
    /// On a board split over ranks: what rank 0 may read, and the writes
    /// to other ranks' compartments it sends on.
    pub(crate) dist: Option<&'a mut crate::distributed::Dist>,
}

impl SnipCtx<'_> {
    fn locate(&self, cx: CxAddr) -> Result<(usize, usize), SnipError> {
        let (c, i) = self.cores.locate(cx, self.configs).ok_or(SnipError::NoSuchCompartment(cx))?;
        match &self.dist {
            Some(d) if !d.touches(c, i) => Err(SnipError::Remote(cx, d.rank_of(c))),
            _ => Ok((c, i)),
        }
    }

    /// The step being run.
    pub fn time_step(&self) -> u32 {
        self.time_step
    }

    /// The image's bias ports, in port order.
    pub fn bias_ports(&self) -> &[Symbol] {
        self.bias_ports
    }

    /// The image's spike probes, in port order.
    pub fn spike_probes(&self) -> &[Symbol] {
        self.spike_probes
    }

    /// Reads a compartment's spike counter.
    pub fn spike_count(&mut self, cx: CxAddr) -> Result<u32, SnipError> {
        self.counts.api_calls += 1;
        let (c, i) = self.locate(cx)?;
        Ok(self.states.state(c).spike_count[i])
    }

    /// Reads and clears a compartment's spike counter, as nengo's I/O SNIP does.
    pub fn take_spike_count(&mut self, cx: CxAddr) -> Result<u32, SnipError> {
        let slot = self.locate(cx)?;
        let mut count = [0];
        self.take_spike_counts_at(&[slot], &mut count);
        Ok(count[0])
    }

    /// [`SnipCtx::take_spike_count`] of each of `slots` (compartments
    /// [`SnipCtx::locate`]d on this chip before) into the same place of
    /// `out`; a run of slots on one core finds the core once.
    fn take_spike_counts_at(&mut self, slots: &[(usize, usize)], out: &mut [u32]) {
        debug_assert_eq!(slots.len(), out.len());
        self.counts.api_calls += slots.len() as u32;
        let mut out = out.iter_mut();
        for run in slots.chunk_by(|a, b| a.0 == b.0) {
            let c = run[0].0;
            if let Some(d) = self.dist.as_mut().filter(|d| !d.owns(c)) {
                d.ops.extend(run.iter().flat_map(|&(_, i)| [crate::distributed::op::COUNT, c as u32, i as u32, 0]));
            }
            let counts = &mut self.states.state_mut(c).spike_count;
            for (&(_, i), o) in run.iter().zip(&mut out) {
                *o = std::mem::take(&mut counts[i]);
            }
        }
    }

    /// Probes a compartment's current u.
    pub fn probe_u(&mut self, cx: CxAddr) -> Result<i32, SnipError> {
        self.counts.api_calls += 1;
        let (c, i) = self.locate(cx)?;
        Ok(self.states.state(c).u[i])
    }

    /// Probes a compartment's voltage v.
    pub fn probe_v(&mut self, cx: CxAddr) -> Result<i32, SnipError> {
        self.counts.api_calls += 1;
        let (c, i) = self.locate(cx)?;
        Ok(self.states.state(c).v[i])
    }

    /// Writes a compartment's bias registers; effective from the next step.
    pub fn set_bias(&mut self, cx: CxAddr, mant: BiasMant, exp: BiasExp) -> Result<(), SnipError> {
        let slot = self.locate(cx)?;
        self.set_biases_at(&[slot], std::iter::once((mant, exp)));
        Ok(())
    }

    /// [`SnipCtx::set_bias`] of each of `slots` (compartments
    /// [`SnipCtx::locate`]d on this chip before) to the next of `values`;
    /// a run of slots on one core finds the core once.
    fn set_biases_at(&mut self, slots: &[(usize, usize)], mut values: impl Iterator<Item = (BiasMant, BiasExp)>) {
        self.counts.api_calls += slots.len() as u32;
        for run in slots.chunk_by(|a, b| a.0 == b.0) {
            let c = run[0].0;
            let mut remote = self.dist.as_mut().filter(|d| !d.owns(c));
            let state = self.states.state_mut(c);
            for (&(_, i), (mant, exp)) in run.iter().zip(values.by_ref()) {
                state.set_bias(i, mant.get(), exp.get());
                if let Some(d) = remote.as_mut() {
                    let packed = mant.get() as u16 as u32 | (exp.get() as u32) << 16;
                    d.ops.extend([crate::distributed::op::BIAS, c as u32, i as u32, packed]);
                }
            }
        }
    }

    /// Takes the oldest message from a host → chip channel.
    pub fn read_channel(&mut self, name: &str) -> Result<Option<Vec<u32>>, SnipError> {
        let mut msg = Vec::new();
        Ok(self.read_channel_into(name, &mut msg)?.then_some(msg))
    }

    /// Moves the oldest message from a host → chip channel into `msg`
    /// (reusing buffers, so it allocates nothing); says whether there was one.
    pub fn read_channel_into(&mut self, name: &str, msg: &mut Vec<u32>) -> Result<bool, SnipError> {
        let got = self.channels.read_into(name, ChannelDir::ToChip, msg)?;
        if got {
            self.counts.channel_messages += 1;
            self.counts.channel_words += msg.len() as u32;
        }
        Ok(got)
    }

    /// Appends a message to a chip → host channel.
    pub fn write_channel(&mut self, name: &str, msg: &[u32]) -> Result<(), SnipError> {
        self.channels.write(name, ChannelDir::ToHost, msg)?;
        self.counts.channel_messages += 1;
        self.counts.channel_words += msg.len() as u32;
        Ok(())
    }
}

/// Management code attached to a phase of the timestep.
pub trait Snip: Send {
    /// The phase it runs in.
    fn phase(&self) -> Phase;
    /// Whether to run this step; every step by default.
    fn guard(&self, _run: &RunState) -> bool {
        true
    }
    /// Channels the SNIP needs; the image must declare them.
    fn channels(&self) -> Vec<(&'static str, ChannelDir)> {
        Vec::new()
    }
    /// The work.
    fn run(&mut self, ctx: &mut SnipCtx<'_>) -> Result<(), SnipError>;
}

/// Builds a fresh SNIP instance.
pub type SnipFactory = fn() -> Box<dyn Snip>;

/// SNIPs by name. Images refer to these names.
#[derive(Clone)]
pub struct SnipRegistry {
    factories: BTreeMap<String, SnipFactory>,
}

impl SnipRegistry {
    /// An empty registry.
    pub fn empty() -> Self {
        Self { factories: BTreeMap::new() }
    }

    /// The SNIPs that ship with chipemu: [`IoSnip`] as `"io"`.
    pub fn builtin() -> Self {
        let mut r = Self::empty();
        r.register(IoSnip::NAME, || Box::new(IoSnip::default()));
        r
    }

    /// Adds or replaces a SNIP.
    pub fn register(&mut self, name: &str, factory: SnipFactory) {
        self.factories.insert(name.to_string(), factory);
    }

    /// A new instance of the SNIP called `name`.
    pub fn create(&self, name: &str) -> Option<Box<dyn Snip>> {
        self.factories.get(name).map(|f| f())
    }

    /// Registered names, sorted.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.factories.keys().map(String::as_str)
    }
    /// Checks that every SNIP `image` names is registered here and that the
    /// image declares the channels each one uses.
    pub fn check(&self, image: &crate::Image) -> Result<(), crate::ImageError> {
        for name in &image.snips {
            let snip = self.create(name).ok_or_else(|| crate::ImageError::Invalid {
                element: format!("SNIP '{name}'"),
                rule: format!("is not registered (known: {})", self.names().collect::<Vec<_>>().join(", ")),
            })?;
            for (ch, dir) in snip.channels() {
                if image.channels.iter().find(|c| c.name == ch).map(|c| c.dir) != Some(dir) {
                    return Err(crate::ImageError::Invalid {
                        element: format!("SNIP '{name}'"),
                        rule: format!("needs channel '{ch}' ({dir:?}) declared in the image"),
                    });
                }
            }
        }
        Ok(())
    }
}

impl Default for SnipRegistry {
    fn default() -> Self {
        Self::builtin()
    }
}

/// The header of a decoded `io.bias` message.
struct BiasFrame {
    seq: u32,
    n_steps: u32,
}

/// The control loop's I/O SNIP (paper Fig. "control loop"): at [`Phase::Mgmt`]
/// it applies the bias frames the host wrote and, after the frame's number of
/// steps, writes the spike probes' counts back and clears them.
///
/// `io.bias` (host → chip): `[seq, n_steps, n, (cx_word, bias_mant as i32, bias_exp) × n]`.
/// Biases are applied at the management phase of the frame's first step, so,
/// as on the chip, they act from the step after (one step of latency).
///
/// `io.spikes` (chip → host): `[seq, time_step, k, count × k]`, one count per
/// spike probe of the image, over the frame's `n_steps` steps.
#[derive(Debug, Default)]
pub struct IoSnip {
    pending: Option<(u32, u32)>,
    // Buffers kept from frame to frame, so that a frame allocates nothing.
    msg: Vec<u32>,
    entries: Vec<(CxAddr, BiasMant, BiasExp)>,
    report: Vec<u32>,
    // Where the last frame's compartments and the spike probes are on this
    // chip, found once: a controller sends the same ports every frame, and
    // looking up a hundred addresses a frame cost more than the step. A
    // SNIP lives as long as its chip, so a location never goes stale.
    located_cx: Vec<CxAddr>,
    located: Vec<(usize, usize)>,
    probes: Option<Vec<(usize, usize)>>,
}

impl IoSnip {
    /// Registered name.
    pub const NAME: &'static str = "io";
    /// Host → chip channel.
    pub const BIAS_CHANNEL: &'static str = "io.bias";
    /// Chip → host channel.
    pub const SPIKE_CHANNEL: &'static str = "io.spikes";

    /// Decodes `msg` into its header and `out`'s entries.
    fn parse(msg: &[u32], out: &mut Vec<(CxAddr, BiasMant, BiasExp)>) -> Result<BiasFrame, SnipError> {
        let bad = |r: String| SnipError::BadMessage(r);
        let [seq, n_steps, n, rest @ ..] = msg else {
            return Err(bad(format!("bias frame of {} words has no header", msg.len())));
        };
        if rest.len() != *n as usize * 3 {
            return Err(bad(format!("bias frame announces {n} entries but carries {} words", rest.len())));
        }
        if *n_steps == 0 {
            return Err(bad("bias frame asks for 0 steps".into()));
        }
        out.clear();
        for (i, e) in rest.chunks_exact(3).enumerate() {
            let cx = CxAddr::from_word(e[0])
                .ok_or_else(|| bad(format!("entry {i}: {:#x} is not a compartment address", e[0])))?;
            let mant = BiasMant::new(e[1] as i32 as i16)
                .ok()
                .filter(|m| m.get() as i32 == e[1] as i32)
                .ok_or_else(|| bad(format!("entry {i}: bias mantissa {} is outside ±4095", e[1] as i32)))?;
            let exp = u8::try_from(e[2])
                .ok()
                .and_then(|x| BiasExp::new(x).ok())
                .ok_or_else(|| bad(format!("entry {i}: bias exponent {} is outside 0..=7", e[2])))?;
            out.push((cx, mant, exp));
        }
        Ok(BiasFrame { seq: *seq, n_steps: *n_steps })
    }
}

impl Snip for IoSnip {
    fn phase(&self) -> Phase {
        Phase::Mgmt
    }

    fn channels(&self) -> Vec<(&'static str, ChannelDir)> {
        vec![(Self::BIAS_CHANNEL, ChannelDir::ToChip), (Self::SPIKE_CHANNEL, ChannelDir::ToHost)]
    }

    fn run(&mut self, ctx: &mut SnipCtx<'_>) -> Result<(), SnipError> {
        if self.pending.is_none() && ctx.read_channel_into(Self::BIAS_CHANNEL, &mut self.msg)? {
            let BiasFrame { seq, n_steps } = Self::parse(&self.msg, &mut self.entries)?;
            if !self.located_cx.iter().copied().eq(self.entries.iter().map(|e| e.0)) {
                // All or nothing: every address is found before any bias is set.
                self.located_cx.clear();
                self.located.clear();
                for &(cx, _, _) in &self.entries {
                    self.located.push(ctx.locate(cx)?);
                }
                self.located_cx.extend(self.entries.iter().map(|e| e.0));
            }
            ctx.set_biases_at(&self.located, self.entries.iter().map(|&(_, mant, exp)| (mant, exp)));
            self.pending = Some((seq, n_steps));
        }
        if let Some((seq, left)) = self.pending {
            if left > 1 {
                self.pending = Some((seq, left - 1));
            } else {
                self.pending = None;
                if self.probes.is_none() {
                    let found: Result<Vec<_>, _> = ctx.spike_probes().iter().map(|p| ctx.locate(p.cx)).collect();
                    self.probes = Some(found?);
                }
                let probes = self.probes.as_deref().unwrap_or_default();
                let out = &mut self.report;
                out.clear();
                out.extend([seq, ctx.time_step(), probes.len() as u32]);
                out.resize(3 + probes.len(), 0);
                ctx.take_spike_counts_at(probes, &mut out[3..]);
                ctx.write_channel(Self::SPIKE_CHANNEL, out)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{networks, Chip};

    /// The I/O SNIP finds a frame's compartments once and keeps them while
    /// the frames name the same ones: frames that change their list, repeat
    /// an address or name one that does not exist must act exactly as the
    /// same biases written through the chip's own API.
    #[test]
    fn io_frames_match_direct_writes_whatever_their_addresses() {
        let image = networks::board(1, 2, 5);
        let (ports, probes) = (image.bias_ports.clone(), image.spike_probes.clone());
        let mut framed = Chip::new(&image, &SnipRegistry::builtin()).unwrap();
        let mut direct = Chip::new(&image, &SnipRegistry::builtin()).unwrap();
        let missing = CxAddr::new(0, 5, 3); // the board has cores 0 and 1
        let frames: [(&[CxAddr], u32); 5] = [
            (&[ports[0].cx, ports[1].cx, ports[2].cx, ports[3].cx], 30),
            (&[ports[0].cx, ports[1].cx, ports[2].cx, ports[3].cx], 20),
            (&[ports[3].cx, ports[1].cx], 40),
            (&[ports[2].cx, ports[2].cx], 20),
            (&[ports[2].cx, ports[0].cx, missing], 1),
        ];
        let mut spikes = 0;
        for (seq, &(cxs, steps)) in frames.iter().enumerate() {
            let mant = |k: usize| 3000 - 700 * ((seq + k) % 3) as i32;
            let mut msg = vec![seq as u32, steps, cxs.len() as u32];
            for (k, cx) in cxs.iter().enumerate() {
                msg.extend([cx.to_word(), mant(k) as u32, 3]);
            }
            framed.write_channel(IoSnip::BIAS_CHANNEL, &msg).unwrap();
            let before: Vec<u32> = probes.iter().map(|p| direct.spike_count(p.cx).unwrap()).collect();
            let first = framed.step();
            direct.step().unwrap();
            if cxs.contains(&missing) {
                let fault = first.expect_err("a frame naming a missing compartment is refused");
                assert!(matches!(fault.error, SnipError::NoSuchCompartment(cx) if cx == missing), "{fault:?}");
                assert_eq!(framed.mgmt_counts().api_calls, 0, "nothing was written");
                continue;
            }
            first.unwrap();
            assert_eq!(framed.mgmt_counts().api_calls, cxs.len() as u32, "one call per bias");
            for (k, cx) in cxs.iter().enumerate() {
                direct.set_bias(*cx, BiasMant::new(mant(k) as i16).unwrap(), BiasExp::new(3).unwrap()).unwrap();
            }
            for _ in 1..steps {
                framed.step().unwrap();
                direct.step().unwrap();
            }
            let report = framed.read_channel(IoSnip::SPIKE_CHANNEL).unwrap().expect("a report");
            // A probe listed twice reads its count once: the first read clears it.
            let counts: Vec<u32> = (0..probes.len())
                .map(|k| match probes[..k].iter().any(|p| p.cx == probes[k].cx) {
                    true => 0,
                    false => direct.spike_count(probes[k].cx).unwrap() - before[k],
                })
                .collect();
            assert_eq!(report[..3], [seq as u32, framed.time(), probes.len() as u32]);
            assert_eq!(report[3..], counts[..], "frame {seq}");
            spikes += counts.iter().sum::<u32>();
            for cx in ports.iter().chain(&probes).map(|s| s.cx) {
                assert_eq!((framed.u(cx), framed.v(cx)), (direct.u(cx), direct.v(cx)), "{cx:?} after frame {seq}");
            }
        }
        assert!(spikes > 0, "the probes spike, so the reports are tested");
    }
}

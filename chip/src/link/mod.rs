//! The host–chip link: one [`Link`] trait, the same [`frame`]s on every
//! transport. [`EmbeddedLink`] holds the chip in the host's own process (the
//! default); the inter-process transport serves the same frames over
//! iceoryx2. On the chip side the control loop is the I/O SNIP
//! ([`crate::snip::IoSnip`]): frames become its channel messages.

pub mod frame;
pub mod ipc;

use frame::{check, BiasFrame, FrameError, SpikeFrame, MAX_PROBES};

use crate::emulator::{Chip, SnipFault};
use crate::snip::{ChannelError, IoSnip};
use crate::timing::CostTable;

/// A link failed.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The chip refused the frame (the link keeps working).
    #[error("frame refused: {0}")]
    Refused(FrameError),
    /// The loaded image cannot serve the control loop.
    #[error("the image cannot serve the control loop: {0}")]
    Image(String),
    /// A SNIP failed while the chip ran.
    #[error(transparent)]
    Snip(#[from] SnipFault),
    /// The other side is gone or did not answer in time.
    #[error("the chip server {0}")]
    Disconnected(String),
    /// The board is taken by another server or host.
    #[error("{0}")]
    Busy(String),
    /// Another client reset or reloaded the chip in the middle of a run.
    #[error("{0}")]
    Interrupted(String),
}

/// Sends bias frames to a chip and receives its spike frames.
pub trait Link {
    /// Applies `frame`'s biases, runs its steps and returns the spike counts.
    fn exchange(&mut self, frame: &BiasFrame) -> Result<SpikeFrame, LinkError>;
    /// Returns the chip to the state just after loading its image.
    fn reset(&mut self) -> Result<(), LinkError>;
}

/// The chip in the host's process.
pub struct EmbeddedLink {
    chip: Chip,
    errors: u32,
    buffers: FrameBuffers,
}

/// The channel messages of one frame, kept from frame to frame so that the
/// frame path allocates nothing.
#[derive(Debug, Default)]
pub struct FrameBuffers {
    bias: Vec<u32>,
    report: Vec<u32>,
}

impl EmbeddedLink {
    /// Wraps a loaded chip; its image must run the I/O SNIP and probe at
    /// most [`MAX_PROBES`] compartments.
    pub fn new(chip: Chip) -> Result<Self, LinkError> {
        check_image(chip.image())?;
        Ok(EmbeddedLink { chip, errors: 0, buffers: FrameBuffers::default() })
    }

    /// Turns the cost model on or off for the frames' latency and energy.
    pub fn set_timing(&mut self, table: Option<&'static CostTable>) {
        self.chip.set_timing(table);
    }

    /// The chip.
    pub fn chip(&self) -> &Chip {
        &self.chip
    }

    /// Frames refused so far.
    pub fn errors(&self) -> u32 {
        self.errors
    }
}

/// Whether an image can serve the control loop: it runs the I/O SNIP with
/// its two channels, and a spike frame holds all its probes.
pub fn check_image(image: &crate::Image) -> Result<(), LinkError> {
    if !image.snips.iter().any(|s| s == IoSnip::NAME) {
        return Err(LinkError::Image(format!("image '{}' does not run the '{}' SNIP", image.name, IoSnip::NAME)));
    }
    for ch in [IoSnip::BIAS_CHANNEL, IoSnip::SPIKE_CHANNEL] {
        if !image.channels.iter().any(|c| c.name == ch) {
            return Err(LinkError::Image(format!("image '{}' has no '{ch}' channel", image.name)));
        }
    }
    if image.spike_probes.len() > MAX_PROBES {
        return Err(LinkError::Image(format!(
            "image '{}' has {} spike probes; a frame carries {MAX_PROBES}",
            image.name,
            image.spike_probes.len()
        )));
    }
    Ok(())
}

/// Bias entries the image's bias channel carries in one message.
fn entries_fit(chip: &Chip) -> usize {
    let words = chip.image().channels.iter().find(|c| c.name == IoSnip::BIAS_CHANNEL).map_or(0, |c| c.message_words);
    (words as usize).saturating_sub(3) / 3
}

/// Runs one frame on `chip` through the I/O SNIP: the shared chip side of
/// every transport. A refused frame changes nothing on the chip.
pub fn serve_frame(
    chip: &mut Chip,
    frame: &BiasFrame,
    errors: &mut u32,
    buffers: &mut FrameBuffers,
) -> Result<SpikeFrame, LinkError> {
    let checked = check(frame, |cx| chip.has_compartment(cx)).and_then(|()| {
        if frame.len as usize > entries_fit(chip) {
            Err(FrameError::Length(frame.len))
        } else {
            Ok(())
        }
    });
    if let Err(e) = checked {
        *errors += 1;
        return Err(LinkError::Refused(e));
    }
    let mut reply = SpikeFrame::reply(frame.seq);
    let msg = &mut buffers.bias;
    msg.clear();
    msg.extend([frame.seq, frame.steps, frame.len]);
    for e in &frame.entries[..frame.len as usize] {
        msg.extend([e.cx, e.mant as u32, e.exp]);
    }
    let channel = |e: ChannelError| LinkError::Image(e.to_string());
    chip.write_channel(IoSnip::BIAS_CHANNEL, msg).map_err(channel)?;
    let (mut latency_ps, mut energy_fj) = (0, 0);
    for _ in 0..frame.steps {
        chip.step()?;
        if let Some(t) = chip.step_timing() {
            latency_ps += t.latency_ps;
            energy_fj += t.total_fj;
        }
    }
    let report = &mut buffers.report;
    if !chip.read_channel_into(IoSnip::SPIKE_CHANNEL, report).map_err(channel)? {
        return Err(LinkError::Image("the I/O SNIP wrote no report".into()));
    }
    let counts = &report[3..];
    reply.time_step = chip.time();
    reply.errors = *errors;
    reply.len = counts.len() as u32;
    reply.counts[..counts.len()].copy_from_slice(counts);
    reply.latency_ps = latency_ps;
    reply.energy_fj = energy_fj;
    Ok(reply)
}

impl Link for EmbeddedLink {
    fn exchange(&mut self, frame: &BiasFrame) -> Result<SpikeFrame, LinkError> {
        serve_frame(&mut self.chip, frame, &mut self.errors, &mut self.buffers)
    }

    fn reset(&mut self) -> Result<(), LinkError> {
        self.chip.reset();
        self.errors = 0;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::frame::{BiasEntry, BiasFrame};
    use super::*;
    use crate::image::{ChannelDir, ChannelSpec, Symbol};
    use crate::types::{BiasExp, BiasMant, CoreAddr, CxAddr, Decay, RefractDelay, VthMant};
    use crate::{CoreImage, CxProfile, Image, SnipRegistry};

    fn chip() -> Chip {
        let mut core = CoreImage::new(CoreAddr::new(0, 0));
        let p = CxProfile::lif(Decay::new(0).unwrap(), Decay::new(0).unwrap(), RefractDelay::new(1).unwrap());
        core.add_cx(p, VthMant::new(3).unwrap(), BiasMant::new(0).unwrap(), BiasExp::new(0).unwrap());
        let mut img = Image::new("link", 1);
        img.cores.push(core);
        img.snips.push(IoSnip::NAME.into());
        img.channels = vec![
            ChannelSpec { name: IoSnip::BIAS_CHANNEL.into(), dir: ChannelDir::ToChip, message_words: 6, slack: 2 },
            ChannelSpec { name: IoSnip::SPIKE_CHANNEL.into(), dir: ChannelDir::ToHost, message_words: 4, slack: 2 },
        ];
        img.spike_probes.push(Symbol { name: "cx".into(), cx: CxAddr::new(0, 0, 0) });
        Chip::new(&img, &SnipRegistry::builtin()).unwrap()
    }

    #[test]
    fn frames_run_through_the_io_snip() {
        let mut link = EmbeddedLink::new(chip()).unwrap();
        let cx = CxAddr::new(0, 0, 0).to_word();
        // Bias 100 from step 2 on, vth 192: spikes at steps 3 and 5, 7, … (refract 1: every other step once over).
        let reply = link.exchange(&BiasFrame::new(1, 10, &[BiasEntry { cx, mant: 100, exp: 0 }])).unwrap();
        assert_eq!((reply.seq, reply.time_step, reply.status, reply.len), (1, 10, 0, 1));
        assert!(reply.counts()[0] > 0);
        let reply = link.exchange(&BiasFrame::new(2, 1, &[])).unwrap();
        assert_eq!(reply.time_step, 11);
    }

    #[test]
    fn bad_frames_are_refused_and_counted() {
        let mut link = EmbeddedLink::new(chip()).unwrap();
        let mut f = BiasFrame::new(1, 1, &[]);
        f.version = 9;
        assert!(matches!(link.exchange(&f), Err(LinkError::Refused(FrameError::Version(9)))));
        let f = BiasFrame::new(2, 1, &[BiasEntry { cx: CxAddr::new(0, 0, 5).to_word(), mant: 1, exp: 0 }]);
        assert!(matches!(link.exchange(&f), Err(LinkError::Refused(FrameError::NoSuchCompartment(0)))));
        let mut f = BiasFrame::new(3, 1, &[]);
        f.len = 1000;
        assert!(matches!(link.exchange(&f), Err(LinkError::Refused(FrameError::Length(1000)))));
        assert_eq!(link.errors(), 3);
        // The link keeps serving, and nothing was applied or run.
        let reply = link.exchange(&BiasFrame::new(4, 1, &[])).unwrap();
        assert_eq!((reply.time_step, reply.errors), (1, 3));
    }
}

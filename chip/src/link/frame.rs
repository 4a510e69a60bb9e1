//! The frames of the host–chip link (docs/protocol.md): fixed-layout
//! `#[repr(C)]` structs of plain integers, the same for the embedded and
//! the inter-process transport. Const assertions pin their sizes.

use iceoryx2::prelude::ZeroCopySend;

use crate::types::CxAddr;

/// Version carried by every frame; a frame of another version is refused.
pub const PROTOCOL_VERSION: u32 = 1;
/// Bias entries one frame can carry (the Jaco controller writes 24).
pub const MAX_BIASES: usize = 64;
/// Spike counts one frame can carry (the Jaco controller reads 12).
pub const MAX_PROBES: usize = 64;
/// Most timesteps one frame may ask for, so that no frame holds the chip
/// for long (1,000 steps of a full 128-core chip take about half a second).
pub const MAX_STEPS_PER_FRAME: u32 = 1000;

/// One bias write: the compartment (`CxAddr::to_word`) and its registers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
pub struct BiasEntry {
    /// Compartment address word.
    pub cx: u32,
    /// Bias mantissa (±4095).
    pub mant: i32,
    /// Bias exponent (0–7).
    pub exp: u32,
}

/// Host → chip (Write channel): biases to set, then steps to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub struct BiasFrame {
    /// [`PROTOCOL_VERSION`].
    pub version: u32,
    /// Sequence number, echoed in the reply.
    pub seq: u32,
    /// Timesteps to run after applying the biases (≥ 1).
    pub steps: u32,
    /// Entries in use.
    pub len: u32,
    /// The entries; `entries[..len]` are used.
    pub entries: [BiasEntry; MAX_BIASES],
}

/// Why the chip refused a frame (the `status` of the reply).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[repr(u32)]
pub enum FrameError {
    /// The frame's version is not [`PROTOCOL_VERSION`].
    #[error("the frame has protocol version {0}; this chip speaks version 1")]
    Version(u32),
    /// `len` exceeds the frame's capacity or the image's bias channel.
    #[error("the frame announces {0} entries; a frame holds at most 64, and no more than the image's bias ports")]
    Length(u32),
    /// `steps` is 0.
    #[error("the frame asks for 0 steps")]
    NoSteps,
    /// An entry addresses a compartment the chip does not have.
    #[error("entry {0} addresses a compartment that does not exist")]
    NoSuchCompartment(u32),
    /// An entry's bias is outside the registers' ranges.
    #[error("entry {0} has a bias outside mantissa ±4095, exponent 0–7")]
    BiasRange(u32),
    /// No image is loaded.
    #[error("no image is loaded")]
    NoImage,
    /// `steps` exceeds [`MAX_STEPS_PER_FRAME`].
    #[error("the frame asks for {0} steps; a frame runs at most 1000")]
    TooManySteps(u32),
    /// The chip could not run the frame (a SNIP or channel fault); the
    /// server keeps serving, and a reset brings the chip back.
    #[error("the chip could not run the frame (a SNIP or channel fault)")]
    Failed,
}

impl FrameError {
    /// The status code a reply carries (0 is success).
    pub fn code(self) -> u32 {
        match self {
            FrameError::Version(_) => 1,
            FrameError::Length(_) => 2,
            FrameError::NoSteps => 3,
            FrameError::NoSuchCompartment(_) => 4,
            FrameError::BiasRange(_) => 5,
            FrameError::NoImage => 6,
            FrameError::TooManySteps(_) => 7,
            FrameError::Failed => 8,
        }
    }

    /// The error a reply's status code stands for (its index or value is
    /// not carried over the link; `None` for success).
    pub fn from_code(code: u32) -> Option<Self> {
        Some(match code {
            0 => return None,
            1 => FrameError::Version(0),
            2 => FrameError::Length(0),
            3 => FrameError::NoSteps,
            4 => FrameError::NoSuchCompartment(0),
            5 => FrameError::BiasRange(0),
            6 => FrameError::NoImage,
            7 => FrameError::TooManySteps(0),
            _ => FrameError::Failed,
        })
    }
}

/// Chip → host (Read channel): spike counts over the frame's steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub struct SpikeFrame {
    /// [`PROTOCOL_VERSION`].
    pub version: u32,
    /// The bias frame's sequence number.
    pub seq: u32,
    /// The chip's timestep counter after the run.
    pub time_step: u32,
    /// 0, or the [`FrameError::code`] of a refused frame.
    pub status: u32,
    /// Frames refused since the image was loaded.
    pub errors: u32,
    /// Counts in use (the image's spike probes).
    pub len: u32,
    /// Spike count per probe over the frame's steps.
    pub counts: [u32; MAX_PROBES],
    /// Modelled chip time of those steps, ps (0 when timing is off).
    pub latency_ps: u64,
    /// Modelled chip energy of those steps, fJ (0 when timing is off).
    pub energy_fj: u64,
}

impl BiasFrame {
    /// A frame writing `entries` and running `steps`.
    pub fn new(seq: u32, steps: u32, entries: &[BiasEntry]) -> Self {
        let mut f = BiasFrame {
            version: PROTOCOL_VERSION,
            seq,
            steps,
            len: entries.len() as u32,
            entries: [BiasEntry::default(); MAX_BIASES],
        };
        f.entries[..entries.len()].copy_from_slice(entries);
        f
    }
}

impl SpikeFrame {
    /// An empty reply to `seq`.
    pub fn reply(seq: u32) -> Self {
        SpikeFrame {
            version: PROTOCOL_VERSION,
            seq,
            time_step: 0,
            status: 0,
            errors: 0,
            len: 0,
            counts: [0; MAX_PROBES],
            latency_ps: 0,
            energy_fj: 0,
        }
    }

    /// The reply to a refused frame: its status code and the error count.
    pub fn refused(seq: u32, error: FrameError, errors: u32) -> Self {
        SpikeFrame { status: error.code(), errors, ..SpikeFrame::reply(seq) }
    }

    /// The counts in use.
    pub fn counts(&self) -> &[u32] {
        &self.counts[..(self.len as usize).min(MAX_PROBES)]
    }
}

const _: () = assert!(std::mem::size_of::<BiasEntry>() == 12);
const _: () = assert!(std::mem::size_of::<BiasFrame>() == 16 + 12 * MAX_BIASES);
const _: () = assert!(std::mem::size_of::<SpikeFrame>() == 24 + 4 * MAX_PROBES + 16);
const _: () = assert!(std::mem::offset_of!(SpikeFrame, latency_ps) == 24 + 4 * MAX_PROBES);

/// Checks a frame against the chip's compartments (`exists`) before anything is applied.
pub fn check(frame: &BiasFrame, exists: impl Fn(CxAddr) -> bool) -> Result<(), FrameError> {
    if frame.version != PROTOCOL_VERSION {
        return Err(FrameError::Version(frame.version));
    }
    if frame.len as usize > MAX_BIASES {
        return Err(FrameError::Length(frame.len));
    }
    if frame.steps == 0 {
        return Err(FrameError::NoSteps);
    }
    if frame.steps > MAX_STEPS_PER_FRAME {
        return Err(FrameError::TooManySteps(frame.steps));
    }
    for (i, e) in frame.entries[..frame.len as usize].iter().enumerate() {
        if !CxAddr::from_word(e.cx).is_some_and(&exists) {
            return Err(FrameError::NoSuchCompartment(i as u32));
        }
        if e.mant.unsigned_abs() > crate::spec::BIAS_MANT_MAX as u32 || e.exp > crate::spec::BIAS_EXP_MAX as u32 {
            return Err(FrameError::BiasRange(i as u32));
        }
    }
    Ok(())
}

/// Longest image path a control request carries, bytes.
pub const MAX_PATH: usize = 256;
/// Longest message a control response carries, bytes.
pub const MAX_MESSAGE: usize = 192;

/// What a control request asks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ControlOp {
    /// Load the image at `path` (and reset).
    Load = 1,
    /// Back to the state just after loading.
    Reset = 2,
    /// Report the time step, probes and error count.
    Status = 3,
    /// Stop serving.
    Shutdown = 4,
}

/// Host → server (control service, request).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub struct ControlRequest {
    /// [`PROTOCOL_VERSION`].
    pub version: u32,
    /// A [`ControlOp`] as its number.
    pub op: u32,
    /// Bytes of `path` in use.
    pub path_len: u32,
    /// UTF-8 image path (for `Load`).
    pub path: [u8; MAX_PATH],
}

/// Server → host (control service, response).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub struct ControlResponse {
    /// [`PROTOCOL_VERSION`].
    pub version: u32,
    /// 0 on success.
    pub status: u32,
    /// The chip's timestep counter.
    pub time_step: u32,
    /// Frames refused since the image was loaded.
    pub errors: u32,
    /// Spike probes of the loaded image.
    pub probes: u32,
    /// Bias ports of the loaded image.
    pub biases: u32,
    /// Bytes of `message` in use.
    pub message_len: u32,
    /// UTF-8 text: the error, or the image's name.
    pub message: [u8; MAX_MESSAGE],
}

impl ControlRequest {
    /// A request for `op`, with `path` for [`ControlOp::Load`] (cut at [`MAX_PATH`] bytes).
    pub fn new(op: ControlOp, path: &str) -> Self {
        let bytes = &path.as_bytes()[..path.len().min(MAX_PATH)];
        let mut r = ControlRequest {
            version: PROTOCOL_VERSION,
            op: op as u32,
            path_len: bytes.len() as u32,
            path: [0; MAX_PATH],
        };
        r.path[..bytes.len()].copy_from_slice(bytes);
        r
    }

    /// The path, if it is valid UTF-8 within bounds.
    pub fn path(&self) -> Option<&str> {
        std::str::from_utf8(self.path.get(..self.path_len as usize)?).ok()
    }
}

impl ControlResponse {
    /// A response with `status` and `message` (cut at [`MAX_MESSAGE`] bytes).
    pub fn new(status: u32, message: &str) -> Self {
        let mut end = message.len().min(MAX_MESSAGE);
        while !message.is_char_boundary(end) {
            end -= 1;
        }
        let mut r = ControlResponse {
            version: PROTOCOL_VERSION,
            status,
            time_step: 0,
            errors: 0,
            probes: 0,
            biases: 0,
            message_len: end as u32,
            message: [0; MAX_MESSAGE],
        };
        r.message[..end].copy_from_slice(&message.as_bytes()[..end]);
        r
    }

    /// The message text.
    pub fn message(&self) -> &str {
        self.message.get(..self.message_len as usize).and_then(|b| std::str::from_utf8(b).ok()).unwrap_or("")
    }
}

const _: () = assert!(std::mem::size_of::<ControlRequest>() == 12 + MAX_PATH);
const _: () = assert!(std::mem::size_of::<ControlResponse>() == 28 + MAX_MESSAGE);

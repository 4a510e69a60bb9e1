//! The link over iceoryx2 (docs/protocol.md): one service namespace per
//! board, `{board}/write` (bias frames, host → chip), `{board}/read` (spike
//! frames, chip → host) and `{board}/control` (request–response). The
//! server side is [`serve`] (`chipemu serve`); the host side is [`IpcLink`].

use std::time::{Duration, Instant};

use iceoryx2::node::NodeState;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use super::frame::{BiasFrame, ControlOp, ControlRequest, ControlResponse, SpikeFrame, PROTOCOL_VERSION};
use super::{serve_frame, Link, LinkError};
use crate::emulator::Chip;
use crate::image::Image;
use crate::snip::SnipRegistry;
use crate::timing::CostTable;

/// How long the host waits for a reply to a one-step frame or a status
/// request before it gives up on the server.
pub const REPLY_TIMEOUT: Duration = Duration::from_secs(1);
/// What a frame's wait grows by per step beyond the first: a board that runs
/// 100 steps a second (a full-size distributed board on a slow machine)
/// still answers in time.
pub const STEP_ALLOWANCE: Duration = Duration::from_millis(10);
/// How long loading or resetting an image may take: a large board's
/// image is read, checked and expanded on every rank.
pub const LOAD_TIMEOUT: Duration = Duration::from_secs(60);

/// `secs` as the wait for a one-step frame's reply (see
/// [`IpcLink::set_reply_timeout`]): a number of seconds in (0, 3600].
/// The error says what was wrong, for the caller to prefix with its name.
pub fn reply_timeout(secs: f64) -> Result<Duration, String> {
    if secs > 0.0 && secs <= 3600.0 {
        Ok(Duration::from_secs_f64(secs))
    } else {
        Err(format!("must be a number of seconds in (0, 3600], not {secs}"))
    }
}

/// How long to wait for the reply to a frame of `steps` steps, when a
/// one-step frame may take `reply`.
pub fn frame_timeout(reply: Duration, steps: u32) -> Duration {
    reply + STEP_ALLOWANCE * steps.saturating_sub(1)
}

/// How long to wait for the response to control request `op`.
fn control_timeout(op: u32) -> Duration {
    if op == ControlOp::Load as u32 || op == ControlOp::Reset as u32 {
        LOAD_TIMEOUT
    } else {
        REPLY_TIMEOUT
    }
}
/// How long the server busy-polls after the last frame before it sleeps.
const HOT_POLL: Duration = Duration::from_millis(20);
/// The shortest and the longest an idle server sleeps between polls.
const IDLE_SLEEP: Duration = Duration::from_micros(200);
const MAX_IDLE_SLEEP: Duration = Duration::from_millis(5);
/// How long after its last frame a server sleeps its longest between polls.
pub const QUIET_AFTER: Duration = HOT_POLL.saturating_add(MAX_IDLE_SLEEP.saturating_mul(8));

/// How long a server idle for `idle` sleeps before it polls again: an
/// eighth of that, within [IDLE_SLEEP, MAX_IDLE_SLEEP]. The first frame
/// after a pause then waits at most an eighth of the pause, and a server
/// left idle wakes 200 times a second rather than 5,000 (each wake-up takes
/// the CPU from whatever runs beside it).
fn idle_sleep(idle: Duration) -> Duration {
    (idle / 8).clamp(IDLE_SLEEP, MAX_IDLE_SLEEP)
}
/// How often the server looks for control requests.
const CONTROL_POLL: Duration = Duration::from_millis(1);
/// Frames a subscriber buffers.
const BUFFER: usize = 4;

/// iceoryx2 logs at warning level by default (e.g. that it runs without a
/// config file); keep it to errors unless `IOX2_LOG_LEVEL` says otherwise.
fn quiet_logs() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// The three service names of `board`.
pub fn service_names(board: &str) -> Result<[ServiceName; 3], LinkError> {
    let name = |suffix: &str| {
        ServiceName::new(&format!("{board}/{suffix}"))
            .map_err(|e| LinkError::Image(format!("board name '{board}': {e:?}")))
    };
    Ok([name("write")?, name("read")?, name("control")?])
}

fn iox<E: std::fmt::Debug>(what: &'static str) -> impl Fn(E) -> LinkError {
    move |e| LinkError::Disconnected(format!("{what}: {e:?}"))
}

/// What the server does between frames, reported on stderr as it happens.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct ServeStats {
    /// Frames served.
    pub frames: u64,
    /// Frames refused.
    pub refused: u64,
    /// Dead host nodes cleaned up.
    pub cleaned: u64,
}

/// Serves `board` until a shutdown request (or a termination signal).
/// Starts with `image` loaded if one is given; `costs` is the timing model
/// whose latency and energy the spike frames carry.
pub fn serve(
    board: &str,
    image: Option<Image>,
    registry: &SnipRegistry,
    costs: Option<&'static CostTable>,
    mut leader: Option<crate::distributed::Leader>,
) -> Result<ServeStats, LinkError> {
    quiet_logs();
    let [_, _, control] = service_names(board)?;
    // The image first: hosts find the services only once it is loaded (on
    // every rank of a distributed run).
    let mut chip = None;
    if let Some(img) = image {
        load(&img, registry, &mut leader, &mut chip).map_err(LinkError::Image)?;
    }
    if let Some(c) = &mut chip {
        c.set_timing(costs);
    }
    let node = NodeBuilder::new().create::<ipc::Service>().map_err(iox("creating the node"))?;
    let (write_service, read_service) = frame_services(&node, board)?;
    // One server per board: the control service holds one server port.
    // A server that was killed leaves its port behind; free such ports first.
    clean_dead_nodes();
    let control_service = node
        .service_builder(&control)
        .request_response::<ControlRequest, ControlResponse>()
        .max_servers(1)
        .open_or_create()
        .map_err(|e| {
            LinkError::Busy(format!("board '{board}' has a control service this server cannot share ({e:?})"))
        })?;
    let server = control_service.server_builder().create().map_err(|e| match e {
        iceoryx2::service::port_factory::server::ServerCreateError::ExceedsMaxSupportedServers => LinkError::Busy(
            format!("board '{board}' already has a running `chipemu serve`; stop it or serve another --board"),
        ),
        e => iox("the control server")(e),
    })?;
    let frames_in = write_service.subscriber_builder().create().map_err(iox("the write subscriber"))?;
    let frames_out = read_service.publisher_builder().create().map_err(iox("the read publisher"))?;

    let mut errors = 0u32;
    let mut buffers = super::FrameBuffers::default();
    let mut stats = ServeStats::default();
    let (mut last_frame, mut last_cleanup, mut last_control) = (Instant::now(), Instant::now(), Instant::now());
    eprintln!("chipemu serve: serving board '{board}'");
    loop {
        // Control requests are rare: look for them at most every millisecond,
        // so that the frame path stays short.
        let control_due = last_control.elapsed() >= CONTROL_POLL;
        if control_due {
            last_control = Instant::now();
        }
        while let Some(request) =
            if control_due { server.receive().map_err(iox("receiving a control request"))? } else { None }
        {
            let req = *request.payload();
            let (response, stop) = control_reply(&req, &mut chip, &mut errors, registry, costs, &mut leader);
            request.send_copy(response).map_err(iox("answering a control request"))?;
            if stop {
                eprintln!("chipemu serve: shutting down after {} frames ({} refused)", stats.frames, stats.refused);
                return Ok(stats);
            }
        }
        // Bias frames.
        let mut busy = false;
        while let Some(sample) = frames_in.receive().map_err(iox("receiving a frame"))? {
            busy = true;
            let frame: &BiasFrame = &sample;
            let reply = match &mut chip {
                None => {
                    errors += 1;
                    SpikeFrame::refused(frame.seq, super::frame::FrameError::NoImage, errors)
                }
                Some(c) => match serve_frame(c, frame, &mut errors, &mut buffers) {
                    Ok(r) => r,
                    Err(LinkError::Refused(e)) => {
                        stats.refused += 1;
                        eprintln!("chipemu serve: refused frame {}: {e}", frame.seq);
                        SpikeFrame::refused(frame.seq, e, errors)
                    }
                    Err(e) => {
                        // The server outlives whatever went wrong on the chip.
                        stats.refused += 1;
                        errors += 1;
                        eprintln!("chipemu serve: frame {} failed: {e}", frame.seq);
                        SpikeFrame::refused(frame.seq, super::frame::FrameError::Failed, errors)
                    }
                },
            };
            stats.frames += 1;
            frames_out.send_copy(reply).map_err(iox("sending a spike frame"))?;
        }
        if busy {
            last_frame = Instant::now();
            continue;
        }
        if last_frame.elapsed() < HOT_POLL {
            std::hint::spin_loop();
            continue;
        }
        // Idle: notice hosts that died, clean up after them, and sleep a little.
        if last_cleanup.elapsed() > Duration::from_secs(1) {
            last_cleanup = Instant::now();
            stats.cleaned += clean_dead_nodes();
        }
        if node.wait(idle_sleep(last_frame.elapsed())).is_err() {
            eprintln!("chipemu serve: terminated");
            return Ok(stats);
        }
    }
}

/// Loads `img` into `chip` if it can serve the control loop, replacing what
/// was there only then; with a `leader`, on every rank of the run.
fn load(
    img: &Image,
    registry: &SnipRegistry,
    leader: &mut Option<crate::distributed::Leader>,
    chip: &mut Option<Chip>,
) -> Result<(), String> {
    super::check_image(img).map_err(|e| e.to_string())?;
    let Some(l) = leader.as_mut() else {
        *chip = Some(Chip::new(img, registry).map_err(|e| e.to_string())?);
        return Ok(());
    };
    img.validate().and_then(|()| registry.check(img)).map_err(|e| e.to_string())?;
    crate::distributed::assign(img, l.ranks()).map_err(|e| e.to_string())?;
    if let Some(old) = chip.take() {
        l.unload(old);
    }
    *chip = Some(l.load(img, registry).map_err(|e| e.to_string())?);
    Ok(())
}

type FrameService<T> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;

/// `board`'s write and read services, opened or created. One host at a
/// time: one publisher of bias frames, one subscriber of spike frames (a
/// second host is refused when it connects).
fn frame_services(
    node: &Node<ipc::Service>,
    board: &str,
) -> Result<(FrameService<BiasFrame>, FrameService<SpikeFrame>), LinkError> {
    let [write, read, _] = service_names(board)?;
    let write_service = node
        .service_builder(&write)
        .publish_subscribe::<BiasFrame>()
        .max_publishers(1)
        .max_subscribers(1)
        .subscriber_max_buffer_size(BUFFER)
        .open_or_create()
        .map_err(iox("the write service"))?;
    let read_service = node
        .service_builder(&read)
        .publish_subscribe::<SpikeFrame>()
        .max_publishers(1)
        .max_subscribers(1)
        .subscriber_max_buffer_size(BUFFER)
        .open_or_create()
        .map_err(iox("the read service"))?;
    Ok((write_service, read_service))
}

/// The link's floor: answers every bias frame on `board` at once with an
/// empty spike frame, no chip and no checks behind it, until `frames`
/// frames have been answered or the process is signalled. `host bench`
/// times a bare ping-pong against it.
pub fn echo(board: &str, frames: u64) -> Result<(), LinkError> {
    quiet_logs();
    let node = NodeBuilder::new().create::<ipc::Service>().map_err(iox("creating the node"))?;
    let (write_service, read_service) = frame_services(&node, board)?;
    let frames_in = write_service.subscriber_builder().create().map_err(iox("the write subscriber"))?;
    let frames_out = read_service.publisher_builder().create().map_err(iox("the read publisher"))?;
    let mut answered = 0;
    let mut last = Instant::now();
    while answered < frames {
        while let Some(sample) = frames_in.receive().map_err(iox("receiving a frame"))? {
            frames_out.send_copy(SpikeFrame::reply(sample.seq)).map_err(iox("sending a spike frame"))?;
            answered += 1;
            last = Instant::now();
        }
        if last.elapsed() > HOT_POLL && node.wait(idle_sleep(last.elapsed())).is_err() {
            return Ok(());
        }
    }
    Ok(())
}

/// The host end of [`echo`]: a [`Link`] whose frames are answered by the
/// echo process, so that `host bench` times a bare ping-pong through the
/// same calls as the chip's link.
pub struct EchoLink {
    _node: Node<ipc::Service>,
    frames_out: Publisher<ipc::Service, BiasFrame, ()>,
    frames_in: Subscriber<ipc::Service, SpikeFrame, ()>,
    board: String,
}

impl EchoLink {
    /// Connects to the echo process serving `board`.
    pub fn connect(board: &str) -> Result<Self, LinkError> {
        quiet_logs();
        let node = NodeBuilder::new().create::<ipc::Service>().map_err(iox("creating the node"))?;
        let (write_service, read_service) = frame_services(&node, board)?;
        let frames_out = write_service.publisher_builder().create().map_err(iox("the write publisher"))?;
        let frames_in = read_service.subscriber_builder().create().map_err(iox("the read subscriber"))?;
        Ok(EchoLink { _node: node, frames_out, frames_in, board: board.to_string() })
    }
}

impl Link for EchoLink {
    fn exchange(&mut self, frame: &BiasFrame) -> Result<SpikeFrame, LinkError> {
        round_trip(&self.frames_out, &self.frames_in, frame, &self.board, REPLY_TIMEOUT)
    }

    fn reset(&mut self) -> Result<(), LinkError> {
        Ok(())
    }
}

/// Sends `frame` on `out` and spins until its reply arrives on `inp`
/// (late replies to earlier frames are dropped), for at most
/// [`frame_timeout`] of `reply`.
fn round_trip(
    out: &Publisher<ipc::Service, BiasFrame, ()>,
    inp: &Subscriber<ipc::Service, SpikeFrame, ()>,
    frame: &BiasFrame,
    board: &str,
    reply: Duration,
) -> Result<SpikeFrame, LinkError> {
    out.send_copy(*frame).map_err(iox("sending a bias frame"))?;
    let (start, wait) = (Instant::now(), frame_timeout(reply, frame.steps));
    loop {
        while let Some(reply) = inp.receive().map_err(iox("receiving a spike frame"))? {
            if reply.seq == frame.seq {
                return Ok(*reply);
            }
        }
        if start.elapsed() > wait {
            return Err(gone(board, wait));
        }
        std::hint::spin_loop();
    }
}

/// Removes the stale ports of nodes whose process died; returns how many.
fn clean_dead_nodes() -> u64 {
    let mut cleaned = 0;
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(dead) = state {
            if dead.try_remove_stale_resources().is_ok() {
                cleaned += 1;
                eprintln!("chipemu serve: a host died; its resources are cleaned up");
            }
        }
        CallbackProgression::Continue
    });
    cleaned
}

fn control_reply(
    req: &ControlRequest,
    chip: &mut Option<Chip>,
    errors: &mut u32,
    registry: &SnipRegistry,
    costs: Option<&'static CostTable>,
    leader: &mut Option<crate::distributed::Leader>,
) -> (ControlResponse, bool) {
    if req.version != PROTOCOL_VERSION {
        *errors += 1;
        return (
            ControlResponse::new(
                1,
                &format!("control request of protocol version {}; this server speaks {PROTOCOL_VERSION}", req.version),
            ),
            false,
        );
    }
    let status = |chip: &Option<Chip>, errors: u32, msg: &str| {
        let mut r = ControlResponse::new(0, msg);
        if let Some(c) = chip {
            r.time_step = c.time();
            r.probes = c.spike_probes().len() as u32;
            r.biases = c.bias_ports().len() as u32;
        }
        r.errors = errors;
        r
    };
    match req.op {
        op if op == ControlOp::Load as u32 => {
            let Some(path) = req.path() else {
                return (ControlResponse::new(2, "the image path is not valid UTF-8"), false);
            };
            let loaded = Image::load_for(path.as_ref(), registry)
                .map_err(|e| e.to_string())
                .and_then(|img| load(&img, registry, leader, chip).map_err(|e| format!("{path}: {e}")));
            match loaded {
                Ok(()) => {
                    let c = chip.as_mut().expect("just loaded");
                    c.set_timing(costs);
                    let name = c.image().name.clone();
                    *errors = 0;
                    (status(chip, 0, &name), false)
                }
                Err(e) => (ControlResponse::new(3, &e), false),
            }
        }
        op if op == ControlOp::Reset as u32 => match chip {
            Some(c) => {
                c.reset();
                *errors = 0;
                (status(chip, 0, "reset"), false)
            }
            None => (ControlResponse::new(4, "no image is loaded"), false),
        },
        op if op == ControlOp::Status as u32 => {
            (status(chip, *errors, chip.as_ref().map_or("no image", |c| c.image().name.as_str())), false)
        }
        op if op == ControlOp::Shutdown as u32 => (status(chip, *errors, "shutting down"), true),
        op => {
            *errors += 1;
            (ControlResponse::new(5, &format!("unknown control operation {op}")), false)
        }
    }
}

/// The host's end of the link: a running `chipemu serve` on `board`.
pub struct IpcLink {
    node: Node<ipc::Service>,
    frames_out: Publisher<ipc::Service, BiasFrame, ()>,
    frames_in: Subscriber<ipc::Service, SpikeFrame, ()>,
    control: ControlPort,
    board: String,
    /// The step counter the next reply should show before its own steps:
    /// a reply that disagrees means another client reset or reloaded the chip.
    clock: Option<u32>,
    /// How long a one-step frame may take (see [`IpcLink::set_reply_timeout`]).
    reply_timeout: Duration,
}

impl IpcLink {
    /// Connects to the server of `board`; fails at once if none is running.
    pub fn connect(board: &str) -> Result<Self, LinkError> {
        quiet_logs();
        let [write, read, control] = service_names(board)?;
        let node = NodeBuilder::new().create::<ipc::Service>().map_err(iox("creating the node"))?;
        let write_service =
            node.service_builder(&write).publish_subscribe::<BiasFrame>().open().map_err(absent(board))?;
        let read_service =
            node.service_builder(&read).publish_subscribe::<SpikeFrame>().open().map_err(absent(board))?;
        let control_service = node
            .service_builder(&control)
            .request_response::<ControlRequest, ControlResponse>()
            .open()
            .map_err(absent(board))?;
        // A host that died keeps its ports until someone cleans up after it.
        clean_dead_nodes();
        let busy =
            || LinkError::Busy(format!("board '{board}' is in use by another host; one host drives a board at a time"));
        let link = IpcLink {
            frames_out: write_service.publisher_builder().create().map_err(|_| busy())?,
            frames_in: read_service.subscriber_builder().create().map_err(|_| busy())?,
            control: control_service.client_builder().create().map_err(iox("the control client"))?,
            node,
            board: board.to_string(),
            clock: None,
            reply_timeout: REPLY_TIMEOUT,
        };
        Ok(link)
    }

    /// Sends a control request and waits for its response (at most
    /// [`LOAD_TIMEOUT`] for a load or reset, [`REPLY_TIMEOUT`] otherwise).
    pub fn request(&mut self, req: &ControlRequest) -> Result<ControlResponse, LinkError> {
        ask(&self.control, req, &self.board)
    }

    /// Asks the server to load the image at `path`.
    pub fn load(&mut self, path: &str) -> Result<ControlResponse, LinkError> {
        let r = self.request(&ControlRequest::new(ControlOp::Load, path))?;
        if r.status != 0 {
            return Err(LinkError::Image(r.message().to_string()));
        }
        self.clock = Some(r.time_step);
        Ok(r)
    }

    /// How long to wait for the reply to a one-step frame before calling
    /// the server gone ([`REPLY_TIMEOUT`] unless set): longer for a board
    /// whose ranks share cores with other work, as on a loaded machine.
    pub fn set_reply_timeout(&mut self, wait: Duration) {
        self.reply_timeout = wait;
    }

    /// The node, for waiting on signals.
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }
}

impl Link for IpcLink {
    fn exchange(&mut self, frame: &BiasFrame) -> Result<SpikeFrame, LinkError> {
        let reply = round_trip(&self.frames_out, &self.frames_in, frame, &self.board, self.reply_timeout)?;
        if let Some(e) = super::frame::FrameError::from_code(reply.status) {
            return Err(LinkError::Refused(e));
        }
        let expected = self.clock.map(|t| t.wrapping_add(frame.steps));
        if expected.is_some_and(|t| t != reply.time_step) {
            self.clock = None;
            return Err(LinkError::Interrupted(format!(
                "the chip on board '{}' was reset or reloaded by another client during this run \
                 (its step counter is {}, this run expected {})",
                self.board,
                reply.time_step,
                expected.unwrap_or_default()
            )));
        }
        self.clock = Some(reply.time_step);
        Ok(reply)
    }

    fn reset(&mut self) -> Result<(), LinkError> {
        let r = self.request(&ControlRequest::new(ControlOp::Reset, ""))?;
        if r.status != 0 {
            return Err(LinkError::Image(r.message().to_string()));
        }
        self.clock = Some(r.time_step);
        Ok(())
    }
}

type ControlPort = iceoryx2::port::client::Client<ipc::Service, ControlRequest, (), ControlResponse, ()>;

fn gone(board: &str, waited: Duration) -> LinkError {
    let secs = waited.as_millis() as f64 / 1000.0;
    LinkError::Disconnected(format!("on board '{board}' did not answer within {secs} s"))
}

/// Sends `req` on `control` and waits for the response (see [`control_timeout`]).
fn ask(control: &ControlPort, req: &ControlRequest, board: &str) -> Result<ControlResponse, LinkError> {
    let pending = control.send_copy(*req).map_err(iox("sending a control request"))?;
    let (start, wait) = (Instant::now(), control_timeout(req.op));
    loop {
        if let Some(r) = pending.receive().map_err(iox("receiving a control response"))? {
            return Ok(*r.payload());
        }
        if start.elapsed() > wait {
            return Err(gone(board, wait));
        }
        std::thread::yield_now();
    }
}

/// A control-only client of a board's server (status, load, reset,
/// shutdown), for tools beside the host that drives the board.
pub struct ControlClient {
    _node: Node<ipc::Service>,
    control: ControlPort,
    board: String,
}

impl ControlClient {
    /// Connects to the control service of `board`.
    pub fn connect(board: &str) -> Result<Self, LinkError> {
        quiet_logs();
        let [_, _, control] = service_names(board)?;
        let node = NodeBuilder::new().create::<ipc::Service>().map_err(iox("creating the node"))?;
        let service = node
            .service_builder(&control)
            .request_response::<ControlRequest, ControlResponse>()
            .open()
            .map_err(absent(board))?;
        let control = service.client_builder().create().map_err(iox("the control client"))?;
        Ok(ControlClient { _node: node, control, board: board.to_string() })
    }

    /// Sends a control request and waits for its response.
    pub fn request(&mut self, req: &ControlRequest) -> Result<ControlResponse, LinkError> {
        ask(&self.control, req, &self.board)
    }
}

fn absent<E>(board: &str) -> impl Fn(E) -> LinkError + '_ {
    move |_| {
        LinkError::Disconnected(format!("on board '{board}' is not running (start `chipemu serve --board {board}`)"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn idle_servers_back_off_to_a_few_polls_a_second() {
        assert_eq!(idle_sleep(HOT_POLL), Duration::from_micros(2500));
        assert_eq!(idle_sleep(Duration::ZERO), IDLE_SLEEP);
        assert_eq!(idle_sleep(QUIET_AFTER), MAX_IDLE_SLEEP);
        assert_eq!(idle_sleep(Duration::from_millis(30)), Duration::from_micros(3750));
        assert_eq!(idle_sleep(Duration::from_secs(3600)), MAX_IDLE_SLEEP);
    }

    #[test]
    fn waits_grow_with_the_work_asked() {
        let r = REPLY_TIMEOUT;
        assert_eq!(frame_timeout(r, 0), REPLY_TIMEOUT);
        assert_eq!(frame_timeout(r, 1), REPLY_TIMEOUT);
        assert_eq!(frame_timeout(r, 1001), REPLY_TIMEOUT + Duration::from_secs(10));
        assert_eq!(frame_timeout(Duration::from_secs(5), 2), Duration::from_millis(5010));
        assert!(frame_timeout(r, u32::MAX) > Duration::from_secs(40_000_000), "no overflow");
        assert_eq!(reply_timeout(2.5), Ok(Duration::from_millis(2500)));
        assert_eq!(reply_timeout(3600.0), Ok(Duration::from_secs(3600)));
        for bad in [0.0, -1.0, 3600.5, f64::NAN, f64::INFINITY] {
            assert!(reply_timeout(bad).is_err_and(|e| e.contains("(0, 3600]")), "{bad}");
        }
        assert_eq!(control_timeout(ControlOp::Load as u32), LOAD_TIMEOUT);
        assert_eq!(control_timeout(ControlOp::Reset as u32), LOAD_TIMEOUT);
        assert_eq!(control_timeout(ControlOp::Status as u32), REPLY_TIMEOUT);
        let msg = gone("b", frame_timeout(r, 1)).to_string();
        assert!(msg.contains("did not answer within 1 s"), "{msg}");
        assert!(gone("b", frame_timeout(r, 3)).to_string().contains("within 1.02 s"));
    }
}

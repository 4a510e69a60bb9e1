//! `host bench`: the link's round trip over iceoryx2 between two processes
//! (write frame → run one timestep → read frame) beside a bare iceoryx2
//! ping-pong and the embedded frame, timed in turn, and the closed loop's
//! speed as a multiple of real time at a 1 ms control step.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::{Mutex, Once};
use std::time::{Duration, Instant};

use chip::link::frame::{BiasFrame, ControlOp, ControlRequest};
use chip::link::ipc::IpcLink;
use chip::link::Link;
use serde::Serialize;

use crate::run::{embedded_jaco, ipc_jaco, run_jaco, ControllerKind, HostError};

/// One line of `host bench`.
#[derive(Debug, Clone, Serialize)]
pub struct BenchLine {
    /// What was measured.
    pub measure: String,
    /// Median, µs (round trip) or the real-time factor (closed loop).
    pub median: f64,
    /// 99th percentile, µs (round trip only).
    pub p99: Option<f64>,
    /// Samples (round trip) or simulated milliseconds (closed loop).
    pub n: u64,
}

/// The `chipemu serve` processes this process started, where a termination
/// signal can find them: Ctrl-C or SIGTERM stops them too.
static SERVERS: Mutex<Vec<Child>> = Mutex::new(Vec::new());

/// Stops the server when dropped (the normal way out).
struct ServerGuard;

impl Drop for ServerGuard {
    fn drop(&mut self) {
        stop_server();
    }
}

fn stop_server() {
    for mut child in SERVERS.lock().unwrap_or_else(|e| e.into_inner()).drain(..) {
        let _ = child.kill();
        let _ = child.wait();
    }
}

/// Starts `chipemu serve --board BOARD [extra…]`; `ready` says when it serves.
fn start_server(
    chipemu: &Path,
    board: &str,
    extra: &[&str],
    ready: &dyn Fn() -> bool,
) -> Result<ServerGuard, HostError> {
    static HANDLER: Once = Once::new();
    HANDLER.call_once(|| {
        // Exit as a signal would (128 + SIGINT), after stopping the server.
        let _ = ctrlc::set_handler(|| {
            stop_server();
            std::process::exit(130);
        });
    });
    let child = Command::new(chipemu)
        .args(["serve", "--board", board])
        .args(extra)
        .stderr(Stdio::null())
        .spawn()
        .map_err(|source| HostError::Io { path: chipemu.display().to_string(), err: source })?;
    SERVERS.lock().unwrap_or_else(|e| e.into_inner()).push(child);
    let server = ServerGuard;
    let start = Instant::now();
    while !ready() {
        if start.elapsed() > Duration::from_secs(10) {
            return Err(HostError::Ports(format!("{} did not start serving '{board}'", chipemu.display())));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    Ok(server)
}

/// How many blocks the round trips of each kind are timed in, taking turns.
const BLOCKS: usize = 10;

/// (median, 99th percentile, count) of `times`.
fn percentiles(mut times: Vec<f64>) -> (f64, f64, u64) {
    times.sort_by(f64::total_cmp);
    let pick = |q: f64| times[((times.len() - 1) as f64 * q).round() as usize];
    (pick(0.5), pick(0.99), times.len() as u64)
}

/// Runs the benchmark with the `chipemu` binary at `chipemu`, writing the
/// controller image into `scratch`.
pub fn bench(
    chipemu: &Path,
    scratch: &Path,
    round_trips: usize,
    loop_seconds: f64,
) -> Result<Vec<BenchLine>, HostError> {
    let board = format!("bench-{}", std::process::id());
    let _server = start_server(chipemu, &board, &[], &|| IpcLink::connect(&board).is_ok())?;
    std::fs::create_dir_all(scratch)
        .map_err(|source| HostError::Io { path: scratch.display().to_string(), err: source })?;
    let (controller, mut link) = ipc_jaco(&board, &scratch.join("bench.img"))?;
    // The controller's own frame: 24 biases, one step.
    let entries: Vec<_> = controller
        .image
        .bias_ports
        .iter()
        .map(|p| chip::link::frame::BiasEntry { cx: p.cx.to_word(), mant: 100, exp: 0 })
        .collect();
    // The chip's own share: the same frames through the embedded link.
    let mut embedded = embedded_jaco()?.1;
    // The floor: a bare iceoryx2 ping-pong of the same frames against an
    // echo process, no chip and no checks behind it.
    let echo_board = format!("{board}-echo");
    let per_block = round_trips.div_ceil(BLOCKS).max(1);
    let warm_up = (per_block / 10).max(10);
    let echoed = (BLOCKS * (per_block + warm_up)) as u64;
    // With room for the frames of the readiness check below.
    let _echo = start_server(chipemu, &echo_board, &["--echo", &(echoed + 100).to_string()], &|| {
        chip::link::ipc::EchoLink::connect(&echo_board)
            .and_then(|mut e| e.exchange(&BiasFrame::new(u32::MAX, 1, &entries)))
            .is_ok()
    })?;
    let mut echo = chip::link::ipc::EchoLink::connect(&echo_board)?;
    // The three are timed in turn, a block each, so that all three see the
    // same phases of a shared machine; before each block the process timed
    // last has backed off to its slowest polls, and the block's first frames
    // warm up.
    let mut links: [&mut dyn Link; 3] = [&mut link, &mut embedded, &mut echo];
    let mut times: [Vec<f64>; 3] = Default::default();
    let mut seq = 0u32;
    for _ in 0..BLOCKS {
        for (link, times) in links.iter_mut().zip(&mut times) {
            std::thread::sleep(chip::link::ipc::QUIET_AFTER);
            for i in 0..per_block + warm_up {
                let frame = BiasFrame::new(seq, 1, &entries);
                seq = seq.wrapping_add(1);
                let t = Instant::now();
                link.exchange(&frame)?;
                if i >= warm_up {
                    times.push(t.elapsed().as_secs_f64() * 1e6);
                }
            }
        }
    }
    let [link_rt, chip_rt, ping_rt] = times.map(percentiles);
    let mut out = vec![
        BenchLine { measure: "link_round_trip_us".into(), median: link_rt.0, p99: Some(link_rt.1), n: link_rt.2 },
        BenchLine { measure: "iceoryx2_ping_pong_us".into(), median: ping_rt.0, p99: Some(ping_rt.1), n: ping_rt.2 },
        BenchLine {
            measure: "link_over_ping_pong".into(),
            median: link_rt.0 / ping_rt.0,
            p99: Some(link_rt.1 / ping_rt.1),
            n: link_rt.2,
        },
        BenchLine { measure: "embedded_frame_us".into(), median: chip_rt.0, p99: Some(chip_rt.1), n: chip_rt.2 },
        BenchLine {
            measure: "link_over_ping_pong_plus_chip".into(),
            median: link_rt.0 / (ping_rt.0 + chip_rt.0),
            p99: Some(link_rt.1 / (ping_rt.1 + chip_rt.1)),
            n: link_rt.2,
        },
    ];
    let (start, mut target) = (plant::arms::JACO_START, plant::arms::JACO_START);
    target[0] += 0.5;
    let t = Instant::now();
    let (embedded, mut emb) = embedded_jaco()?;
    run_jaco(ControllerKind::SnnChip, start, target, loop_seconds, Some(&mut emb), Some(&embedded))?;
    out.push(BenchLine {
        measure: "closed_loop_realtime_factor_embedded".into(),
        median: loop_seconds / t.elapsed().as_secs_f64(),
        p99: None,
        n: (loop_seconds * 1000.0).round() as u64,
    });
    link.reset()?;
    let t = Instant::now();
    run_jaco(ControllerKind::SnnChip, start, target, loop_seconds, Some(&mut link), Some(&controller))?;
    out.push(BenchLine {
        measure: "closed_loop_realtime_factor_ipc".into(),
        median: loop_seconds / t.elapsed().as_secs_f64(),
        p99: None,
        n: (loop_seconds * 1000.0).round() as u64,
    });
    let _ = link.request(&ControlRequest::new(ControlOp::Shutdown, ""));
    Ok(out)
}

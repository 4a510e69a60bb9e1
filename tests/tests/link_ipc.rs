//! The real `chipemu serve` and a real `host` over iceoryx2: identical to
//! the embedded run, and the faults of issue 5 (a refused frame, a host that
//! dies, a server that dies, no server at all). Every test has its own
//! board name, so they run in parallel, and stops its server.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use chip::link::frame::{BiasEntry, BiasFrame, ControlOp, ControlRequest, FrameError};
use chip::link::ipc::IpcLink;
use chip::link::{Link, LinkError};
use e2e::{bin, Scratch, Server};

fn host(args: &[&str]) -> Command {
    let mut c = Command::new(bin("host"));
    c.args(args);
    c
}

/// `host run` against `board` over iceoryx2 for `seconds`, writing to `out`.
fn ipc_run(board: &str, seconds: &str, out: &std::path::Path) -> Command {
    host(&["run", "--chip", "ipc", "--board", board, "--duration", seconds, "--out", out.to_str().unwrap()])
}

#[test]
fn ipc_and_embedded_runs_are_identical() {
    let server = Server::start("same");
    let dir = Scratch::new("same");
    let (ipc, emb) = (dir.path("ipc"), dir.path("emb"));
    let o = ipc_run(&server.1, "1", &ipc).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = host(&["run", "--duration", "1", "--out", emb.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success());
    for file in ["trajectory.csv", "spikes.csv", "metrics.json"] {
        assert!(std::fs::read(ipc.join(file)).unwrap() == std::fs::read(emb.join(file)).unwrap(), "{file} differs");
    }
}

#[test]
fn refused_frames_are_counted_and_the_server_keeps_serving() {
    let server = Server::start("refuse");
    let dir = Scratch::new("refuse");
    let img = dir.path("jaco.img");
    compiler::shipped::compile("jaco").unwrap().image.save(&img).unwrap();
    let mut link = IpcLink::connect(&server.1).unwrap();
    link.load(img.to_str().unwrap()).unwrap();
    let mut wrong = BiasFrame::new(1, 1, &[]);
    wrong.version = 9;
    assert!(matches!(link.exchange(&wrong), Err(LinkError::Refused(FrameError::Version(_)))));
    let mut long = BiasFrame::new(2, 1, &[]);
    long.len = 999;
    assert!(matches!(link.exchange(&long), Err(LinkError::Refused(FrameError::Length(_)))));
    let nowhere = BiasFrame::new(3, 1, &[BiasEntry { cx: chip::CxAddr::new(0, 9, 0).to_word(), mant: 1, exp: 0 }]);
    assert!(matches!(link.exchange(&nowhere), Err(LinkError::Refused(FrameError::NoSuchCompartment(_)))));
    let ok = link.exchange(&BiasFrame::new(4, 3, &[])).unwrap();
    assert_eq!((ok.status, ok.errors, ok.time_step), (0, 3, 3));
    let status = link.request(&ControlRequest::new(ControlOp::Status, "")).unwrap();
    assert_eq!((status.errors, status.probes, status.biases), (3, 60, 24));
    let bad = link.request(&ControlRequest { version: 7, ..ControlRequest::new(ControlOp::Status, "") }).unwrap();
    assert_ne!(bad.status, 0);
    assert!(bad.message().contains("protocol version 7"));
}

#[test]
fn a_host_that_dies_mid_run_does_not_stop_the_server() {
    let server = Server::start("hostdies");
    let dir = Scratch::new("hostdies");
    let mut doomed = ipc_run(&server.1, "60", &dir.path("a")).stderr(Stdio::null()).spawn().unwrap();
    std::thread::sleep(Duration::from_millis(800));
    doomed.kill().unwrap(); // SIGKILL: no chance to clean up
    doomed.wait().unwrap();
    let o = ipc_run(&server.1, "0.5", &dir.path("b")).output().unwrap();
    assert!(o.status.success(), "the next host was not served: {}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_host_exits_soon_after_its_server_dies() {
    let mut server = Server::start("serverdies");
    let dir = Scratch::new("serverdies");
    let mut h = ipc_run(&server.1, "60", &dir.path("a")).stderr(Stdio::piped()).spawn().unwrap();
    std::thread::sleep(Duration::from_millis(800));
    server.0.kill().unwrap();
    let killed = Instant::now();
    let status = loop {
        if let Some(s) = h.try_wait().unwrap() {
            break s;
        }
        assert!(killed.elapsed() < Duration::from_secs(5), "the host hangs after its server died");
        std::thread::sleep(Duration::from_millis(10));
    };
    let waited = killed.elapsed();
    assert_eq!(status.code(), Some(2));
    let mut err = String::new();
    std::io::Read::read_to_string(h.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(err.contains("did not answer within 1 s"), "{err}");
    assert!(waited < Duration::from_millis(1500), "took {waited:?}");
}

#[test]
fn a_host_without_a_server_says_so() {
    let board = format!("e2e-{}-nobody", std::process::id());
    let dir = Scratch::new("nobody");
    let start = Instant::now();
    let o =
        host(&["run", "--chip", "ipc", "--board", &board, "--out", dir.path("a").to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is not running"), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(start.elapsed() < Duration::from_secs(5));
}

#[test]
fn a_second_server_on_a_busy_board_is_refused() {
    let server = Server::start("busy");
    let o = Command::new(bin("chipemu")).args(["serve", "--board", &server.1]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("already has a running `chipemu serve`"), "{e}");
    // The first server still serves.
    let mut link = IpcLink::connect(&server.1).unwrap();
    assert_eq!(link.request(&ControlRequest::new(ControlOp::Status, "")).unwrap().status, 0);
}

/// Processes whose command line contains `needle` (Linux /proc).
fn processes_with(needle: &str) -> Vec<u32> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else { continue };
        let cmd = std::fs::read(entry.path().join("cmdline")).unwrap_or_default();
        let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
        if cmd.contains(needle) {
            out.push(pid);
        }
    }
    out
}

#[test]
fn host_bench_stops_its_server_when_terminated() {
    let mut bench = Command::new(bin("host"))
        .args(["bench", "--round-trips", "10000000", "--seconds", "100"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let needle = format!("serve --board bench-{}", bench.id());
    let start = Instant::now();
    while processes_with(&needle).is_empty() {
        assert!(start.elapsed() < Duration::from_secs(10), "host bench never started its server");
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = Command::new("kill").args(["-TERM", &bench.id().to_string()]).status().unwrap();
    assert!(status.success());
    let code = bench.wait().unwrap();
    assert!(!code.success(), "a terminated bench does not report success");
    let start = Instant::now();
    while !processes_with(&needle).is_empty() {
        assert!(start.elapsed() < Duration::from_secs(3), "the server outlived host bench");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn host_bench_prints_the_link_beside_a_bare_ping_pong() {
    let o = Command::new(bin("host"))
        .args(["bench", "--json", "--round-trips", "200", "--seconds", "0.2"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let lines: Vec<serde_json::Value> =
        String::from_utf8_lossy(&o.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let get = |m: &str| lines.iter().find(|l| l["measure"] == m).unwrap_or_else(|| panic!("no {m}")).clone();
    let (link, ping, ratio) = (get("link_round_trip_us"), get("iceoryx2_ping_pong_us"), get("link_over_ping_pong"));
    let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap();
    assert!(f(&ping, "median") > 0.0 && f(&link, "median") > 0.0);
    assert!(
        (f(&ratio, "median") - f(&link, "median") / f(&ping, "median")).abs() < 1e-9,
        "the ratio is of the medians"
    );
    assert!((f(&ratio, "p99") - f(&link, "p99") / f(&ping, "p99")).abs() < 1e-9);
}

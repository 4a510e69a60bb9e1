//! `chipemu serve` against malformed frames and control requests: each is
//! refused with its documented status, none takes more than a moment, and
//! afterwards the server still serves a run identical to the embedded one.
//! A second host, and a reset by another client during a run, are refused
//! or reported to the host that was running.

use std::process::Command;
use std::time::{Duration, Instant};

use chip::link::frame::{BiasEntry, BiasFrame, ControlOp, ControlRequest, FrameError, MAX_BIASES};
use chip::link::ipc::{ControlClient, IpcLink};
use chip::link::{Link, LinkError};
use e2e::{bin, Scratch, Server};

fn compile(dir: &Scratch, name: &str, text: &str) -> String {
    let path = dir.path(&format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    let image = compiler::compile_file(&path).unwrap().image;
    let img = dir.path(&format!("{name}.img"));
    image.save(&img).unwrap();
    img.display().to_string()
}

/// A frame of `len` entries all writing a valid bias to `cx`.
fn frame(cx: u32, len: usize, steps: u32) -> BiasFrame {
    let entries = vec![BiasEntry { cx, mant: 100, exp: 0 }; len.min(MAX_BIASES)];
    let mut f = BiasFrame::new(1, steps, &entries);
    f.len = len as u32;
    f
}

#[test]
fn malformed_frames_and_requests_are_refused_and_the_server_keeps_serving() {
    let server = Server::start("faults");
    let board = server.1.clone();
    let dir = Scratch::new("faults");
    let jaco = dir.path("jaco.img");
    compiler::shipped::compile("jaco").unwrap().image.save(&jaco).unwrap();
    let many = compile(
        &dir,
        "many",
        "[network]\nname = \"many\"\nsnips = [\"io\"]\n[[population]]\nname = \"p\"\nsize = 106\nthreshold = 1.0\n\
         [[output]]\nname = \"p\"\npopulation = \"p\"\n",
    );
    let no_io = compile(&dir, "no_io", "[network]\nname = \"no_io\"\n[[population]]\nname = \"p\"\nthreshold = 1.0\n");
    let fifo = dir.path("fifo.img");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());

    let mut link = IpcLink::connect(&board).unwrap();
    // Control requests.
    let mut ask = |req: ControlRequest| {
        let t = Instant::now();
        let r = link.request(&req).unwrap();
        assert!(t.elapsed() < Duration::from_secs(2), "answered at once");
        r
    };
    let mut bad_version = ControlRequest::new(ControlOp::Status, "");
    bad_version.version = 9;
    assert_eq!(ask(bad_version).status, 1);
    let mut bad_op = ControlRequest::new(ControlOp::Status, "");
    bad_op.op = 77;
    assert_eq!(ask(bad_op).status, 5);
    let mut long = ControlRequest::new(ControlOp::Load, "x");
    long.path_len = 1000;
    assert_eq!(ask(long).status, 2);
    for (path, why) in [
        ("/dev/zero", "not a regular file"),
        (fifo.to_str().unwrap(), "not a regular file"),
        ("/no/such/image.img", "No such file"),
        (many.as_str(), "106 spike probes"),
        (no_io.as_str(), "does not run the 'io' SNIP"),
    ] {
        let r = ask(ControlRequest::new(ControlOp::Load, path));
        assert_eq!(r.status, 3, "{path}");
        assert!(r.message().contains(why), "{path}: {}", r.message());
    }
    // Frames, against the Jaco controller (24 bias ports).
    link.load(jaco.to_str().unwrap()).unwrap();
    link.reset().unwrap();
    let cx = compiler::shipped::compile("jaco").unwrap().image.bias_ports[0].cx.to_word();
    let mut bad = Vec::new();
    let mut v = frame(cx, 1, 1);
    v.version = 9;
    bad.push((v, FrameError::Version(0)));
    for len in [25, 64, 65, 1 << 31] {
        bad.push((frame(cx, len, 1), FrameError::Length(0)));
    }
    bad.push((frame(cx, 1, 0), FrameError::NoSteps));
    bad.push((frame(cx, 1, 1_000_000_000), FrameError::TooManySteps(0)));
    bad.push((frame(u32::MAX, 1, 1), FrameError::NoSuchCompartment(0)));
    for (mant, exp) in [(i32::MIN, 0), (4096, 0), (1, 8)] {
        let mut f = frame(cx, 1, 1);
        f.entries[0].mant = mant;
        f.entries[0].exp = exp;
        bad.push((f, FrameError::BiasRange(0)));
    }
    for (f, want) in bad {
        let t = Instant::now();
        match link.exchange(&f) {
            Err(LinkError::Refused(e)) => assert_eq!(e.code(), want.code(), "{f:?}"),
            other => panic!("expected a refusal {want:?}, got {other:?}"),
        }
        assert!(t.elapsed() < Duration::from_secs(2));
    }
    // A good frame still runs, and the step counter moves on from it.
    link.exchange(&frame(cx, 24, 5)).unwrap();
    // One host at a time.
    match IpcLink::connect(&board) {
        Err(LinkError::Busy(m)) => assert!(m.contains("in use by another host"), "{m}"),
        other => panic!("a second host must be refused, got {:?}", other.map(|_| ())),
    }
    // A reset by another client in the middle of the run is reported to the running host.
    let mut tool = ControlClient::connect(&board).unwrap();
    assert_eq!(tool.request(&ControlRequest::new(ControlOp::Reset, "")).unwrap().status, 0);
    match link.exchange(&frame(cx, 24, 5)) {
        Err(LinkError::Interrupted(m)) => assert!(m.contains("reset or reloaded by another client"), "{m}"),
        other => panic!("expected the reset to be reported, got {other:?}"),
    }
    drop(link);
    // After all that, a correct run, identical to the embedded one.
    let (ipc, emb) = (dir.path("ipc"), dir.path("emb"));
    let o = Command::new(bin("host"))
        .args(["run", "--chip", "ipc", "--board", &board, "--duration", "0.5", "--out", ipc.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o =
        Command::new(bin("host")).args(["run", "--duration", "0.5", "--out", emb.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success());
    for f in ["trajectory.csv", "spikes.csv", "metrics.json"] {
        assert!(std::fs::read(ipc.join(f)).unwrap() == std::fs::read(emb.join(f)).unwrap(), "{f} differs");
    }
}

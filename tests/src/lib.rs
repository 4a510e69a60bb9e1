//! Helpers for the end-to-end tests in `tests/`: locate (and build) the
//! workspace's binaries and give each test its own scratch directory.
#![deny(missing_docs)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::process::{Child, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use chip::link::frame::{ControlOp, ControlRequest};
use chip::link::ipc::IpcLink;

/// Path of the workspace binary `name` (built once per test process, in the
/// same profile as the running tests).
pub fn bin(name: &str) -> PathBuf {
    static BUILT: OnceLock<()> = OnceLock::new();
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/e2e-… → target/<profile>/
    let dir = exe.parent().and_then(Path::parent).expect("target profile dir").to_path_buf();
    BUILT.get_or_init(|| {
        let release = dir.file_name().is_some_and(|n| n == "release");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.args(["build", "--quiet", "--bins", "--workspace"]);
        if cfg!(feature = "mpi") {
            cmd.args(["--features", "chip/mpi"]);
        }
        if release {
            cmd.arg("--release");
        }
        let status = cmd.status().expect("cargo runs");
        assert!(status.success(), "building the workspace binaries failed");
    });
    dir.join(name)
}

/// A fresh directory under the system temp dir, removed when dropped.
pub struct Scratch(PathBuf);

impl Scratch {
    /// Creates `chipemu-e2e-<tag>-<pid>`.
    pub fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("chipemu-e2e-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("scratch dir");
        Scratch(dir)
    }

    /// A path inside the directory.
    pub fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A `chipemu serve` child, shut down (or killed) when dropped.
pub struct Server(pub Child, pub String);

impl Server {
    /// Starts `chipemu serve` on a board of its own, named after `tag` and
    /// this process, and waits until it serves.
    pub fn start(tag: &str) -> Server {
        let board = format!("e2e-{}-{tag}", std::process::id());
        let child =
            Command::new(bin("chipemu")).args(["serve", "--board", &board]).stderr(Stdio::null()).spawn().unwrap();
        // Wait until the services exist.
        let start = Instant::now();
        while IpcLink::connect(&board).is_err() {
            assert!(start.elapsed() < Duration::from_secs(10), "the server did not come up");
            std::thread::sleep(Duration::from_millis(20));
        }
        Server(child, board)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        if let Ok(mut link) = IpcLink::connect(&self.1) {
            let _ = link.request(&ControlRequest::new(ControlOp::Shutdown, ""));
        }
        let deadline = Instant::now() + Duration::from_secs(2);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// What [`watched`] saw of a command.
pub struct Watched {
    /// Exit status and what it printed.
    pub output: std::process::Output,
    /// Wall-clock time to exit.
    pub time: Duration,
    /// Peak resident memory, KiB (VmHWM from /proc, polled while it ran).
    pub peak_kib: u64,
}

/// Runs `cmd` to completion, killing it (and failing) after `limit`,
/// watching its peak memory as it goes.
pub fn watched(cmd: &mut Command, limit: Duration) -> Watched {
    use std::io::Read;
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("the command starts");
    let drain = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            let _ = r.read_to_end(&mut buf);
            buf
        })
    };
    let out = drain(Box::new(child.stdout.take().expect("piped")));
    let err = drain(Box::new(child.stderr.take().expect("piped")));
    let status_file = format!("/proc/{}/status", child.id());
    let (start, mut peak_kib) = (Instant::now(), 0u64);
    let status = loop {
        if let Ok(text) = std::fs::read_to_string(&status_file) {
            let hwm = text
                .lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok());
            peak_kib = peak_kib.max(hwm.unwrap_or(0));
        }
        if let Some(s) = child.try_wait().expect("waiting works") {
            break s;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{cmd:?} ran longer than {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let time = start.elapsed();
    let output =
        std::process::Output { status, stdout: out.join().unwrap_or_default(), stderr: err.join().unwrap_or_default() };
    Watched { output, time, peak_kib }
}

/// `image`'s header over a new `payload`, with the payload's length and
/// CRC-32: a crafted image the decoder cannot tell from a real one by its
/// checksum.
pub fn reseal(image: &[u8], payload: &[u8]) -> Vec<u8> {
    let mut out = image[..12].to_vec();
    out.extend((payload.len() as u64).to_le_bytes());
    out.extend(crc32fast::hash(payload).to_le_bytes());
    out.extend(payload);
    out
}

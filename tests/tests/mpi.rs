//! Boards over MPI ranks: `mpirun -n R chipemu run|serve` against one
//! process. Built with `--features mpi` (CI installs OpenMPI); the same
//! split logic runs without MPI in chip/tests/distributed.rs.
#![cfg(feature = "mpi")]

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use e2e::{bin, watched, Scratch};

/// `mpirun -n ranks` (root may run it, and more ranks than cores).
fn mpirun(ranks: usize) -> Command {
    let mut c = Command::new("mpirun");
    c.args(["--allow-run-as-root", "--oversubscribe", "-n", &ranks.to_string()]);
    c
}

fn ok(out: &std::process::Output, what: &str) {
    assert!(out.status.success(), "{what}: {}\n{}", out.status, String::from_utf8_lossy(&out.stderr));
}

#[test]
fn a_four_chip_board_gives_the_same_files_on_1_2_and_4_ranks() {
    let dir = Scratch::new("mpi-board");
    let img = dir.path("board4.img");
    ok(
        &Command::new(bin("chipemu")).args(["example", "board", "--chips", "4", "-o"]).arg(&img).output().unwrap(),
        "example",
    );
    // Bias writes on every chip, and spikes injected into each chip's cores.
    let mut inputs = String::from("step,action,target,mant,exp\n");
    for chip in 0..4 {
        inputs += &format!("2,bias,drive{chip}_0,3000,3\n6,bias,drive{chip}_1,-1500,2\n");
        inputs += &format!("{},spike,{chip}:5:17\n{},spike,{chip}:127:1000\n", 3 + chip, 8 + chip);
    }
    std::fs::write(dir.path("inputs.csv"), inputs).unwrap();
    let mut files = Vec::new();
    for ranks in [1, 2, 4] {
        let (probes, state) = (dir.path(&format!("p{ranks}.csv")), dir.path(&format!("s{ranks}.csv")));
        let mut cmd = mpirun(ranks);
        cmd.arg(bin("chipemu")).arg("run").arg(&img).args(["--steps", "25", "--inputs"]).arg(dir.path("inputs.csv"));
        for p in ["root0_0", "root1_1", "root2_2", "root3_3", "drive3_0", "1:64:512", "3:127:1023"] {
            cmd.args(["--probe", p]);
        }
        cmd.arg("--out").arg(&probes).arg("--final-state").arg(&state);
        let out = watched(&mut cmd, Duration::from_secs(300)).output;
        ok(&out, &format!("{ranks} ranks"));
        files.push((std::fs::read(&probes).unwrap(), std::fs::read(&state).unwrap()));
    }
    let state = String::from_utf8_lossy(&files[0].1);
    assert_eq!(state.lines().count(), 1 + 4 * 128 * 1024, "every compartment of the 524,288");
    assert!(state.lines().skip(1).any(|l| !l.ends_with(",0")), "compartments spiked");
    assert!(files.iter().all(|f| *f == files[0]), "probe files and final states differ between rank counts");
}

/// A child killed if the test ends early.
struct Killed(std::process::Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The closed loop against an MPI-run server equals the embedded run.
#[test]
fn host_run_over_ipc_against_mpi_serve_equals_the_embedded_run() {
    let dir = Scratch::new("mpi-serve");
    let board = format!("mpi-{}", std::process::id());
    // The controller is one chip: rank 1 holds none and follows the exchange.
    let mut server = Killed(
        mpirun(2)
            .arg(bin("chipemu"))
            .args(["serve", "--board", &board])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let server = &mut server.0;
    let start = Instant::now();
    while chip::link::ipc::IpcLink::connect(&board).is_err() {
        assert!(start.elapsed() < Duration::from_secs(60), "the MPI server did not come up");
        std::thread::sleep(Duration::from_millis(50));
    }
    let run = |extra: &[&str], out: &str| {
        let mut c = Command::new(bin("host"));
        c.args(["run", "--arm", "jaco", "--duration", "1", "--out"]).arg(dir.path(out)).args(extra);
        ok(&watched(&mut c, Duration::from_secs(120)).output, out);
        std::fs::read_to_string(dir.path(out).join("trajectory.csv")).unwrap()
    };
    // Other tests' ranks share the two cores: allow a slow frame.
    let ipc = run(&["--chip", "ipc", "--board", &board, "--reply-timeout", "30"], "ipc");
    let embedded = run(&[], "embedded");
    let _ = chip::link::ipc::ControlClient::connect(&board).and_then(|mut c| {
        c.request(&chip::link::frame::ControlRequest::new(chip::link::frame::ControlOp::Shutdown, ""))
    });
    let deadline = Instant::now() + Duration::from_secs(20);
    while server.try_wait().unwrap().is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    let status = server.try_wait().unwrap();
    if status.is_none() {
        let _ = server.kill();
    }
    assert_eq!(ipc, embedded, "the trajectory through the 2-rank server differs");
    assert!(status.is_some_and(|s| s.success()), "the MPI server shuts down cleanly: {status:?}");
}

/// The host link into the four-chip board (the I/O SNIP writing biases on
/// every chip and reading probes on every chip) answers the same frames
/// with the same counts on 1, 2 and 4 ranks.
#[test]
fn frames_into_a_four_chip_board_get_the_same_replies_on_1_2_and_4_ranks() {
    use chip::link::frame::{BiasEntry, BiasFrame};
    use chip::link::Link;
    let dir = Scratch::new("mpi-frames");
    // 4 chips of 32 cores (the full-size board is above). Up to ten ranks
    // of this file's tests share two cores, so a frame may wait far longer
    // than the link's default second for its ranks to be scheduled.
    let img = dir.path("board4.img");
    let example = Command::new(bin("chipemu"))
        .args(["example", "board", "--chips", "4", "--cores", "32", "-o"])
        .arg(&img)
        .output();
    ok(&example.unwrap(), "example");
    let image = chip::Image::load(&img).unwrap();
    let mut replies = Vec::new();
    for ranks in [1, 2, 4] {
        let board = format!("mpi-frames-{}-{ranks}", std::process::id());
        let mut server = Killed(
            mpirun(ranks)
                .arg(bin("chipemu"))
                .args(["serve", "--board", &board, "--image"])
                .arg(&img)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap(),
        );
        let start = Instant::now();
        let mut link = loop {
            match chip::link::ipc::IpcLink::connect(&board) {
                Ok(l) => break l,
                Err(_) if start.elapsed() < Duration::from_secs(60) => std::thread::sleep(Duration::from_millis(50)),
                Err(e) => panic!("the {ranks}-rank server did not come up: {e}"),
            }
        };
        link.set_reply_timeout(Duration::from_secs(30));
        let mut got = Vec::new();
        for seq in 0..12u32 {
            let entries: Vec<BiasEntry> = image
                .bias_ports
                .iter()
                .enumerate()
                .map(|(k, p)| BiasEntry { cx: p.cx.to_word(), mant: 300 * (k as i32 % 5) + 40 * seq as i32, exp: 3 })
                .collect();
            let reply = link.exchange(&BiasFrame::new(seq, 3, &entries)).unwrap();
            got.push((reply.time_step, reply.counts().to_vec(), reply.latency_ps, reply.energy_fj));
        }
        let _ = link.request(&chip::link::frame::ControlRequest::new(chip::link::frame::ControlOp::Shutdown, ""));
        drop(link);
        let deadline = Instant::now() + Duration::from_secs(20);
        while server.0.try_wait().unwrap().is_none() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(50));
        }
        assert!(server.0.try_wait().unwrap().is_some_and(|s| s.success()), "the {ranks}-rank server shuts down");
        replies.push(got);
    }
    assert!(replies[0].iter().map(|r| r.1.iter().sum::<u32>()).sum::<u32>() > 0, "the probes fire");
    assert_eq!(replies[1], replies[0], "2 ranks");
    assert_eq!(replies[2], replies[0], "4 ranks");
}

/// A rank that is killed takes the run down with a message, not a hang.
#[test]
fn a_killed_rank_ends_the_run_within_seconds() {
    let dir = Scratch::new("mpi-kill");
    let img = dir.path("board.img");
    ok(
        &Command::new(bin("chipemu"))
            .args(["example", "board", "--chips", "2", "--cores", "8", "-o"])
            .arg(&img)
            .output()
            .unwrap(),
        "example",
    );
    let mut run = mpirun(2)
        .arg(bin("chipemu"))
        .arg("run")
        .arg(&img)
        .args(["--steps", "100000000", "--probe", "root0_0", "--out"])
        .arg(dir.path("p.csv"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Let it run, then kill the non-leading rank: the chipemu process that
    // writes no probe file is the one whose command line is the same but is
    // not the first to start; kill the newest chipemu child of mpirun.
    std::thread::sleep(Duration::from_secs(2));
    let pids = String::from_utf8(
        Command::new("pgrep").args(["-f", "-n", &format!("chipemu run {}", img.display())]).output().unwrap().stdout,
    )
    .unwrap();
    let pid = pids.trim().to_string();
    assert!(!pid.is_empty(), "a rank is running");
    Command::new("kill").args(["-9", &pid]).status().unwrap();
    let killed = Instant::now();
    let status = loop {
        if let Some(s) = run.try_wait().unwrap() {
            break s;
        }
        if killed.elapsed() > Duration::from_secs(20) {
            let _ = run.kill();
            panic!("the run still hangs 20 s after a rank was killed");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(run.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(!status.success(), "a run that lost a rank fails");
    assert!(err.contains("signal 9") || err.contains("Killed") || err.contains("exited on signal"), "{err}");
    println!("ended {:.1} s after the kill: {}", killed.elapsed().as_secs_f64(), err.lines().next().unwrap_or(""));
}

//! A board split over ranks gives the same results as one process: ranks
//! as threads ([`LocalComm`]), the same code path the MPI ranks take.

use chip::distributed::{follow, Leader, LocalComm};
use chip::link::frame::{BiasEntry, BiasFrame};
use chip::link::{serve_frame, FrameBuffers};
use chip::networks::board;
use chip::types::{BiasExp, BiasMant};
use chip::{AddrError, AxonAddr, Chip, CoreAddr, CxAddr, Image, SnipRegistry};

/// Per step: (u, v, spiked) of `probes`, the spike counts the I/O SNIP
/// reported, and at the end every compartment's (u, v, spike counter).
#[derive(Debug, PartialEq)]
struct Record {
    steps: Vec<Vec<(i32, i32, bool)>>,
    reports: Vec<Vec<u32>>,
    timing: Vec<u64>,
    last: Vec<(i32, i32, u32)>,
    overflow: chip::core::OverflowLog,
}

/// What the host does: frames through the I/O SNIP (bias writes on every
/// chip), direct bias writes, injected spikes, probes and timing.
fn drive(chip: &mut Chip, probes: &[CxAddr], steps: u32) -> Record {
    chip.touch(probes).unwrap();
    chip.set_timing(Some(&chip::timing::DAVIES_2018));
    let ports: Vec<CxAddr> = chip.bias_ports().iter().map(|s| s.cx).collect();
    let mut rec = Record {
        steps: Vec::new(),
        reports: Vec::new(),
        timing: Vec::new(),
        last: Vec::new(),
        overflow: Default::default(),
    };
    let (mut errors, mut buffers) = (0, FrameBuffers::default());
    for t in 0..steps {
        if t % 5 == 0 {
            let entries: Vec<BiasEntry> = ports
                .iter()
                .enumerate()
                .map(|(k, cx)| BiasEntry { cx: cx.to_word(), mant: 500 + 100 * k as i32 + t as i32, exp: 3 })
                .collect();
            let reply = serve_frame(chip, &BiasFrame::new(t, 5, &entries), &mut errors, &mut buffers).unwrap();
            rec.reports.push(reply.counts().to_vec());
        }
        if t % 7 == 3 {
            let last = *ports.last().unwrap();
            chip.set_bias(last, BiasMant::new(-200).unwrap(), BiasExp::new(2).unwrap()).unwrap();
            let far = CoreAddr::new(chip.image().chips - 1, 0);
            chip.inject(AxonAddr { core: far, axon: t as u16 % 50 }).unwrap();
        }
        if t == 2 {
            // Drives one compartment of the last chip (another rank's, when
            // split) below vmin, so its core logs clips.
            let deep = CxAddr::new(chip.image().chips - 1, 1, 1023);
            chip.set_bias(deep, BiasMant::new(-4095).unwrap(), BiasExp::new(7).unwrap()).unwrap();
        }
        if t % 5 != 0 {
            chip.step().unwrap();
        }
        rec.steps
            .push(probes.iter().map(|&c| (chip.u(c).unwrap(), chip.v(c).unwrap(), chip.spiked(c).unwrap())).collect());
        rec.timing.push(chip.step_timing().unwrap().latency_ps);
    }
    chip.sync_all();
    let all: Vec<CxAddr> = chip.compartments().collect();
    rec.last = all.iter().map(|&c| (chip.u(c).unwrap(), chip.v(c).unwrap(), chip.spike_count(c).unwrap())).collect();
    rec.overflow = chip.overflow();
    rec
}

fn split_run(image: &Image, ranks: usize, probes: &[CxAddr], steps: u32) -> Record {
    let mut comms = LocalComm::group(ranks).into_iter();
    let mut leader = Leader::new(Box::new(comms.next().unwrap()));
    let followers: Vec<_> =
        comms.map(|c| std::thread::spawn(move || follow(Box::new(c), &SnipRegistry::builtin()).unwrap())).collect();
    let mut chip = leader.load(image, &SnipRegistry::builtin()).unwrap();
    assert_eq!(chip.ranks(), ranks);
    let rec = drive(&mut chip, probes, steps);
    // A reset goes to every rank, and the board runs the same again.
    chip.reset();
    let again = drive(&mut chip, probes, steps);
    assert_eq!(rec, again, "after a reset on {ranks} ranks");
    leader.unload(chip);
    drop(leader);
    for f in followers {
        f.join().unwrap();
    }
    rec
}

#[test]
fn ranks_do_not_change_results() {
    let image = board(4, 2, 7);
    let probes: Vec<CxAddr> = (0..4u16)
        .flat_map(|chip| [CxAddr::new(chip, 0, 1), CxAddr::new(chip, 1, 500), CxAddr::new(chip, 1, 1023)])
        .collect();
    let mut one = Chip::new(&image, &SnipRegistry::builtin()).unwrap();
    one.set_threads(1);
    let want = drive(&mut one, &probes, 40);
    assert!(want.reports.iter().flatten().sum::<u32>() > 0, "the probed roots fire");
    assert!(want.last.iter().any(|s| s.2 > 0));
    assert!(want.overflow.v_clips_low > 0, "the last chip's voltage clips: {:?}", want.overflow);
    for ranks in [2, 3, 4, 5] {
        assert_eq!(split_run(&image, ranks, &probes, 40), want, "{ranks} ranks");
    }
}

#[test]
fn rank_zero_reads_only_what_it_receives() {
    let image = board(2, 1, 3);
    let mut comms = LocalComm::group(2).into_iter();
    let mut leader = Leader::new(Box::new(comms.next().unwrap()));
    let c = comms.next().unwrap();
    let follower = std::thread::spawn(move || follow(Box::new(c), &SnipRegistry::builtin()).unwrap());
    let mut chip = leader.load(&image, &SnipRegistry::builtin()).unwrap();
    chip.step().unwrap();
    let far = CxAddr::new(1, 0, 700);
    assert_eq!(chip.v(far), Err(AddrError::Remote(far, 1)));
    assert!(chip.v(CxAddr::new(0, 0, 700)).is_ok(), "rank 0's own compartments");
    chip.touch(&[far]).unwrap();
    chip.step().unwrap();
    assert!(chip.v(far).is_ok());
    leader.unload(chip);
    drop(leader);
    follower.join().unwrap();
}

#[test]
fn boards_are_split_by_whole_chips() {
    let image = board(4, 1, 1);
    assert_eq!(chip::distributed::assign(&image, 1).unwrap(), vec![0, 4]);
    assert_eq!(chip::distributed::assign(&image, 2).unwrap(), vec![0, 2, 4]);
    assert_eq!(chip::distributed::assign(&image, 3).unwrap(), vec![0, 2, 3, 4]);
    assert_eq!(chip::distributed::assign(&image, 4).unwrap(), vec![0, 1, 2, 3, 4]);
    assert_eq!(chip::distributed::assign(&image, 5).unwrap(), vec![0, 1, 2, 3, 4, 4], "the fifth rank idles");
    assert!(chip::distributed::assign(&image, 0).is_err());
}

"""The Chip class: stepping, probes as arrays, host-side access, timing."""

import numpy as np
import pytest

import chipemu


def one_cx(bias_mant=100, vth=4) -> chipemu.Image:
    net = chipemu.Network("one")
    net.population("n", decay_u=0, decay_v=0, vth_mant=vth, bias_mant=bias_mant, bias_exp=0, refract_delay=1)
    return net.compile()


def test_a_bias_driven_compartment_spikes_as_in_the_rust_doc_example():
    chip = chipemu.Chip(one_cx())
    p = chip.run(3, probe=["n"])
    # v grows by 100 a step and spikes once it exceeds 4 · 64 = 256.
    assert p["v"][:, 0].tolist() == [100, 200, 0]
    assert p["spikes"][:, 0].tolist() == [0, 0, 1]
    assert p["v"].dtype == np.int32 and chip.time == 3
    assert chip.spiked("n") and chip.v("n") == 0 and chip.spike_count((0, 0, 0)) == 1


def test_set_bias_reset_and_bad_arguments():
    chip = chipemu.Chip(one_cx())
    chip.set_bias("n", 10)
    chip.run(2)
    assert chip.v("n") == 20
    chip.reset()
    assert chip.time == 0 and chip.v("n") == 0
    with pytest.raises(ValueError, match="±4095"):
        chip.set_bias("n", 5000)
    with pytest.raises(KeyError, match="nobody"):
        chip.v("nobody")
    with pytest.raises(chipemu.ChipError):
        chip.v((0, 0, 7))
    with pytest.raises(ValueError, match="threads"):
        chipemu.Chip(one_cx(), threads=0)
    with pytest.raises(ValueError, match="field"):
        chip.run(1, probe="n", fields=["w"])


def test_inject_reaches_the_target_next_step():
    net = chipemu.Network("inj")
    net.source("s")
    net.population("t", decay_u=4095, decay_v=4095, vth_mant=1000)
    net.connect("s", "t", weight_mant=10)
    chip = chipemu.Chip(net.compile())
    chip.run(2)
    chip.inject((0, 0, 0))
    p = chip.run(2, probe="t", fields=["u"])
    assert p["u"][:, 0].tolist() == [640, 0]


def test_threads_do_not_change_probes():
    img = chipemu.benchmark_network("random:3000")
    runs = []
    for threads in (1, 2):
        chip = chipemu.Chip(img, threads=threads)
        chip.set_threads(threads)
        runs.append(chip.run(30, probe="all"))
    for f in ("u", "v", "spikes"):
        np.testing.assert_array_equal(runs[0][f], runs[1][f])
    assert runs[0]["spikes"].sum() > 0


def test_timing_model_per_step_and_totals():
    chip = chipemu.Chip(chipemu.shipped("jaco"), timing="davies2018")
    chip.run(10)
    step = chip.step_timing()
    totals = chip.timing_totals()
    assert step["latency_ps"] > 0 and totals["steps"] == 10
    assert totals["latency_ps"] >= 10 * step["barrier_ps"]
    assert {"spiking_ps", "management_ps", "barrier_ps", "total_fj"} <= step.keys()
    assert len(chip.core_timings()) == 1
    assert chipemu.Chip(one_cx()).step_timing() is None
    with pytest.raises(ValueError, match="cost table"):
        chipemu.Chip(one_cx(), timing="nope")


def test_channels_carry_messages_through_the_io_snip():
    chip = chipemu.Chip(chipemu.shipped("one_joint"))
    ports = chip.image.bias_ports
    cx = chip.image.lookup(ports[0])
    word = cx[0] << 17 | cx[1] << 10 | cx[2]
    chip.write_channel("io.bias", [1, 5, 1, word, 4000, 0])
    chip.run(5)
    report = chip.read_channel("io.spikes")
    assert report is not None and report.dtype == np.uint32 and report[0] == 1
    assert chip.read_channel("io.spikes") is None
    with pytest.raises(chipemu.ChipError):
        chip.write_channel("nope", [1])


def test_probe_arrays_are_bounded():
    chip = chipemu.Chip(chipemu.benchmark_network("chip128"))
    with pytest.raises(ValueError, match="at most"):
        chip.run(10_000_000, probe="all")

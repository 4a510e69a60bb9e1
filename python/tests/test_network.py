"""The Python builder makes the same images as TOML netlists, and the
compiler's errors reach Python with their location."""

import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse

import chipemu
from conftest import binary


def facilitation_in_python() -> chipemu.Network:
    """compiler/tests/golden/facilitation.toml, built in Python."""
    net = chipemu.Network("facilitation")
    net.source("in", times=range(1, 400, 4))
    net.population("leaf", parent="root", spiking=False, decay_u=1024, decay_v=128, vth_mant=1000)
    net.population("root", join="add", decay_u=4095, decay_v=256, vth_mant=2000, refract_delay=2)
    net.connect("in", "leaf", weight_mant=64)
    net.output("root", "root")
    return net


def netlist_compile(path, out):
    subprocess.run([str(binary("netlist")), "compile", str(path), "-o", str(out)], check=True, capture_output=True)
    return out.read_bytes()


def test_builder_matches_the_toml_netlist(golden, tmp_path):
    from_python = facilitation_in_python().compile()
    from_toml = netlist_compile(golden / "facilitation.toml", tmp_path / "f.img")
    assert from_python.to_bytes() == from_toml
    assert from_python == chipemu.compile(golden / "facilitation.toml")


def test_facilitation_trace_equals_chipemu_run(golden, tmp_path):
    img = tmp_path / "f.img"
    netlist_compile(golden / "facilitation.toml", img)
    out = subprocess.run([str(binary("chipemu")), "run", str(img), "--steps", "120", "--probe", "all"],
                         check=True, capture_output=True, text=True).stdout.splitlines()
    rows = [line.split(",") for line in out[1:]]
    chip = chipemu.Chip(facilitation_in_python().compile())
    p = chip.run(120, probe="all")
    names = chip.image.symbols
    order = sorted(names, key=lambda n: names[n])  # probe "all" runs in address order
    for r in rows:
        step, probe, u, v, spike = int(r[0]), r[1], int(r[5]), int(r[6]), int(r[7])
        k = order.index(probe)
        assert (p["u"][step - 1, k], p["v"][step - 1, k], p["spikes"][step - 1, k]) == (u, v, spike), r
    assert p["spikes"].sum() > 0, "the root fires"


def explicit_network(weights, **keys) -> chipemu.Network:
    net = chipemu.Network("explicit")
    net.population("a", size=50, tau_v_ms=20.0, threshold=1.0, bias=0.08)
    net.population("b", size=40, tau_u_ms=5.0, tau_v_ms=20.0, threshold=1.0)
    net.connect("a", "b", weights, **keys)
    return net


@pytest.mark.parametrize("form", ["dense", "csr", "coo_arrays"])
def test_explicit_weights_match_the_same_files_on_disk(form, tmp_path):
    rng = np.random.default_rng(7)
    w = rng.normal(0, 0.3, (40, 50)) * (rng.random((40, 50)) < 0.2)
    if form == "dense":
        net = explicit_network(w, delay=2)
    elif form == "csr":
        net = explicit_network(scipy.sparse.csr_matrix(w), delay=2)
    else:
        post, pre = np.nonzero(w)
        net = chipemu.Network("explicit")
        net.population("a", size=50, tau_v_ms=20.0, threshold=1.0, bias=0.08)
        net.population("b", size=40, tau_u_ms=5.0, tau_v_ms=20.0, threshold=1.0)
        net.connect("a", "b", pre=pre, post=post, weight=w[post, pre], delays=(pre % 4))
    path = net.save(tmp_path)
    assert net.compile().to_bytes() == netlist_compile(path, tmp_path / "x.img")
    chip = chipemu.Chip(net.compile())
    assert chip.run(50, probe="b", fields=["spikes"])["spikes"].sum() > 0


def test_netlist_errors_carry_their_location():
    net = chipemu.Network("bad")
    net.population("a", threshold=1.0)
    net.connect("a", "nobody", weight=0.5)
    connect_line = sys._getframe().f_lineno - 1
    with pytest.raises(chipemu.NetlistError) as e:
        net.compile()
    err = e.value
    assert err.element == "connection 1 (a → nobody)"
    assert "is not a population" in err.rule
    assert (err.line, err.column) > (0, 0)
    # The error also names the builder call that wrote the table.
    assert err.origin == f"{__file__}:{connect_line}"
    assert str(err).endswith(f"(the connection added at {__file__}:{connect_line})")
    with pytest.raises(chipemu.NetlistError) as e:
        chipemu.compile("/no/such/net.toml")
    assert e.value.file == "/no/such/net.toml"


def test_weight_matrices_are_checked():
    with pytest.raises(ValueError, match="2-d"):
        explicit_network(np.zeros(5))
    net = explicit_network(np.full((39, 50), 0.1))
    with pytest.raises(chipemu.NetlistError, match="connection 1"):
        net.compile()
    net = explicit_network(np.full((40, 50), np.nan))
    with pytest.raises(chipemu.NetlistError, match="finite"):
        net.compile()


def test_report_and_image_files(tmp_path):
    img = chipemu.shipped("jaco")
    r = img.report()
    assert (r["compartments"], r["connections"], r["cores"]) == (84, 102, 1)
    assert len(img.bias_ports) == 24 and len(img.spike_probes) == len(r["spike_probes"]) > 0
    img.save(str(tmp_path / "j.img"))
    assert chipemu.Image.load(str(tmp_path / "j.img")) == img
    assert chipemu.Image.from_bytes(bytes(img)) == img
    with pytest.raises(chipemu.ChipError):
        chipemu.Image.from_bytes(b"not an image")
    assert "scale" in r and isinstance(r["deviations"], list)

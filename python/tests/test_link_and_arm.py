"""The link from Python against a real `chipemu serve`, and the closed loop."""

import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import chipemu
from conftest import binary


def frames(n, ports, seed=3):
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 4096, len(ports)) for _ in range(n)]


def test_ipc_link_gives_the_embedded_links_counts(server, tmp_path):
    img = chipemu.shipped("jaco")
    path = tmp_path / "jaco.img"
    img.save(str(path))
    ipc = chipemu.IpcLink(server, str(path))
    emb = chipemu.EmbeddedLink(img)
    assert ipc.bias_ports == emb.bias_ports == img.bias_ports
    total = 0
    for f in frames(40, img.bias_ports):
        a, b = ipc.exchange(f, exp=3, steps=3), emb.exchange(f, exp=3, steps=3)
        np.testing.assert_array_equal(a, b)
        total += int(a.sum())
    assert total > 0, "the motor neurons fire"
    assert ipc.time_step == emb.time_step == 120
    counts = ipc.exchange({img.bias_ports[0]: 50})
    assert counts.shape == (len(img.spike_probes),) and counts.dtype == np.uint32
    with pytest.raises(KeyError, match="not a bias port"):
        ipc.exchange({"nope": 1})
    with pytest.raises(ValueError, match="bias ports"):
        ipc.exchange([1, 2, 3])
    with pytest.raises(chipemu.LinkError, match="refused"):
        ipc.exchange(np.zeros(24, dtype=np.int64), steps=0)
    ipc.reset()
    assert int(ipc.exchange(np.zeros(24, dtype=np.int64)).sum()) == 0


def test_a_missing_server_is_a_clear_error(tmp_path):
    path = tmp_path / "j.img"
    chipemu.shipped("jaco").save(str(path))
    with pytest.raises(chipemu.LinkError, match="no-such-board"):
        chipemu.IpcLink("no-such-board-for-pytest", str(path))
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="reply_timeout must be"):
            chipemu.IpcLink("no-such-board-for-pytest", str(path), reply_timeout=bad)


def test_run_matches_host_run(tmp_path):
    rec = chipemu.run(arm="jaco", controller="snn-chip", seconds=1.0)
    subprocess.run([str(binary("host")), "run", "--arm", "jaco", "--duration", "1", "--out", str(tmp_path)],
                   check=True, capture_output=True)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert rec["metrics"] == metrics
    assert rec["q"].shape == (len(rec["t"]), 6) and rec["ee"].shape[1] == 3
    assert rec["spikes"].shape[1] == 3 and rec["probes"] == chipemu.shipped("jaco").spike_probes
    assert rec["q"][-1, 0] > rec["q"][0, 0] + 0.3, "joint 1 moves toward its 0.5 rad step"


def test_run_checks_its_arguments():
    with pytest.raises(ValueError, match="controller"):
        chipemu.run(controller="nope")
    with pytest.raises(ValueError, match="2 joints"):
        chipemu.run(arm="reacher", targets=[0.1])
    with pytest.raises(ValueError, match="seconds"):
        chipemu.run(seconds=float("nan"))
    with pytest.raises(ValueError, match="snn-cpu"):
        chipemu.run(controller="pid", ablate=["psi"])
    with pytest.raises(ValueError, match="is not a reference"):
        chipemu.run(reference="ramp")
    r = chipemu.run(arm="reacher", controller="snn-cpu", targets=[0.3, 0.1], seconds=0.5)
    assert r["q"].shape[1] == 2
    planned = chipemu.run(arm="reacher", controller="pid-joint", targets=[0.6, 0.0], seconds=2.0,
                          reference="min-jerk:1,0.5")
    # The baseline is commanded the plan: half way at half its 1.3 s.
    k = int(np.argmin(np.abs(planned["t"] - 0.66)))
    assert abs(planned["command"][k, 0] - 0.3) < 1e-9


def test_go_gain_is_the_hosts():
    rise_ms = chipemu.controllers()["reacher"]["snn"]["go_ms"]
    assert chipemu.go_gain(0.0, rise_ms) == 0.0
    t = rise_ms / 1000 / math.sqrt(3)  # 2u^2 / (1 + u^2) = 1/2
    assert abs(chipemu.go_gain(t, rise_ms) - 0.5) < 1e-12
    assert chipemu.go_gain(rise_ms / 1000, rise_ms) == 1.0
    assert chipemu.go_gain(0.3, 0.0) == 1.0, "no GO signal"
    with pytest.raises(ValueError, match="rise_ms"):
        chipemu.go_gain(0.3, -1.0)
    with pytest.raises(ValueError, match="since_s"):
        chipemu.go_gain(float("nan"), 100.0)


def test_a_controllers_file_is_reread_when_it_changes(tmp_path):
    shipped = Path(__file__).resolve().parents[2] / "host" / "controllers.toml"
    f = tmp_path / "controllers.toml"
    f.write_text(shipped.read_text())
    scale = chipemu.shipped("reacher").report()["scale"]
    before = chipemu.joint_biases(0.05, 0.0, scale, path=f)
    assert chipemu.joint_biases(0.05, 0.0, scale, path=f) == before
    text = f.read_text().replace("error_gain = 2.073319", "error_gain = 1.036660")
    assert text != f.read_text()
    f.write_text(text)
    os.utime(f, ns=(0, 10**9))  # a new modification time even on a coarse clock
    after = chipemu.joint_biases(0.05, 0.0, scale, path=f)
    assert after[0][0] * 2 ** after[0][1] < before[0][0] * 2 ** before[0][1], "the halved gain is read"
    f.write_text("[jaco")
    with pytest.raises(ValueError, match="controllers.toml"):
        chipemu.joint_biases(0.05, 0.0, scale, path=f)


def test_go_rise_ms_is_each_networks():
    snn = chipemu.controllers()["reacher"]["snn"]
    assert chipemu.go_rise_ms("snn-chip") == snn["chip_go_ms"] != snn["go_ms"]
    assert chipemu.go_rise_ms("snn-cpu") == snn["go_ms"]
    assert chipemu.go_rise_ms("snn-cpu", arm="jaco") == chipemu.controllers()["jaco"]["snn"]["go_ms"]
    with pytest.raises(ValueError, match="controller"):
        chipemu.go_rise_ms("snn-gpu")
    with pytest.raises(ValueError, match="arm"):
        chipemu.go_rise_ms(arm="pendulum")


def test_joint_biases_encode_as_the_host_does():
    enc = chipemu.controllers()["reacher"]["snn"]["encoding"]
    scale = chipemu.shipped("reacher").report()["scale"]
    assert chipemu.joint_biases(0.0, 0.0, scale) == [(0, 0)] * 4
    within = 0.9 * enc["error_deadband_rad"]
    assert chipemu.joint_biases(within, 0.0, scale) == [(0, 0)] * 4, "no ePPC inside the deadband"
    e, v = 0.05, -0.2
    (pos_m, pos_x), neg, (dpos_m, dpos_x), (dneg_m, dneg_x) = chipemu.joint_biases(e, v, scale)
    assert neg == (0, 0) and (dpos_m, dpos_x) == (0, 0), "each pair's other side is silent"
    want = min(enc["error_gain"] * (e - enc["error_deadband_rad"]), enc["max_bias"]) * scale
    assert abs(pos_m * 2**pos_x - want) <= 2**pos_x
    want = min(enc["velocity_gain"] * -v, enc["max_bias"]) * scale
    assert abs(dneg_m * 2**dneg_x - want) <= 2**dneg_x
    assert chipemu.joint_biases(-e, -v, scale)[1] == (pos_m, pos_x), "and the mirror image"
    with pytest.raises(ValueError, match="error_rad"):
        chipemu.joint_biases(float("inf"), 0.0, scale)
    with pytest.raises(ValueError, match="scale"):
        chipemu.joint_biases(0.1, 0.0, 0.0)
    with pytest.raises(ValueError, match="arm"):
        chipemu.joint_biases(0.1, 0.0, scale, arm="pendulum")


def test_reacher_twitch_moves_one_angle_step():
    shipped = chipemu.controllers()["reacher"]["snn"]
    t = chipemu.reacher_twitch()
    assert t["angle_step_rad"] == shipped["chip_angle_step_rad"] and t["dt_s"] == 0.01
    steps = round(t["twitch_ms"] / 10)
    assert t["torque_nm"].shape == (steps, 2)
    rem = t["remaining"]
    assert rem.shape[1] == 2 and np.all((rem >= -1e-3) & (rem <= 1.0))
    assert np.all(np.diff(rem, axis=0) <= 1e-9), "the joint only moves on, towards the step"
    assert np.abs(rem[-1]).max() < 0.01, "and ends it"
    impulse = chipemu.reacher_twitch(angle_step_rad=0.002, twitch_ms=0)
    assert impulse["torque_nm"].shape == (1, 2)
    np.testing.assert_allclose(impulse["torque_nm"][0], 0.2, atol=0.01)  # Δθ · damping / dt
    with pytest.raises(ValueError, match="400 ms twitch"):
        chipemu.reacher_twitch(twitch_ms=400)
    with pytest.raises(ValueError, match="angle_step_rad"):
        chipemu.reacher_twitch(angle_step_rad=float("nan"))

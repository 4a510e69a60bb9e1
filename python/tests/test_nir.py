"""NIR import: graphs built with the reference `nir` package, run on the
chip and compared spike for spike with a float64 simulation of the same
discretised NIR equations.

Agreement measure: the fraction of (step, neuron) bins where the chip and
the float simulation agree on spiking, and the relative difference of total
spike counts. The only difference between the two is the chip's integer
arithmetic: weights rounded to 8-bit mantissas (≤ 1/256 relative, more for
the smallest weights, dropped below the resolution), decays to 1/4096, and
v truncated each step. Over a few hundred steps that moves a few spikes by a
step, so we expect ≥ 97 % of bins to agree and totals within 5 %.
"""

import numpy as np
import pytest

nir = pytest.importorskip("nir")

import chipemu  # noqa: E402
import chipemu.nir as cn  # noqa: E402


def two_layer(seed=0, n_in=20, n_h=30, n_o=10):
    rng = np.random.default_rng(seed)
    g = nir.NIRGraph(
        nodes={
            "input": nir.Input(input_type=np.array([n_in])),
            "fc1": nir.Affine(weight=rng.normal(0, 0.6, (n_h, n_in)), bias=np.zeros(n_h)),
            "lif1": nir.CubaLIF(tau_syn=np.full(n_h, 5e-3), tau_mem=np.full(n_h, 20e-3), r=np.full(n_h, 20.0),
                                v_leak=np.zeros(n_h), v_threshold=np.ones(n_h), w_in=np.ones(n_h)),
            "fc2": nir.Linear(weight=rng.normal(0, 0.5, (n_o, n_h))),
            "lif2": nir.LIF(tau=np.full(n_o, 10e-3), r=np.full(n_o, 10.0), v_leak=np.zeros(n_o),
                            v_threshold=np.ones(n_o)),
            "output": nir.Output(output_type=np.array([n_o])),
        },
        edges=[("input", "fc1"), ("fc1", "lif1"), ("lif1", "fc2"), ("fc2", "lif2"), ("lif2", "output")],
    )
    x = (rng.random((300, n_in)) < 0.1).astype(int)
    return g, x


def agreement(conv, nodes, steps):
    sim = cn.simulate(conv, steps)
    chip = chipemu.Chip(conv.network.compile())
    got = chip.run(steps, probe=[p for n in nodes for p, _ in conv.populations[n]], fields=["spikes"])["spikes"]
    want = np.concatenate([sim[n] for n in nodes], axis=1)
    return (got == want).mean(), abs(got.sum() - want.sum()) / max(want.sum(), 1), int(want.sum())


@pytest.mark.parametrize("method", ["euler", "exp"])
def test_cuba_and_lif_layers_agree_with_the_float_equations(method):
    g, x = two_layer()
    conv = cn.convert(g, dt=1e-3, method=method, input_spikes={"input": x})
    same, count_err, total = agreement(conv, ["lif1", "lif2"], 305)
    assert total > 500, "the network is active"
    assert same >= 0.97 and count_err <= 0.05, (same, count_err)


def test_if_threshold_scale_flatten_and_biases():
    rng = np.random.default_rng(1)
    n = 16
    g = nir.NIRGraph(
        nodes={
            "input": nir.Input(input_type=np.array([n])),
            "flat": nir.Flatten(input_type={"input": np.array([n])}, start_dim=0),
            "fc": nir.Affine(weight=rng.uniform(0, 0.4, (n, n)), bias=np.full(n, 0.02)),
            "scale": nir.Scale(scale=np.linspace(0.5, 1.5, n)),
            "if1": nir.IF(r=np.full(n, 1000.0), v_threshold=np.full(n, 1.0)),
            "fc2": nir.Linear(weight=np.eye(n) * 1.5),
            "thr": nir.Threshold(threshold=np.full(n, 1.0)),
            "output": nir.Output(output_type=np.array([n])),
        },
        edges=[("input", "flat"), ("flat", "fc"), ("fc", "scale"), ("scale", "if1"), ("if1", "fc2"),
               ("fc2", "thr"), ("thr", "output")],
    )
    x = (rng.random((200, n)) < 0.2).astype(int)
    conv = cn.convert(g, dt=1e-3, input_spikes={"input": x})
    same, count_err, total = agreement(conv, ["if1", "thr"], 205)
    assert total > 100 and same >= 0.97 and count_err <= 0.05, (same, count_err, total)


def test_conv2d_is_flattened_to_sparse_weights():
    rng = np.random.default_rng(2)
    w = rng.normal(0, 0.8, (2, 1, 3, 3))
    g = nir.NIRGraph(
        nodes={
            "input": nir.Input(input_type=np.array([1, 6, 6])),
            "conv": nir.Conv2d(input_shape=(6, 6), weight=w, stride=1, padding=1, dilation=1, groups=1,
                               bias=np.zeros(2)),
            "lif": nir.LIF(tau=np.full((2, 6, 6), 10e-3), r=np.full((2, 6, 6), 10.0), v_leak=np.zeros((2, 6, 6)),
                           v_threshold=np.ones((2, 6, 6))),
            "output": nir.Output(output_type=np.array([2, 6, 6])),
        },
        edges=[("input", "conv"), ("conv", "lif"), ("lif", "output")],
    )
    # The flattened matrix equals a direct convolution of each unit input.
    m, _ = cn._conv_matrix(g.nodes["conv"], "conv")
    img = np.zeros((1, 6, 6))
    img[0, 2, 3] = 1.0
    direct = np.zeros((2, 6, 6))
    pad = np.pad(img, ((0, 0), (1, 1), (1, 1)))
    for co in range(2):
        for y in range(6):
            for xx in range(6):
                direct[co, y, xx] = (pad[0, y:y + 3, xx:xx + 3] * w[co, 0]).sum()
    np.testing.assert_allclose(m @ img.reshape(-1), direct.reshape(-1))
    x = (rng.random((150, 36)) < 0.15).astype(int)
    conv = cn.convert(g, dt=1e-3, input_spikes={"input": x})
    same, count_err, total = agreement(conv, ["lif"], 155)
    assert total > 50 and same >= 0.97 and count_err <= 0.05, (same, count_err, total)


@pytest.mark.parametrize("kind", ["SumPool2d", "AvgPool2d"])
def test_pooling_is_flattened_to_synapses(kind):
    rng = np.random.default_rng(3)
    pool = getattr(nir, kind)(kernel_size=np.array([2, 2]), stride=np.array([2, 2]), padding=np.array([0, 0]))
    gain = 20.0 if kind == "SumPool2d" else 80.0
    g = nir.NIRGraph(
        nodes={
            "input": nir.Input(input_type=np.array([2, 6, 6])),
            "pool": pool,
            "lif": nir.LIF(tau=np.full((2, 3, 3), 10e-3), r=np.full((2, 3, 3), gain), v_leak=np.zeros((2, 3, 3)),
                           v_threshold=np.ones((2, 3, 3))),
            "output": nir.Output(output_type=np.array([2, 3, 3])),
        },
        edges=[("input", "pool"), ("pool", "lif"), ("lif", "output")],
    )
    g.infer_types()
    m, _ = cn._pool_matrix(g.nodes["pool"], "pool")
    img = rng.random((2, 6, 6))
    direct = img.reshape(2, 3, 2, 3, 2).sum(axis=(2, 4))
    if kind == "AvgPool2d":
        direct /= 4
    np.testing.assert_allclose(m @ img.reshape(-1), direct.reshape(-1))
    x = (rng.random((150, 72)) < 0.2).astype(int)
    conv = cn.convert(g, dt=1e-3, input_spikes={"input": x})
    same, count_err, total = agreement(conv, ["lif"], 155)
    assert total > 50 and same >= 0.97 and count_err <= 0.05, (same, count_err, total)


def test_a_pool_without_its_input_shape_is_refused():
    pool = nir.SumPool2d(kernel_size=np.array([2, 2]), stride=np.array([2, 2]), padding=np.array([0, 0]))
    with pytest.raises(cn.NirError, match="'p' \\(SumPool2d\\): its \\(C, H, W\\) input shape is unknown"):
        cn._pool_matrix(pool, "p")
    pool.input_type = {"input": np.array([1, 1, 1])}
    with pytest.raises(cn.NirError, match="does not fit"):
        cn._pool_matrix(pool, "p")


def test_files_written_by_nir_load_and_import(tmp_path):
    g, x = two_layer(seed=4)
    path = tmp_path / "model.nir"
    nir.write(str(path), g)
    img = cn.load(str(path))
    assert img.n_compartments == 40
    assert cn.main([str(path), "-o", str(tmp_path / "net.toml")]) == 0
    assert chipemu.compile(tmp_path / "net.toml") == img
    assert cn.main([str(path), "-o", str(tmp_path / "m.img")]) == 0
    assert chipemu.Image.load(str(tmp_path / "m.img")) == img


def test_netlist_import_runs_the_importer(tmp_path):
    import os
    import subprocess
    import sys

    from conftest import binary

    g, _ = two_layer(seed=5)
    nir.write(str(tmp_path / "model.nir"), g)
    env = dict(os.environ, CHIPEMU_PYTHON=sys.executable)
    run = lambda *args: subprocess.run([str(binary("netlist")), "import", *map(str, args)], env=env,
                                       capture_output=True, text=True)
    r = run(tmp_path / "model.nir", "-o", tmp_path / "net" / "model.toml")
    assert r.returncode == 0, r.stderr
    assert chipemu.compile(tmp_path / "net" / "model.toml") == cn.load(tmp_path / "model.nir")
    r = run(tmp_path / "missing.nir", "-o", tmp_path / "x.img")
    assert r.returncode == 2 and "missing.nir: no such file" in r.stderr
    r = run(tmp_path / "model.nir", "-o", tmp_path / "x.txt")
    assert r.returncode == 2 and ".toml netlist or an .img" in r.stderr
    env["CHIPEMU_PYTHON"] = "/nonexistent/python"
    r = run(tmp_path / "model.nir", "-o", tmp_path / "x.img")
    assert r.returncode == 2 and "CHIPEMU_PYTHON" in r.stderr


def test_unmappable_graphs_are_refused_by_name():
    g, _ = two_layer()
    g.nodes["lif2"] = nir.LI(tau=np.full(10, 1e-2), r=np.ones(10), v_leak=np.zeros(10))
    g.nodes["after"] = nir.LIF(tau=np.full(10, 1e-2), r=np.ones(10), v_leak=np.zeros(10), v_threshold=np.ones(10))
    g.edges.append(("lif2", "after"))
    with pytest.raises(cn.NirError, match="'lif2' .*does not spike"):
        cn.convert(g)
    g2, _ = two_layer()
    g2.nodes["wait"] = nir.Delay(delay=np.full(10, 2e-3))
    with pytest.raises(cn.NirError, match="'wait' \\(Delay\\) has no chip mapping"):
        cn.convert(g2)
    with pytest.raises(cn.NirError, match="dt = 0.1 exceeds"):
        cn.convert(two_layer()[0], dt=0.1)
    with pytest.raises(cn.NirError, match="spikes have shape"):
        cn.convert(two_layer()[0], input_spikes={"input": np.zeros((10, 3))})


def test_li_readout_voltage_follows_the_float_equations():
    rng = np.random.default_rng(6)
    n_in, n_o = 12, 3
    g = nir.NIRGraph(
        nodes={
            "input": nir.Input(input_type=np.array([n_in])),
            "fc": nir.Linear(weight=rng.uniform(0, 1, (n_o, n_in))),
            "li": nir.LI(tau=np.full(n_o, 20e-3), r=np.full(n_o, 5.0), v_leak=np.zeros(n_o)),
            "output": nir.Output(output_type=np.array([n_o])),
        },
        edges=[("input", "fc"), ("fc", "li"), ("li", "output")],
    )
    x = (rng.random((200, n_in)) < 0.2).astype(int)
    conv = cn.convert(g, dt=1e-3, input_spikes={"input": x})
    image = conv.network.compile()
    v = chipemu.Chip(image).run(200, probe="li", fields=["v"])["v"] / image.report()["scale"]
    want = cn.simulate(conv, 200)["li"]
    assert want.max() > 0.5, "the readout integrates its input"
    # v is truncated to an integer every step: the error stays far below 1 %.
    assert np.abs(v - want).max() <= 0.01 * want.max()


def test_experiment_paper_from_python(tmp_path):
    import json

    results = chipemu.experiment("paper", tmp_path)
    assert results == json.loads((tmp_path / "results.json").read_text())
    assert (tmp_path / "results.md").exists() and results["checks"]

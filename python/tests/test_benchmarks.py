"""The NumPy floor of benchmarks/numpy_floor.py is the same kind of network
as chipemu's random:N: the same spiking rate, measured on both."""

import importlib.util

import numpy as np

import chipemu
from conftest import ROOT


def load_floor():
    spec = importlib.util.spec_from_file_location("numpy_floor", ROOT / "python" / "benchmarks" / "numpy_floor.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_numpy_floor_spikes_like_the_chip():
    floor = load_floor()
    steps_per_s, numpy_rate = floor.numpy_steps_per_s(2000, 0.2)
    assert steps_per_s > 0
    chip = chipemu.Chip(chipemu.benchmark_network("random:2000"))
    spikes = chip.run(300, probe="all", fields=["spikes"])["spikes"]
    chip_rate = float(np.mean(spikes[100:] > 0))
    assert 0.03 < chip_rate < 0.07
    assert abs(numpy_rate - chip_rate) < 0.2 * chip_rate, (numpy_rate, chip_rate)


def test_numpy_floor_network_has_the_benchmark_statistics():
    floor = load_floor()
    targets, weights, start, bias = floor.network(5000)
    assert len(targets) == 10 * 5000 and targets.min() >= 0 and targets.max() < 5000
    assert set(np.unique(weights // 64)) <= set(range(-8, 9, 2))
    assert bias.min() >= 510 and bias.max() <= 590
    assert np.all(np.diff(start) == 10)

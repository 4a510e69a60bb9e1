"""A network from NIR on the chip: a two-layer spiking network (CubaLIF
hidden layer, LIF output) built with the reference `nir` package, written
to a .nir file, imported onto the chip, run, and compared spike for spike
with a float64 simulation of the same discretised NIR equations.

    python python/examples/nir_network.py [--out nir_raster.png]
"""

import argparse
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import nir  # noqa: E402
import numpy as np  # noqa: E402

import chipemu  # noqa: E402
import chipemu.nir  # noqa: E402


def graph(rng, n_in=40, n_h=60, n_o=10) -> nir.NIRGraph:
    return nir.NIRGraph(
        nodes={
            "input": nir.Input(input_type=np.array([n_in])),
            "fc1": nir.Affine(weight=rng.normal(0, 0.5, (n_h, n_in)), bias=np.zeros(n_h)),
            "lif1": nir.CubaLIF(tau_syn=np.full(n_h, 5e-3), tau_mem=np.full(n_h, 20e-3), r=np.full(n_h, 20.0),
                                v_leak=np.zeros(n_h), v_threshold=np.ones(n_h), w_in=np.ones(n_h)),
            "fc2": nir.Linear(weight=rng.normal(0, 0.4, (n_o, n_h))),
            "lif2": nir.LIF(tau=np.full(n_o, 10e-3), r=np.full(n_o, 10.0), v_leak=np.zeros(n_o),
                            v_threshold=np.ones(n_o)),
            "output": nir.Output(output_type=np.array([n_o])),
        },
        edges=[("input", "fc1"), ("fc1", "lif1"), ("lif1", "fc2"), ("fc2", "lif2"), ("lif2", "output")],
    )


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="nir_raster.png")
    p.add_argument("--steps", type=int, default=500)
    a = p.parse_args()
    rng = np.random.default_rng(0)
    g = graph(rng)
    spikes_in = (rng.random((a.steps, 40)) < 0.08).astype(int)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "model.nir"
        nir.write(str(path), g)  # what an exporter would hand you
        conv = chipemu.nir.convert(path, dt=1e-3, input_spikes={"input": spikes_in})
    image = conv.network.compile()
    for dev in image.report()["deviations"]:
        print(f"note: {dev['element']}: {dev['parameter']} {dev['requested']:.4g} → {dev['achieved']:.4g}")
    chip = chipemu.Chip(image)
    got = chip.run(a.steps, probe=["lif1", "lif2"], fields=["spikes"])["spikes"]
    sim = chipemu.nir.simulate(conv, a.steps)
    want = np.concatenate([sim["lif1"], sim["lif2"]], axis=1)
    print(f"chip {got.sum()} spikes, float {int(want.sum())}; {100 * (got == want).mean():.2f} % of "
          f"(step, neuron) bins agree")
    fig, ax = plt.subplots(figsize=(8, 4))
    t, n = np.nonzero(want)
    ax.scatter(t, n, s=9, marker="|", color="grey", label="float64 NIR equations")
    t, n = np.nonzero(got)
    ax.scatter(t, n, s=2, color="tab:red", label="chip")
    ax.axhline(59.5, color="black", lw=0.5)
    ax.set_xlabel("step (1 ms)")
    ax.set_ylabel("neuron (hidden 0–59, output 60–69)")
    ax.legend(loc="upper right", markerscale=3)
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()

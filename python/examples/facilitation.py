"""The paper's facilitation module, built in Python and plotted.

A non-spiking leaf integrates a steady spike train; its voltage passes up the
dendritic tree to a spiking root, whose rate therefore rises gradually
instead of jumping: the smooth start of every movement.

    python python/examples/facilitation.py [--out facilitation.png]
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import chipemu  # noqa: E402


def facilitation() -> chipemu.Network:
    net = chipemu.Network("facilitation")
    net.source("in", times=range(1, 400, 4))  # one spike every 4 steps
    net.population("leaf", parent="root", spiking=False, decay_u=1024, decay_v=128, vth_mant=1000)
    net.population("root", join="add", decay_u=4095, decay_v=256, vth_mant=2000, refract_delay=2)
    net.connect("in", "leaf", weight_mant=64)
    net.output("root", "root")
    return net


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="facilitation.png")
    p.add_argument("--steps", type=int, default=400)
    a = p.parse_args()
    chip = chipemu.Chip(facilitation().compile())
    trace = chip.run(a.steps, probe=["leaf", "root"])
    t = np.arange(1, a.steps + 1)
    spikes = trace["spikes"][:, 1]
    rate = np.convolve(spikes, np.ones(25) / 25e-3)[: a.steps]  # spikes/s over the last 25 ms
    fig, ax = plt.subplots(3, 1, sharex=True, figsize=(7, 6))
    ax[0].plot(t, trace["v"][:, 0], color="tab:blue")
    ax[0].set_ylabel("leaf v")
    ax[1].plot(t, trace["v"][:, 1], color="tab:orange")
    ax[1].axhline(2000 * 64, color="grey", lw=0.8, ls="--", label="root threshold")
    ax[1].set_ylabel("root v")
    ax[1].legend(loc="lower right")
    ax[2].plot(t, rate, color="tab:green")
    ax[2].set_ylabel("root rate (spikes/s)")
    ax[2].set_xlabel("step (1 ms)")
    fig.suptitle("Facilitation: the root's rate rises gradually")
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)
    first, last = np.nonzero(spikes)[0][[0, -1]] + 1
    print(f"root: {spikes.sum()} spikes, the first at step {first}, the last at {last}; wrote {a.out}")


if __name__ == "__main__":
    main()

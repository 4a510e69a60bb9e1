"""chipemu's random:N benchmark against a plain vectorised NumPy version of
the same kind of network, on this machine, in one run.

    python python/benchmarks/numpy_floor.py [--sizes 1000,10000,100000]
        [--threads 1,2] [--seconds 2] [--json]

The NumPy side needs only NumPy (not the chipemu package). It draws a
network with the statistics of `chipemu bench --workload random:N`: N
compartments, 10 synapses each onto uniformly random compartments, even
weight mantissas in -8..8 (weight exponent 0, so 64 x the mantissa),
decayU 1023, decayV 256 (of 4096), vthMant 100 (threshold 6400), biasMant
uniform in 255..295 with biasExp 1, refractory 1 step. It steps it with
integer arithmetic of the chip's form in a twenty-line loop: a gather of the spiking
compartments' synapses (CSR) and one `bincount` of their weights, then the
decays, the bias, the threshold and the reset, all as whole-array
operations. That is the floor a researcher gets without writing a
simulator, and its spike rate (printed) matches the chip's (about 5 %).

The chipemu side is `chipemu bench --workload random:N --threads T
--seconds S --json` from this checkout's build (release if there is one),
run in the same sitting.
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
FAN_OUT = 10


def chipemu_binary():
    for d in ("release", "debug"):
        p = ROOT / "target" / d / "chipemu"
        if p.exists():
            return p
    sys.exit("numpy_floor: chipemu is not built; run `cargo build --release --bins` first")


def network(n, seed=1):
    """CSR synapses (sorted by source) and per-compartment biases."""
    rng = np.random.default_rng(seed)
    targets = rng.integers(0, n, size=n * FAN_OUT, dtype=np.int64)
    weights = (rng.integers(0, 9, size=n * FAN_OUT) - 4) * 2 * 64
    start = np.arange(0, n * FAN_OUT + 1, FAN_OUT)
    bias = (255 + rng.integers(0, 41, size=n)) << 1
    return targets, weights.astype(np.int64), start, bias.astype(np.int64)


def numpy_steps_per_s(n, seconds):
    targets, weights, start, bias = network(n)
    u = np.zeros(n, np.int64)
    v = np.zeros(n, np.int64)
    refractory = np.zeros(n, np.int64)
    fired = np.zeros(0, np.int64)
    vth = 100 << 6
    steps, spikes = 0, 0
    t0 = time.perf_counter()
    while True:
        # Synaptic input of last step's spikes: gather their lists, one bincount.
        if fired.size:
            idx = (start[fired][:, None] + np.arange(FAN_OUT)).ravel()
            syn = np.bincount(targets[idx], weights=weights[idx], minlength=n).astype(np.int64)
        else:
            syn = 0
        u = ((u * (4096 - 1023)) >> 12) + syn
        active = refractory == 0
        v = np.where(active, ((v * (4096 - 256)) >> 12) + u + bias, 0)
        spiking = v > vth
        v[spiking] = 0
        refractory = np.where(spiking, 1, np.maximum(refractory - 1, 0))
        fired = np.flatnonzero(spiking)
        steps += 1
        spikes += fired.size
        if steps % 16 == 0 and time.perf_counter() - t0 >= seconds:
            break
    return steps / (time.perf_counter() - t0), spikes / (steps * n)


def chipemu_steps_per_s(n, threads, seconds):
    out = subprocess.run(
        [str(chipemu_binary()), "bench", "--workload", f"random:{n}", "--threads", str(threads),
         "--seconds", str(seconds), "--json"],
        check=True, capture_output=True, text=True,
    ).stdout
    row = json.loads(out.strip().splitlines()[-1])
    return row["steps_per_s"], row["spike_fraction"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="1000,10000,100000")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = []
    for n in (int(s) for s in args.sizes.split(",")):
        floor, np_rate = numpy_steps_per_s(n, args.seconds)
        for threads in (int(t) for t in args.threads.split(",")):
            chip, chip_rate = chipemu_steps_per_s(n, threads, args.seconds)
            rows.append({"n": n, "threads": threads, "chipemu_steps_per_s": chip, "numpy_steps_per_s": floor,
                         "ratio": chip / floor, "chipemu_spiking": chip_rate, "numpy_spiking": np_rate})
    if args.json:
        for r in rows:
            print(json.dumps(r))
        return
    print(f"{'workload':>14} {'threads':>7} {'chipemu':>11} {'numpy':>9} {'ratio':>7}   spiking (chipemu / numpy)")
    for r in rows:
        print(f"{'random:' + str(r['n']):>14} {r['threads']:>7} {r['chipemu_steps_per_s']:>11.0f} "
              f"{r['numpy_steps_per_s']:>9.0f} {r['ratio']:>6.1f}x   {r['chipemu_spiking']:.3f} / {r['numpy_spiking']:.3f}")


if __name__ == "__main__":
    main()

"""chipemu from Python against the Rust API, on this machine, in one run.

    python python/benchmarks/bench.py [--steps 100] [--repeats 5] [--round-trips 20000] [--json]

1. Probes: 131,072 compartments (the full-chip workload chip128) for
   `--steps` steps, every compartment's v after every step: `Chip.run(n,
   probe="all", fields=["v"])` from Python against the same loop through
   the Rust API (`Chip::sampler`/`Chip::sample` into one buffer), best of
   `--repeats`.
2. The link: a Python loop of frames over `IpcLink` against `chipemu serve`
   (the Jaco controller, 24 biases, one step per frame) against the Rust
   client's round trip that `host bench` prints in the same run.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import chipemu
from chipemu import _chipemu

ROOT = Path(__file__).resolve().parents[2]


def binary(name):
    for d in ("release", "debug"):
        p = ROOT / "target" / d / name
        if p.exists():
            return p
    sys.exit(f"bench: {name} is not built; run `cargo build --release --bins` first")


def probes(steps, repeats):
    img = chipemu.benchmark_network("chip128")
    py, rust = [], []
    for _ in range(repeats):
        chip = chipemu.Chip(img)
        t = time.perf_counter()
        out = chip.run(steps, probe="all", fields=["v"])
        py.append(time.perf_counter() - t)
        assert out["v"].shape == (steps, 131072)
        rust.append(_chipemu.probe_benchmark_rust(img, steps, "v"))
    return {"measure": "probe_v_131072cx_s", "python": min(py), "rust": min(rust), "ratio": min(py) / min(rust),
            "steps": steps}


def link(round_trips):
    board = f"pybench-{os.getpid()}"
    serve = subprocess.Popen([str(binary("chipemu")), "serve", "--board", board], stderr=subprocess.DEVNULL)
    try:
        with tempfile.TemporaryDirectory() as d:
            path = Path(d) / "jaco.img"
            img = chipemu.shipped("jaco")
            img.save(str(path))
            deadline = time.monotonic() + 10
            while True:
                try:
                    ipc = chipemu.IpcLink(board, str(path))
                    break
                except chipemu.LinkError:
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(0.05)
            biases = np.full(len(img.bias_ports), 100, dtype=np.int64)
            times = np.empty(round_trips)
            for i in range(round_trips // 10):
                ipc.exchange(biases)
            for i in range(round_trips):
                t = time.perf_counter()
                ipc.exchange(biases)
                times[i] = time.perf_counter() - t
            del ipc
    finally:
        serve.terminate()
        serve.wait()
    rust = subprocess.run([str(binary("host")), "bench", "--json", "--round-trips", str(round_trips), "--seconds", "1"],
                          check=True, capture_output=True, text=True).stdout
    lines = {j["measure"]: j for j in map(json.loads, rust.splitlines())}
    r = lines["link_round_trip_us"]
    py_med, py_p99 = np.median(times) * 1e6, np.quantile(times, 0.99) * 1e6
    return {"measure": "link_round_trip_us", "python": py_med, "python_p99": py_p99, "rust": r["median"],
            "rust_p99": r["p99"], "ratio": py_med / r["median"], "round_trips": round_trips}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--round-trips", type=int, default=20000)
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    rows = [probes(a.steps, a.repeats), link(a.round_trips)]
    for r in rows:
        if a.json:
            print(json.dumps(r))
        elif r["measure"].endswith("_s"):
            print(f"{r['measure']:<24} python {r['python']:.3f} s   rust {r['rust']:.3f} s   python/rust {r['ratio']:.2f}×")
        else:
            print(f"{r['measure']:<24} python median {r['python']:.2f} µs (p99 {r['python_p99']:.2f})   "
                  f"rust median {r['rust']:.2f} µs (p99 {r['rust_p99']:.2f})   python/rust {r['ratio']:.2f}×")


if __name__ == "__main__":
    main()

"""Import NIR graphs (the Neuromorphic Intermediate Representation that
snnTorch, Norse, Sinabs, Rockpool, Lava-DL and nengo export) onto the chip.

>>> import chipemu.nir
>>> image = chipemu.nir.load("model.nir", dt=1e-3)          # doctest: +SKIP

Mapped nodes: ``Input``, ``Output``, ``Affine``, ``Linear``, ``Scale``,
``Flatten``, ``Conv1d``/``Conv2d`` and ``SumPool2d``/``AvgPool2d``
(flattened to sparse weights), ``LIF``,
``CubaLIF``, ``IF``, ``LI``, ``CubaLI``, ``I`` (integrator) and
``Threshold``. Anything else is refused with the node's name and type.

The continuous-time equations are discretised with timestep ``dt`` (in the
graph's time unit, seconds for every exporter we know) by forward Euler, the
convention under which discrete-time exporters (snnTorch's ``Leaky`` with
``tau = dt / (1 - beta)``, Sinabs, Norse) round-trip exactly:

* v ← (1 − dt/τ_mem)·v + dt/τ_mem·(v_leak + R·I), spike when v > v_threshold,
  then v ← v_reset;
* CubaLIF: I ← (1 − dt/τ_syn)·I + dt/τ_syn·w_in·(W·s), before v;
* IF and I: v ← v + dt·R·I.

``method="exp"`` uses the exact zero-order-hold factors exp(−dt/τ) instead.
The chip's integer registers are then chosen by the compiler's one rounding
module (the netlist's physical units), which reports every parameter off by
more than 1 % (``image.report()["deviations"]``). On the chip a spike reaches
the next layer one step after it is fired; :func:`simulate` models the same
latency, in float64, so the two can be compared spike for spike.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .network import Network

NEURONS = ("LIF", "CubaLIF", "IF", "LI", "CubaLI", "I", "Threshold")
LINEAR = ("Affine", "Linear", "Scale", "Flatten", "Conv1d", "Conv2d", "SumPool2d", "AvgPool2d")
SPIKING = ("LIF", "CubaLIF", "IF", "Threshold")


class NirError(ValueError):
    """A NIR graph that cannot be mapped onto the chip: names the node, its
    type and the reason."""


def _nir():
    try:
        import nir
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("NIR import needs the 'nir' package: pip install 'chipemu[nir]'") from e
    return nir


def _sparse():
    try:
        import scipy.sparse as sp
    except ImportError as e:  # pragma: no cover
        raise ImportError("NIR import needs scipy: pip install 'chipemu[nir]'") from e
    return sp


def _kind(node) -> str:
    return type(node).__name__


def _flat(a, what: str, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(a)):
        raise NirError(f"node '{name}': {what} has values that are not finite")
    return a


@dataclass
class Neuron:
    """One neuron node, discretised: per-element chip-facing parameters."""

    name: str
    kind: str
    size: int
    d_u: np.ndarray  # per-step current decay factor (0: u cleared each step)
    d_v: np.ndarray  # per-step voltage decay factor (1: no leak)
    gain: np.ndarray  # factor from the NIR input W·s to the chip's u
    bias: np.ndarray  # per-step voltage drive (shifted by v_reset)
    threshold: np.ndarray  # relative to v_reset
    spiking: bool


@dataclass
class Conversion:
    """A NIR graph mapped onto the chip's network."""

    network: Network
    neurons: dict[str, Neuron]
    #: NIR neuron node → the netlist populations holding it and, for each,
    #: the node's element indices in population order.
    populations: dict[str, list[tuple[str, np.ndarray]]]
    #: Input node → netlist source name.
    sources: dict[str, str]
    #: (target neuron, source node) → weight matrix (target size × source size), and target → bias.
    weights: dict[tuple[str, str], Any]
    biases: dict[str, np.ndarray]
    notes: list[str] = field(default_factory=list)
    dt: float = 1e-3


def _conv_matrix(node, name: str):
    """A Conv1d/Conv2d node as a sparse (out, in) matrix over flattened (C, H, W)."""
    sp = _sparse()
    w = np.asarray(node.weight, dtype=np.float64)
    one_d = w.ndim == 3
    if one_d:
        w = w[:, :, None, :]
    shape = node.input_shape
    if shape is None:
        raise NirError(f"node '{name}' ({_kind(node)}): its input_shape is unknown; set it or call graph.infer_types()")
    shape = (1, int(np.ravel(shape)[0])) if one_d else tuple(int(x) for x in np.ravel(shape))
    pair = lambda x: (1, int(np.ravel(x)[0])) if one_d else tuple(int(v) for v in np.broadcast_to(np.ravel(x), 2))
    stride, dil = pair(node.stride), pair(node.dilation)
    c_out, c_in_g, kh, kw = w.shape
    groups = int(node.groups)
    h, wd = shape
    if isinstance(node.padding, str):
        if node.padding == "valid":
            pad = (0, 0)
        else:  # same
            pad = ((dil[0] * (kh - 1)) // 2, (dil[1] * (kw - 1)) // 2)
    else:
        pad = pair(node.padding)
    oh = (h + 2 * pad[0] - dil[0] * (kh - 1) - 1) // stride[0] + 1
    ow = (wd + 2 * pad[1] - dil[1] * (kw - 1) - 1) // stride[1] + 1
    rows, cols, vals = [], [], []
    per_group_out = c_out // groups
    oy, ox = np.meshgrid(np.arange(oh), np.arange(ow), indexing="ij")
    for co in range(c_out):
        g = co // per_group_out
        for ci_g in range(c_in_g):
            ci = g * c_in_g + ci_g
            for dy in range(kh):
                for dx in range(kw):
                    wt = w[co, ci_g, dy, dx]
                    if wt == 0:
                        continue
                    iy = oy * stride[0] - pad[0] + dy * dil[0]
                    ix = ox * stride[1] - pad[1] + dx * dil[1]
                    ok = (iy >= 0) & (iy < h) & (ix >= 0) & (ix < wd)
                    rows.append((co * oh * ow + oy * ow + ox)[ok])
                    cols.append((ci * h * wd + iy * wd + ix)[ok])
                    vals.append(np.full(ok.sum(), wt))
    n_out, n_in = c_out * oh * ow, c_in_g * groups * h * wd
    if not rows:
        return sp.csr_matrix((n_out, n_in)), np.zeros(n_out)
    m = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n_out, n_in)).tocsr()
    bias = np.repeat(np.asarray(node.bias, dtype=np.float64).reshape(-1), oh * ow) if node.bias is not None else np.zeros(n_out)
    return m, bias


def _pool_matrix(node, name: str):
    """A SumPool2d/AvgPool2d node as a sparse (out, in) matrix over flattened
    (C, H, W): each output sums its window (AvgPool2d divides by the
    window's area, padding included, as PyTorch's default does)."""
    sp = _sparse()
    k = _kind(node)
    shape = next(iter((getattr(node, "input_type", None) or {}).values()), None)
    if shape is None or np.size(shape) != 3:
        raise NirError(f"node '{name}' ({k}): its (C, H, W) input shape is unknown; call graph.infer_types()")
    c, h, wd = (int(x) for x in np.ravel(shape))
    pair = lambda x: tuple(int(v) for v in np.broadcast_to(np.ravel(x), 2))
    (kh, kw), stride, pad = pair(node.kernel_size), pair(node.stride), pair(node.padding)
    if min(kh, kw, *stride) < 1 or min(pad) < 0:
        raise NirError(f"node '{name}' ({k}): kernel and stride must be positive and padding non-negative")
    oh, ow = (h + 2 * pad[0] - kh) // stride[0] + 1, (wd + 2 * pad[1] - kw) // stride[1] + 1
    if oh < 1 or ow < 1:
        raise NirError(f"node '{name}' ({k}): a {kh}×{kw} window does not fit a {h}×{wd} input")
    weight = 1.0 / (kh * kw) if k == "AvgPool2d" else 1.0
    oy, ox = np.meshgrid(np.arange(oh), np.arange(ow), indexing="ij")
    rows, cols = [], []
    for ch in range(c):
        for dy in range(kh):
            for dx in range(kw):
                iy, ix = oy * stride[0] - pad[0] + dy, ox * stride[1] - pad[1] + dx
                ok = (iy >= 0) & (iy < h) & (ix >= 0) & (ix < wd)
                rows.append((ch * oh * ow + oy * ow + ox)[ok])
                cols.append((ch * h * wd + iy * wd + ix)[ok])
    r, q = np.concatenate(rows), np.concatenate(cols)
    m = sp.coo_matrix((np.full(r.size, weight), (r, q)), shape=(c * oh * ow, c * h * wd)).tocsr()
    return m, np.zeros(c * oh * ow)


def _linear(node, name: str, n_in: int):
    """A linear node as (sparse matrix out × in, bias)."""
    sp = _sparse()
    k = _kind(node)
    if k in ("Affine", "Linear"):
        w = np.asarray(node.weight, dtype=np.float64)
        if w.ndim != 2:
            raise NirError(f"node '{name}' ({k}): weight has shape {w.shape}; a 2-d (out, in) matrix is needed")
        if not np.all(np.isfinite(w)):
            raise NirError(f"node '{name}' ({k}): weight has values that are not finite")
        b = _flat(node.bias, "bias", name) if k == "Affine" else np.zeros(w.shape[0])
        return sp.csr_matrix(w), b
    if k == "Scale":
        s = _flat(node.scale, "scale", name)
        return sp.diags(s).tocsr(), np.zeros(s.size)
    if k == "Flatten":
        return sp.identity(n_in, format="csr"), np.zeros(n_in)
    if k in ("Conv1d", "Conv2d"):
        return _conv_matrix(node, name)
    if k in ("SumPool2d", "AvgPool2d"):
        return _pool_matrix(node, name)
    raise AssertionError(k)


def _neuron(node, name: str, dt: float, method: str, notes: list[str]) -> Neuron:
    k = _kind(node)

    def step(tau, what):
        tau = _flat(tau, what, name)
        if np.any(tau <= 0):
            raise NirError(f"node '{name}' ({k}): {what} must be positive")
        if method == "euler":
            a = dt / tau
            if np.any(a > 1):
                raise NirError(f"node '{name}' ({k}): dt = {dt} exceeds {what} = {tau.min()}; forward Euler needs dt ≤ τ "
                               "(pass the exporter's dt, or method='exp')")
            return 1.0 - a, a
        d = np.exp(-dt / tau)
        return d, 1.0 - d

    r = _flat(getattr(node, "r", np.ones(1)), "r", name) if hasattr(node, "r") else None
    if k == "Threshold":
        thr = _flat(node.threshold, "threshold", name)
        n = thr.size
        return Neuron(name, k, n, np.zeros(n), np.zeros(n), np.ones(n), np.zeros(n), thr, True)
    n = r.size
    v_leak = _flat(getattr(node, "v_leak", np.zeros(n)), "v_leak", name) if hasattr(node, "v_leak") else np.zeros(n)
    v_reset = np.zeros(n)
    if k in ("LIF", "CubaLIF", "IF"):
        v_reset = _flat(node.v_reset if node.v_reset is not None else np.zeros(n), "v_reset", name)
        if np.any(v_reset != 0):
            notes.append(f"node '{name}': v_reset ≠ 0 is mapped by shifting v by v_reset (the chip resets to 0), "
                         "so v starts at v_reset instead of 0")
    thr = _flat(node.v_threshold, "v_threshold", name) - v_reset if k in SPIKING else np.ones(n)
    if k in SPIKING and np.any(thr <= 0):
        raise NirError(f"node '{name}' ({k}): v_threshold must exceed v_reset")
    if k in ("IF", "I"):
        d_v, a_v, d_u, a_u = np.ones(n), dt * np.ones(n), np.zeros(n), np.ones(n)
    elif k in ("LIF", "LI"):
        (d_v, a_v), d_u, a_u = step(node.tau, "tau"), np.zeros(n), np.ones(n)
    else:  # CubaLIF, CubaLI
        (d_v, a_v), (d_u, a_u) = step(node.tau_mem, "tau_mem"), step(node.tau_syn, "tau_syn")
        a_u = a_u * _flat(node.w_in, "w_in", name)
    gain = a_v * r * a_u
    bias = a_v * (v_leak - v_reset) if k not in ("IF", "I") else np.zeros(n)
    return Neuron(name, k, n, d_u, d_v, gain, bias, thr, k in SPIKING)


def _size(node, name: str) -> int:
    t = getattr(node, "output_type", None) or getattr(node, "input_type", None) or {}
    shape = next(iter(t.values()), None) if t else None
    if shape is None:
        raise NirError(f"node '{name}' ({_kind(node)}): its shape is unknown; call graph.infer_types()")
    return int(np.prod(np.asarray(shape)))


def _clean(name: str, used: set[str]) -> str:
    base = re.sub(r"[^A-Za-z0-9_\-]", "_", str(name)) or "node"
    out, i = base, 1
    while out in used:
        out, i = f"{base}_{i}", i + 1
    used.add(out)
    return out


def convert(graph, *, dt: float = 1e-3, method: str = "euler", input_spikes: dict | None = None,
            name: str | None = None) -> Conversion:
    """Maps a NIR graph (or the path of a ``.nir`` file) onto a
    :class:`chipemu.Network`.

    ``input_spikes`` maps Input node names to (steps, size) arrays of spike
    counts: row t is stamped step t + 1 and reaches the first layer at step
    t + 2. Inputs without spikes become silent sources.
    """
    nir = _nir()
    sp = _sparse()
    if isinstance(graph, (str, Path)):
        name = name or Path(graph).stem
        graph = nir.read(str(graph))
    name = re.sub(r"[^A-Za-z0-9_\-]", "_", name or "nir")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise NirError(f"dt must be a positive number, not {dt!r}")
    if method not in ("euler", "exp"):
        raise NirError(f"method must be 'euler' or 'exp', not {method!r}")
    input_spikes = dict(input_spikes or {})
    nodes = graph.nodes
    preds: dict[str, list[str]] = {k: [] for k in nodes}
    for src, dst in graph.edges:
        s, d = src.split(".")[0], dst.split(".")[0]
        if s not in nodes or d not in nodes:
            raise NirError(f"edge {src} → {dst}: names a node the graph does not have")
        preds[d].append(s)
    for k, node in nodes.items():
        kind = _kind(node)
        if kind == "NIRGraph":
            raise NirError(f"node '{k}' is a nested graph; flatten it before import")
        if kind not in NEURONS + LINEAR + ("Input", "Output"):
            raise NirError(f"node '{k}' ({kind}) has no chip mapping; mapped are "
                           + ", ".join(("Input", "Output") + NEURONS + LINEAR))
    notes: list[str] = []
    net = Network(name, dt_ms=dt * 1e3)
    used: set[str] = set()
    neurons: dict[str, Neuron] = {}
    populations: dict[str, list[tuple[str, np.ndarray]]] = {}
    sources: dict[str, str] = {}
    sizes: dict[str, int] = {}

    for k, node in nodes.items():
        kind = _kind(node)
        if kind == "Input":
            n = _size(node, k)
            sizes[k] = n
            src = _clean(k, used)
            spikes = None
            if k in input_spikes:
                a = np.asarray(input_spikes.pop(k))
                if a.ndim != 2 or a.shape[1] != n:
                    raise NirError(f"input '{k}': spikes have shape {a.shape}; (steps, {n}) is needed")
                if np.any(a < 0) or np.any(a != np.round(a)):
                    raise NirError(f"input '{k}': spike counts must be non-negative integers")
                t, i = np.nonzero(a)
                reps = a[t, i].astype(np.int64)
                spikes = np.stack([np.repeat(t + 1, reps), np.repeat(i, reps)], axis=1)
            net.source(src, size=n, spikes=spikes if spikes is not None and len(spikes) else None)
            sources[k] = src
        elif kind in NEURONS:
            nrn = _neuron(node, k, float(dt), method, notes)
            neurons[k] = nrn
            sizes[k] = nrn.size
    if input_spikes:
        raise NirError(f"input_spikes names {sorted(input_spikes)}, which are not Input nodes of the graph")

    # What drives each node: {source node: matrix (node size × source size)}, bias.
    memo: dict[str, tuple[dict[str, Any], np.ndarray]] = {}

    def drive(k: str, depth: int = 0) -> tuple[dict[str, Any], np.ndarray]:
        if k in sizes and (k in neurons or k in sources):
            n = sizes[k]
            return {k: sp.identity(n, format="csr")}, np.zeros(n)
        if k in memo:
            return memo[k]
        if depth > len(nodes):
            raise NirError(f"node '{k}': the graph has a cycle through linear nodes")
        inner: dict[str, Any] = {}
        bias = None
        for p in preds[k]:
            d, b = drive(p, depth + 1)
            for s, m in d.items():
                inner[s] = inner[s] + m if s in inner else m
            bias = b if bias is None else bias + b
        if not preds[k]:
            raise NirError(f"node '{k}' ({_kind(nodes[k])}) has no input")
        n_in = bias.size
        m, b = _linear(nodes[k], k, n_in)
        if m.shape[1] != n_in:
            raise NirError(f"node '{k}' ({_kind(nodes[k])}): takes {m.shape[1]} inputs but is given {n_in}")
        out = ({s: (m @ w).tocsr() for s, w in inner.items()}, m @ bias + b)
        memo[k] = out
        return out

    weights: dict[tuple[str, str], Any] = {}
    biases: dict[str, np.ndarray] = {}
    for k, nrn in neurons.items():
        incoming: dict[str, Any] = {}
        bias = np.zeros(nrn.size)
        for p in preds[k]:
            d, b = drive(p)
            for s, m in d.items():
                incoming[s] = incoming[s] + m if s in incoming else m
            bias = bias + b
        for s, m in incoming.items():
            if m.shape != (nrn.size, sizes[s]):
                raise NirError(f"node '{k}' ({nrn.kind}) has {nrn.size} neurons but its input from '{s}' has {m.shape[0]}")
            if s in neurons and not neurons[s].spiking:
                raise NirError(f"node '{s}' ({neurons[s].kind}) drives '{k}', but it does not spike; on the chip only "
                               "spikes travel between compartments")
            weights[(k, s)] = m
        biases[k] = bias
        if np.any(bias != 0) and nrn.kind in ("CubaLIF", "CubaLI"):
            notes.append(f"node '{k}': a constant input (Affine bias) is applied to v, not to the synaptic current; "
                         "its steady state is the same, its first τ_syn differs")

    # Populations: one per distinct parameter set of a node's neurons.
    for k, nrn in neurons.items():
        params = np.stack([nrn.d_u, nrn.d_v, nrn.bias + nrn.gain * biases[k], nrn.threshold], axis=1)
        uniq, inverse = np.unique(params, axis=0, return_inverse=True)
        inverse = np.asarray(inverse).reshape(-1)
        pops = []
        for g, row in enumerate(uniq):
            idx = np.nonzero(inverse == g)[0]
            pname = _clean(k if len(uniq) == 1 else f"{k}_{g}", used)
            d_u, d_v, b, thr = (float(x) for x in row)
            keys = dict(d_u=d_u, d_v=d_v, threshold=thr if nrn.spiking else max(1.0, float(np.max(nrn.threshold))))
            if b != 0:
                keys["bias"] = b
            if not nrn.spiking:
                keys["spiking"] = False
            net.population(pname, size=len(idx), **keys)
            pops.append((pname, idx))
        populations[k] = pops

    for (k, s), m in weights.items():
        gain = neurons[k].gain
        scaled = sp.diags(gain) @ m
        src_groups = populations[s] if s in neurons else [(sources[s], np.arange(sizes[s]))]
        for tname, tidx in populations[k]:
            for sname, sidx in src_groups:
                block = scaled[tidx][:, sidx].tocoo()
                block.eliminate_zeros()
                if block.nnz == 0:
                    continue
                net.connect(sname, tname, pre=block.col, post=block.row, weight=block.data, small_weights="drop")
    return Conversion(net, neurons, populations, sources, weights, biases, notes, float(dt))


def load(graph, *, dt: float = 1e-3, method: str = "euler", input_spikes: dict | None = None,
         name: str | None = None):
    """Compiles a NIR graph (or ``.nir`` file) to a :class:`chipemu.Image`;
    see :func:`convert`. Notes on approximations are in
    ``image.report()`` beside the compiler's deviations."""
    return convert(graph, dt=dt, method=method, input_spikes=input_spikes, name=name).network.compile()


def simulate(conv: Conversion, steps: int) -> dict[str, np.ndarray]:
    """Runs the converted graph's discretised equations in float64 (no
    integer rounding), with the chip's one-step latency between layers.
    Returns, per neuron node, a (steps, size) array of spikes (spiking
    nodes) or of v (the others)."""
    u = {k: np.zeros(n.size) for k, n in conv.neurons.items()}
    v = {k: np.zeros(n.size) for k, n in conv.neurons.items()}
    prev = {k: np.zeros(n.size) for k, n in conv.neurons.items()}
    spikes_in = _source_spikes(conv, steps)
    out = {k: np.zeros((steps, n.size)) for k, n in conv.neurons.items()}
    for t in range(1, steps + 1):
        now = {}
        for k, n in conv.neurons.items():
            syn = np.zeros(n.size)
            for (tk, s), m in conv.weights.items():
                if tk != k:
                    continue
                x = prev[s] if s in conv.neurons else spikes_in[s][t - 1]
                syn += m @ x
            u[k] = n.d_u * u[k] + n.gain * syn
            v[k] = n.d_v * v[k] + u[k] + n.bias + n.gain * conv.biases[k]
            if n.spiking:
                fired = v[k] > n.threshold
                v[k][fired] = 0.0
                now[k] = fired.astype(np.float64)
                out[k][t - 1] = now[k]
            else:
                now[k] = np.zeros(n.size)
                out[k][t - 1] = v[k]
        prev = now
    return out


def _source_spikes(conv: Conversion, steps: int) -> dict[str, np.ndarray]:
    """Per Input node, the spike counts stamped at each step (row t: step t)."""
    out = {}
    for k, src in conv.sources.items():
        table = next(t for kind, t, _ in conv.network._tables if kind == "source" and t["name"] == src)
        n = int(table.get("size") or 1)
        a = np.zeros((steps + 1, n))
        for step, i in table.get("spikes") or []:
            if step <= steps:
                a[step, i] += 1
        out[k] = a
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m chipemu.nir MODEL.nir -o NET.toml|IMAGE.img``."""
    p = argparse.ArgumentParser(prog="chipemu.nir", description="Import a NIR graph as a netlist or a chip image")
    p.add_argument("model", help="the .nir file (HDF5, as nir.write makes)")
    p.add_argument("-o", "--out", required=True, help="NET.toml (with its weight files beside it) or IMAGE.img")
    p.add_argument("--dt", type=float, default=1e-3, help="timestep in the graph's time unit (default 1e-3)")
    p.add_argument("--method", choices=("euler", "exp"), default="euler", help="discretisation (default euler)")
    a = p.parse_args(argv)
    if not Path(a.model).is_file():
        print(f"chipemu.nir: error: {a.model}: no such file", file=sys.stderr)
        return 2
    try:
        conv = convert(a.model, dt=a.dt, method=a.method)
        out = Path(a.out)
        if out.suffix == ".img":
            image = conv.network.compile()
            image.save(str(out))
            report = image.report()
        elif out.suffix == ".toml":
            conv.network.save(out.parent, out.name)
            report = conv.network.compile().report()
        else:
            p.error(f"{out}: the output is a .toml netlist or an .img image")
    except (NirError, OSError) as e:
        print(f"chipemu.nir: error: {a.model}: {e}", file=sys.stderr)
        return 2
    except Exception as e:  # the compiler's NetlistError and h5py's errors
        print(f"chipemu.nir: error: {a.model}: {e}", file=sys.stderr)
        return 2
    for n in conv.notes:
        print(f"chipemu.nir: note: {n}", file=sys.stderr)
    for d in report.get("deviations", []):
        print(f"chipemu.nir: note: {d['element']}: {d['parameter']} {d['requested']:.6g} becomes {d['achieved']:.6g} "
              f"({100 * d['relative_error']:.1f} % off)", file=sys.stderr)
    print(f"chipemu.nir: wrote {out} ({report['compartments']} compartments, {report['connections']} synapses)",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

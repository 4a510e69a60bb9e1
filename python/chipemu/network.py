"""Build a netlist in Python: populations, trees, connections with explicit
weight matrices (NumPy dense, ``scipy.sparse``, or COO arrays), sources and
ports. A :class:`Network` writes the same TOML netlist a person would (see
``docs/netlist.md``), with its weight matrices as ``.npy``/``.npz`` files,
and compiles through the same compiler, so the image is byte-identical to
the one ``netlist compile`` makes from those files.
"""

from __future__ import annotations

import io
import math
import os
import re
import sys
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

_NAME = re.compile(r"^[A-Za-z0-9_\-]+$")


def _toml_key(k: str) -> str:
    return k if re.match(r"^[A-Za-z0-9_\-]+$", k) else _toml_str(k)


def _toml_str(s: str) -> str:
    out = s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t")
    return f'"{out}"'


def _toml_value(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return repr(f)
    if isinstance(v, (str, os.PathLike)):
        return _toml_str(os.fspath(v))
    if isinstance(v, np.ndarray):
        return _toml_value(v.tolist())
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"{v!r} ({type(v).__name__}) cannot be written in a netlist")


def _table(header: str, entries: Mapping[str, Any]) -> str:
    lines = [f"[{header}]" if header == "network" else f"[[{header}]]"]
    lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in entries.items() if v is not None]
    return "\n".join(lines) + "\n"


def _is_sparse(w: Any) -> bool:
    return hasattr(w, "tocoo") and hasattr(w, "nnz")


class Network:
    """A netlist under construction.

    The keyword arguments of every method are the netlist's keys
    (``docs/netlist.md``), checked by the compiler: physical units
    (``tau_v_ms``, ``threshold``, ``weight``, …) or the chip's integer
    registers (``decay_v``, ``vth_mant``, ``weight_mant``, …).
    """

    def __init__(self, name: str, *, description: str | None = None, dt_ms: float | None = None,
                 chips: int | None = None, scale: float | None = None, snips: Iterable[str] = ()):
        self.name = name
        self.settings = {"name": name, "description": description, "dt_ms": dt_ms, "chips": chips,
                         "scale": scale, "snips": list(snips) or None}
        # (kind, keys, origin) per table; the origin is the caller's
        # "file:line", so that a compiler error can point at the Python
        # call, not only the TOML.
        self._tables: list[tuple[str, dict, str]] = []
        self._files: dict[str, bytes] = {}
        self._names: dict[str, int] = {}

    # ---- elements ---------------------------------------------------------

    def _add(self, kind: str, entry: dict) -> None:
        frame = sys._getframe(1)
        while frame is not None and frame.f_code.co_filename == __file__:
            frame = frame.f_back
        self._tables.append((kind, entry, "?" if frame is None else f"{frame.f_code.co_filename}:{frame.f_lineno}"))

    def _named(self, kind: str, name: str) -> None:
        if not isinstance(name, str) or not _NAME.match(name):
            raise ValueError(f"{kind} name {name!r}: names use letters, digits, '_' and '-' only")
        if name in self._names:
            raise ValueError(f"{kind} '{name}': the name is already used")
        self._names[name] = self._names.get(name, 0) + 1

    def size(self, name: str) -> int:
        """The size of population or source ``name``."""
        for kind, t, _ in self._tables:
            if kind in ("population", "source") and t["name"] == name:
                return int(t.get("size") or 1)
        raise KeyError(f"'{name}' is not a population or source of network '{self.name}'")

    def population(self, name: str, size: int | None = None, **keys: Any) -> str:
        """Adds ``size`` identical compartments; returns the name."""
        self._named("population", name)
        self._add("population", {"name": name, "size": size, **keys})
        return name

    def source(self, name: str, size: int | None = None, *, times: Iterable[int] | None = None,
               spikes: Iterable[tuple[int, int]] | np.ndarray | None = None) -> str:
        """Adds a spike source: every neuron at ``times``, and/or the
        ``(step, neuron)`` pairs of ``spikes`` (steps count from 1)."""
        self._named("source", name)
        t = None if times is None else [int(x) for x in times]
        s = None if spikes is None else np.asarray(spikes, dtype=np.int64).reshape(-1, 2).tolist()
        self._add("source", {"name": name, "size": size, "times": t, "spikes": s})
        return name

    def connect(self, source: str, target: str, weights: Any = None, *, pre: Any = None, post: Any = None,
                delays: Any = None, **keys: Any) -> None:
        """Connects ``source`` to ``target``.

        Without ``weights``/``pre``, a pattern: ``weight`` (or ``weight_mant``
        and ``weight_exp``), ``pattern`` and ``delay`` as in the netlist.

        With ``weights``: a dense array of shape (target size, source size),
        zeros being no synapse, or a ``scipy.sparse`` matrix of that shape,
        every stored entry a synapse. With ``pre``, ``post`` and ``weight``
        arrays (and optionally ``delays``): one synapse per element. The
        weights are physical unless ``weight_exp`` is given (then they are
        integer mantissas at that exponent); ``delay`` is the default delay.
        """
        entry = {"from": source, "to": target}
        index = sum(1 for k, _, _ in self._tables if k == "connection")
        if weights is not None and pre is not None:
            raise ValueError(f"connection {source} → {target}: give weights or pre/post arrays, not both")
        if weights is not None:
            entry["weights"] = self._weights_file(index, source, target, weights)
        elif pre is not None:
            if post is None or "weight" not in keys:
                raise ValueError(f"connection {source} → {target}: pre needs post and weight arrays")
            arrays = {"pre": np.asarray(pre), "post": np.asarray(post), "weight": np.asarray(keys.pop("weight"))}
            if delays is not None:
                arrays["delay"] = np.asarray(delays)
            n = {a.shape for a in arrays.values()}
            if len(n) != 1 or len(next(iter(n))) != 1:
                raise ValueError(f"connection {source} → {target}: pre, post, weight (and delays) must be 1-d "
                                 f"arrays of one length, not shapes {[a.shape for a in arrays.values()]}")
            buf = io.BytesIO()
            np.savez(buf, **arrays)
            entry["weights"] = self._add_file(f"c{index}_{source}_{target}.npz", buf.getvalue())
        elif delays is not None:
            raise ValueError(f"connection {source} → {target}: delays go with pre/post arrays")
        entry.update(keys)
        self._add("connection", entry)

    def _weights_file(self, index: int, source: str, target: str, w: Any) -> str:
        stem = f"c{index}_{source}_{target}"
        buf = io.BytesIO()
        if _is_sparse(w):
            import scipy.sparse

            if getattr(w, "format", None) not in ("coo", "csr", "csc"):
                w = w.tocoo()
            scipy.sparse.save_npz(buf, w)
            return self._add_file(stem + ".npz", buf.getvalue())
        a = np.asarray(w)
        if a.ndim != 2:
            raise ValueError(f"connection {source} → {target}: a weight matrix is 2-d (target size, source size), "
                             f"not shape {a.shape}")
        np.save(buf, a)
        return self._add_file(stem + ".npy", buf.getvalue())

    def _add_file(self, name: str, data: bytes) -> str:
        name = re.sub(r"[^A-Za-z0-9_.\-]", "_", name)
        self._files[name] = data
        return name

    def input(self, name: str, population: str) -> None:
        """A bias port the host writes (``name[i]`` for larger populations)."""
        self._add("input", {"name": name, "population": population})

    def output(self, name: str, population: str) -> None:
        """A spike probe the host reads."""
        self._add("output", {"name": name, "population": population})

    def joint(self, **ports: str | list[str] | list[int]) -> None:
        """Which ports carry one arm joint (``error_pos`` …, or ``prefix``);
        ``extensor`` and ``flexor`` may list several motor units, and
        ``extensor_steps`` and ``flexor_steps`` how many angle steps one
        spike of each makes (1 each unless given)."""
        self._add("joint", dict(ports))

    def instance(self, name: str, netlist: str | os.PathLike) -> None:
        """Includes a netlist file with its names prefixed by ``name.``."""
        self._add("instance", {"name": name, "netlist": os.fspath(netlist)})

    # ---- output -----------------------------------------------------------

    def to_toml(self) -> str:
        """The netlist's text."""
        return self._layout()[0]

    def _layout(self) -> tuple[str, list[tuple[int, int, str, str]]]:
        """The text, and per table its (first line, last line, kind, origin)."""
        order = ["instance", "population", "source", "connection", "input", "output", "joint"]
        parts = [_table("network", self.settings)]
        spans = []
        line = parts[0].count("\n") + 2  # tables are separated by a blank line
        for kind in order:
            for k, t, origin in self._tables:
                if k == kind:
                    text = _table(kind, t)
                    n = text.count("\n")
                    spans.append((line, line + n - 1, kind, origin))
                    parts.append(text)
                    line += n + 1
        return "\n".join(parts), spans

    def files(self) -> dict[str, bytes]:
        """The weight files the netlist names, by file name."""
        return dict(self._files)

    def save(self, directory: str | os.PathLike, filename: str | None = None) -> Path:
        """Writes the netlist and its weight files into ``directory``;
        returns the netlist's path (``netlist compile`` takes it)."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        for name, data in self._files.items():
            (d / name).write_bytes(data)
        path = d / (filename or f"{self.name}.toml")
        path.write_text(self.to_toml())
        return path

    def compile(self, base: str | os.PathLike | None = None):
        """Compiles to an :class:`chipemu.Image` (instances resolve relative
        to ``base``, default the working directory)."""
        from . import _chipemu

        text, spans = self._layout()
        try:
            return _chipemu.compile(text, files=self._files, base=None if base is None else os.fspath(base))
        except _chipemu.NetlistError as e:
            # Errors in the generated text name its line: add the builder
            # call that wrote that table.
            for first, last, kind, origin in spans:
                if getattr(e, "file", None) == "<text>" and first <= getattr(e, "line", 0) <= last:
                    e.origin = origin
                    e.args = (f"{e.args[0]} (the {kind} added at {origin})",)
                    break
            raise

    def __repr__(self) -> str:
        counts = {}
        for k, _, _ in self._tables:
            counts[k] = counts.get(k, 0) + 1
        return f"<chipemu.Network '{self.name}': " + ", ".join(f"{v} {k}(s)" for k, v in counts.items()) + ">"

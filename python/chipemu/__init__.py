"""chipemu from Python: a bit-accurate emulator of a Loihi-class neuromorphic
chip, its netlist compiler, the simulated arms and the host–chip link.

>>> import chipemu
>>> net = chipemu.Network("demo")
>>> net.source("kick", times=[1, 5, 9])
>>> net.population("out", decay_u=1024, decay_v=256, vth_mant=100)
>>> net.connect("kick", "out", weight_mant=100, weight_exp=2)
>>> chip = chipemu.Chip(net.compile())
>>> probes = chip.run(20, probe=["out"])
>>> probes["v"].shape
(20, 1)

Everything runs in the Rust crates; this package adds the network builder
(:class:`Network`) and NIR import (:mod:`chipemu.nir`).
"""

from ._chipemu import (
    ChipError,
    Chip,
    EmbeddedLink,
    Image,
    IpcLink,
    LinkError,
    NetlistError,
    __version__,
    benchmark_network,
    controllers,
    experiment,
    go_gain,
    go_rise_ms,
    joint_biases,
    reacher_twitch,
    run,
    shipped,
    shipped_netlist,
)
from ._chipemu import compile as _compile
from .network import Network

__all__ = [
    "Chip",
    "ChipError",
    "EmbeddedLink",
    "Image",
    "IpcLink",
    "LinkError",
    "NetlistError",
    "Network",
    "__version__",
    "benchmark_network",
    "compile",
    "controllers",
    "experiment",
    "go_gain",
    "go_rise_ms",
    "joint_biases",
    "reacher_twitch",
    "run",
    "shipped",
    "shipped_netlist",
]


def compile(netlist, files=None, base=None):
    """Compiles a netlist to an :class:`Image`.

    ``netlist`` is a path (``str`` or ``os.PathLike``), TOML text, or a
    :class:`Network`. ``files`` maps the file names the netlist refers to
    (``weights = "w.npz"``) to their bytes; other names are read from disk,
    relative to the netlist (or to ``base`` for text). Raises
    :class:`NetlistError` with ``file``, ``line``, ``column``, ``element`` and
    ``rule``.
    """
    if isinstance(netlist, Network):
        return netlist.compile()
    return _compile(netlist, files=files, base=None if base is None else str(base))

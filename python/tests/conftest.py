"""Shared fixtures: the workspace's binaries (built by `cargo build`) and a
`chipemu serve` on a board of its own."""

import os
import subprocess
import time
import uuid
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def binary(name: str) -> Path:
    """The workspace binary `name`: $CHIPEMU_BIN_DIR, else target/debug or
    target/release, whichever is newer."""
    dirs = [Path(os.environ["CHIPEMU_BIN_DIR"])] if "CHIPEMU_BIN_DIR" in os.environ else [
        ROOT / "target" / "debug", ROOT / "target" / "release"]
    found = [d / name for d in dirs if (d / name).exists()]
    if not found:
        raise RuntimeError(f"{name} is not built; run `cargo build --workspace --bins` first (looked in {dirs})")
    return max(found, key=lambda p: p.stat().st_mtime)


@pytest.fixture
def golden() -> Path:
    return ROOT / "compiler" / "tests" / "golden"


@pytest.fixture
def server(tmp_path):
    """A `chipemu serve` on a unique board; yields the board name and
    stops the server afterwards."""
    board = f"pytest-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    proc = subprocess.Popen([str(binary("chipemu")), "serve", "--board", board],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    # The services exist once a link connects.
    import chipemu

    probe_image = tmp_path / "probe.img"
    chipemu.shipped("one_joint").save(str(probe_image))
    deadline = time.monotonic() + 10
    while True:
        try:
            link = chipemu.IpcLink(board, str(probe_image), load=False)
            del link
            break
        except chipemu.LinkError:
            if proc.poll() is not None or time.monotonic() > deadline:
                proc.kill()
                raise RuntimeError(f"chipemu serve did not come up: {proc.stderr.read().decode()}")
            time.sleep(0.05)
    yield board
    proc.terminate()
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()

"""The package as users meet it: the stubs name what the module has, every
public name has a docstring, and docs/python.md's examples run."""

import ast
import os
import re
from pathlib import Path

import chipemu
from chipemu import _chipemu

STUBS = Path(chipemu.__file__).with_name("_chipemu.pyi")
ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", ROOT / "docs" / "python.md"]


def test_stubs_and_module_name_the_same_things():
    tree = ast.parse(STUBS.read_text())
    stubbed = {n.name for n in tree.body if isinstance(n, (ast.ClassDef, ast.FunctionDef))}
    stubbed |= {t.id for n in tree.body if isinstance(n, ast.AnnAssign) for t in [n.target]}
    stubbed -= {"_Link"}
    public = {n for n in dir(_chipemu) if not n.startswith("_") or n == "__version__"}
    assert public == stubbed - {"Address", "Compartment", "ProbeTarget", "Field"}
    for cls in [n for n in tree.body if isinstance(n, ast.ClassDef) and n.name != "_Link"]:
        methods = {m.name for m in cls.body if isinstance(m, ast.FunctionDef)} - {"__init__"}
        for m in methods:
            assert hasattr(getattr(_chipemu, cls.name), m), f"{cls.name}.{m} is stubbed but missing"


def test_every_public_name_is_documented():
    for name in chipemu.__all__:
        obj = getattr(chipemu, name)
        if callable(obj):
            assert (obj.__doc__ or "").strip(), f"chipemu.{name} has no docstring"


def test_the_docs_examples_run(tmp_path):
    """Every ```python block of the README and docs/python.md, in order, one
    scope per page (```py blocks need a server and are not run)."""
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        for doc in DOCS:
            blocks = re.findall(r"```python\n(.*?)```", doc.read_text(), re.S)
            assert blocks, f"{doc.name} has python examples"
            scope: dict = {}
            for b in blocks:
                exec(compile(b, str(doc), "exec"), scope)
    finally:
        os.chdir(cwd)

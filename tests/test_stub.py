"""The type stub ``_core.pyi`` names exactly what the extension module has.

A cheap stand-in for ``python -m mypy.stubtest nurbsray._core`` (which
also checks signatures, but takes a minute): a name the extension gains
or loses without the stub is caught here.
"""

from __future__ import annotations

import ast
from pathlib import Path

import nurbsray
from nurbsray import _core

STUB = Path(nurbsray.__file__).with_name("_core.pyi")


def _stub() -> ast.Module:
    return ast.parse(STUB.read_text())


def _stub_all() -> set:
    for node in _stub().body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            return {ast.literal_eval(e) for e in node.value.elts}  # type: ignore[attr-defined]
    raise AssertionError("_core.pyi has no __all__")


def _stub_defined() -> set:
    out = set()
    for node in _stub().body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            out.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out.add(node.target.id)
    return out


def test_stub_all_lists_every_public_name_of_the_extension() -> None:
    public = {n for n in dir(_core) if not n.startswith("__")}
    assert _stub_all() == public


def test_stub_defines_every_name_it_exports() -> None:
    assert _stub_all() <= _stub_defined()

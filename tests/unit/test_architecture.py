"""The layers of granflow, checked on the source itself (every import, at any depth).

- ``continuum/`` and ``dem/`` hold models: they import no run layer, no I/O, no study, no CLI,
  no xarray and no matplotlib (issue 13: the runs own writers, Datasets and figures).
- ``closures/`` imports no solver either.
- No source file or README points outside the repository (docs live in ``docs/``).
"""
from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src" / "granflow"
REPO = SRC.parents[1]

FORBIDDEN = {
    "continuum": ("granflow.io", "granflow.api", "granflow.runs", "granflow.studies", "granflow.cli", "xarray",
                  "matplotlib"),
    "dem": ("granflow.io", "granflow.api", "granflow.runs", "granflow.studies", "granflow.cli", "xarray",
            "matplotlib"),
    "closures": ("granflow.io", "granflow.api", "granflow.runs", "granflow.studies", "granflow.cli",
                 "granflow.continuum", "granflow.dem", "granflow.simulation", "xarray", "matplotlib"),
}


def imports_of(path: Path) -> list[tuple[int, str]]:
    """Every module a file imports (absolute names; relative imports resolved), with its line."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = ".".join(path.relative_to(SRC.parent).with_suffix("").parts[:-1])
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            found.append((node.lineno, base))
            found += [(node.lineno, f"{base}.{alias.name}") for alias in node.names]
    return found


def _violations(layer: str) -> list[str]:
    bad = []
    for path in sorted((SRC / layer).rglob("*.py")):
        for line, name in imports_of(path):
            for prefix in FORBIDDEN[layer]:
                if name == prefix or name.startswith(prefix + "."):
                    bad.append(f"{path.relative_to(SRC)}:{line} imports {name}")
    return bad


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_layer_imports_nothing_it_must_not(layer):
    assert _violations(layer) == []


def test_the_import_walk_sees_a_violation(tmp_path, monkeypatch):
    """The walk itself: a planted import (inside a function, relative form) is found."""
    fake = tmp_path / "granflow" / "dem"
    fake.mkdir(parents=True)
    (fake / "planted.py").write_text("def f():\n    from ..io import netcdf\n    import xarray as xr\n")
    monkeypatch.setattr(sys.modules[__name__], "SRC", tmp_path / "granflow")
    names = [n for _, n in imports_of(fake / "planted.py")]
    assert "granflow.io" in names and "xarray" in names
    assert any("imports granflow.io" in v for v in _violations("dem"))


OUTSIDE = re.compile(r"\.\./shared|(?<!docs/)\b(?:DESIGN|NUMERICS)\.md")


def test_no_source_file_points_outside_the_repository():
    files = list(SRC.rglob("*.py")) + list(SRC.rglob("*.toml")) + [REPO / "README.md"]
    files += list((REPO / "cases").glob("*.toml"))
    bad = [f"{p.relative_to(REPO)}:{i}" for p in files for i, line in enumerate(p.read_text().splitlines(), 1)
           if OUTSIDE.search(line)]
    assert bad == []

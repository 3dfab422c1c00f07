"""Run a case: ``run(case) -> xarray.Dataset`` and ``run_to_directory(case, out_dir)``.

Each case kind has a runner, ``run_case(case, options) -> xarray.Dataset``, registered with
``register_runner`` (or named in ``_RUNNER_MODULES`` so its module, and numba, load lazily),
and optionally a figure function ``figure(ds, path)``.
"""
from __future__ import annotations

import hashlib
import importlib
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import xarray as xr

from granflow.errors import InputError


@dataclass(frozen=True)
class RunOptions:
    """How to run: where checkpoints go, whether to resume from them, progress display."""

    checkpoint_dir: Path | None = None
    resume: bool = False
    quiet: bool = True


@dataclass(frozen=True)
class Runner:
    kind: str
    run_case: Callable
    figure: Callable | None = None
    stem: str = "result"


_RUNNERS: dict[str, Runner] = {}
_RUNNER_MODULES = {
    "couette": "granflow.continuum.couette1d",
    "couette_dem": "granflow.dem.run",
    "bin": "granflow.continuum.bin2d",
}


def register_runner(kind: str, figure: Callable | None = None, stem: str = "result"):
    """Decorator: register ``run_case(case, options)`` for case ``kind``."""

    def decorator(func: Callable) -> Callable:
        _RUNNERS[kind] = Runner(kind, func, figure, stem)
        return func

    return decorator


def runner(kind: str) -> Runner:
    if kind not in _RUNNERS and kind in _RUNNER_MODULES:
        importlib.import_module(_RUNNER_MODULES[kind])
    if kind not in _RUNNERS:
        raise InputError(f"kind = {kind!r}: no solver for this case kind; available: {', '.join(sorted(_RUNNER_MODULES))}")
    return _RUNNERS[kind]


def case_hash(case) -> str:
    """A short hash of the resolved case: names cached runs and guards checkpoints."""
    from granflow.io.case import case_json

    return hashlib.sha256(case_json(case).encode()).hexdigest()[:16]


def run(case, *, checkpoint_dir=None, resume=False, quiet=True) -> xr.Dataset:
    """Run ``case`` (a model, path or dict) and return its result Dataset (nothing written,
    unless ``checkpoint_dir`` is given)."""
    from granflow.io.case import load_case

    case = load_case(case)
    options = RunOptions(Path(checkpoint_dir) if checkpoint_dir else None, resume, quiet)
    return runner(case.kind).run_case(case, options)


def run_to_directory(case, out_dir=None, *, resume=False, quiet=False) -> list[Path]:
    """Run ``case`` and write ``<stem>.nc`` and its figure into ``out_dir`` (default
    ``results/<case name>``). Checkpoints go to ``out_dir/checkpoints`` and are removed after
    a run that finished; a failed run keeps them (and the last good state) for ``resume``."""
    from granflow.io.case import load_case
    from granflow.io.netcdf import write_dataset

    case = load_case(case)
    r = runner(case.kind)
    out_dir = Path(out_dir) if out_dir else Path("results") / case.name
    ckpt = out_dir / "checkpoints"
    ds = r.run_case(case, RunOptions(ckpt, resume, quiet))
    paths = [write_dataset(ds, out_dir / f"{r.stem}.nc")]
    if r.figure is not None:
        paths.append(r.figure(ds, out_dir / f"{r.stem}.png"))
    if ckpt.exists():
        shutil.rmtree(ckpt)
    return paths

"""Run a case: ``run(case) -> xarray.Dataset`` and ``run_to_directory(case, out_dir)``.

The public entry points; the run layer itself is ``granflow.runs``.
"""
from __future__ import annotations

from pathlib import Path

from granflow.runs import RunOptions, case_hash, run_spec, run_to_directory as _run_to_directory

__all__ = ["RunOptions", "case_hash", "run", "run_to_directory", "run_spec"]


def run(case, *, checkpoint_dir=None, resume=False, quiet=True):
    """Run ``case`` (a model, path or dict) and return its result Dataset (nothing written,
    unless ``checkpoint_dir`` is given)."""
    from granflow.io.case import load_case
    from granflow.runs import run_case

    case = load_case(case)
    return run_case(case, RunOptions(Path(checkpoint_dir) if checkpoint_dir else None, resume, quiet))


def run_to_directory(case, out_dir=None, *, resume=False, quiet=False) -> list[Path]:
    """Run ``case`` and write its Dataset and figure into ``out_dir`` (``granflow.runs``)."""
    from granflow.io.case import load_case

    return _run_to_directory(load_case(case), out_dir, resume=resume, quiet=quiet)

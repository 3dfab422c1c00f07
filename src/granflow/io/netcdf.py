"""NetCDF output through xarray and h5netcdf, with provenance, written atomically."""
from __future__ import annotations

import datetime as _dt
import subprocess
from functools import lru_cache
from pathlib import Path

import xarray as xr

from granflow.io.atomic import atomic_path


@lru_cache(maxsize=1)
def git_commit() -> str:
    """The git commit of the source tree granflow runs from, or "" outside a repository."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5,
                             cwd=Path(__file__).resolve().parent)
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""


def provenance_attrs(case) -> dict[str, str]:
    """Attributes every output carries: the resolved case, package version, git commit, time."""
    from granflow import __version__
    from granflow.io.case import case_json

    return {"case": case_json(case), "case_kind": case.kind, "case_name": getattr(case, "name", ""),
            "granflow_version": __version__, "git_commit": git_commit(),
            "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}


def write_dataset(ds: xr.Dataset, path: str | Path) -> Path:
    """Write ``ds`` to ``path`` (NetCDF4 via h5netcdf) under a temporary name, then rename."""
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, engine="h5netcdf")
    return Path(path)


def read_dataset(path: str | Path) -> xr.Dataset:
    """Read a NetCDF file written by granflow into memory."""
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()

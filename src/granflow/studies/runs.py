"""Running a study's independent cases: cached by a hash of the resolved case, in parallel
through dask.distributed (a local cluster by default, or an existing scheduler).

A finished run is the NetCDF file ``<cache>/<kind>-<name>-<hash>.nc``; a rerun of the study
reuses it. An interrupted run resumes from its checkpoint folder ``<cache>/<hash>.ckpt``.
"""
from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

from granflow.api import case_hash


def cached_path(case, cache_dir) -> Path:
    """Where the result of ``case`` lives in ``cache_dir``."""
    return Path(cache_dir) / f"{case.kind}-{case.name}-{case_hash(case)}.nc"


def run_one(case_data: dict, cache_dir: str) -> str:
    """Run one case (given as plain data, so it travels to a worker) unless cached."""
    from granflow.api import run
    from granflow.io.case import load_case
    from granflow.io.netcdf import write_dataset

    case = load_case(case_data)
    path = cached_path(case, cache_dir)
    if path.exists():
        return str(path)
    ckpt = Path(cache_dir) / f"{case_hash(case)}.ckpt"
    t0 = time.perf_counter()
    ds = run(case, checkpoint_dir=ckpt, resume=True, quiet=True)
    ds.attrs["run_wall_time_s"] = time.perf_counter() - t0
    write_dataset(ds, path)
    shutil.rmtree(ckpt, ignore_errors=True)
    return str(path)


def run_many(cases, cache_dir, scheduler: str | None = None, progress: bool = True,
             description: str = "runs") -> list[Path]:
    """Results of ``cases`` (in order), running the missing ones in parallel.

    ``cache_dir``: one folder for all, or a list with one folder per case (so that several
    studies can send their runs out together). ``scheduler``: address of an existing dask
    scheduler; None starts a local cluster with one single-threaded worker process per core
    (at most one per missing run). With a single missing run, or none, no cluster is started.
    """
    dirs = [Path(d) for d in cache_dir] if isinstance(cache_dir, (list, tuple)) else [Path(cache_dir)] * len(cases)
    for d in set(dirs):
        d.mkdir(parents=True, exist_ok=True)
    paths = [cached_path(c, d) for c, d in zip(cases, dirs)]
    missing = [(c, d) for c, d, p in zip(cases, dirs, paths) if not p.exists()]
    if not missing:
        return paths
    if len(missing) == 1 and scheduler is None:
        (case, folder), = missing
        _with_progress([lambda: run_one(case.model_dump(mode="json"), str(folder))], progress, description)
        return paths

    from dask.distributed import Client, LocalCluster, as_completed

    if scheduler:
        client = Client(scheduler)
        cluster = None
    else:
        workers = max(1, min(len(missing), os.cpu_count() or 1))
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        # longest first (DEM before continuum), so a short run never waits behind it at the end
        missing.sort(key=lambda cd: cd[0].kind != "couette_dem")
        futures = [client.submit(run_one, c.model_dump(mode="json"), str(d), pure=False) for c, d in missing]
        bar = _Bar(len(futures), description) if progress else None
        for fut in as_completed(futures):
            fut.result()  # re-raises a failed run's error here
            if bar:
                bar.advance()
        if bar:
            bar.close()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return paths


def _with_progress(jobs, progress, description):
    bar = _Bar(len(jobs), description) if progress else None
    for job in jobs:
        job()
        if bar:
            bar.advance()
    if bar:
        bar.close()


class _Bar:
    """Runs done / total, with elapsed time (rich)."""

    def __init__(self, total, description):
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self.progress = Progress(TextColumn(description), BarColumn(), MofNCompleteColumn(),
                                 TimeElapsedColumn(), transient=True)
        self.task = self.progress.add_task(description, total=total)
        self.progress.start()

    def advance(self):
        self.progress.advance(self.task)

    def close(self):
        self.progress.stop()

"""Running a study's independent cases: cached by a hash of the resolved case, in parallel
through dask.distributed (a local cluster by default, or an existing scheduler).

A finished run is the NetCDF file ``<cache>/<kind>-<name>-<hash>.nc``; a rerun of the study
reuses it. An interrupted run resumes from its checkpoint folder ``<cache>/<hash>.ckpt``.

Nothing on disk is trusted: a cached file is used only if it opens and reads whole and the
case hash in its attributes (``case_hash``, or the hash of its resolved ``case``) is the hash
of the case asked for. A bad entry (truncated, garbled, another case's result) is said in one
line, moved aside to ``<name>.bad`` and computed again; so is a damaged checkpoint.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from granflow.api import case_hash


def cached_path(case, cache_dir) -> Path:
    """Where the result of ``case`` lives in ``cache_dir``."""
    return Path(cache_dir) / f"{case.kind}-{case.name}-{case_hash(case)}.nc"


def _say(text: str) -> None:
    print(f"granflow: {text}", file=sys.stderr, flush=True)


def _move_aside(path: Path, why: str) -> None:
    bad = path.with_name(path.name + ".bad")
    try:
        os.replace(path, bad)
        where = f"moved to {bad.name}"
    except OSError as exc:
        try:
            path.unlink()
            where = f"removed (could not be moved: {exc.strerror})"
        except OSError:
            where = "left in place (could neither be moved nor removed)"
    _say(f"cache: {str(path)!r} {why}: {where}, computing it again")


def entry_problem(case, path) -> str | None:
    """None if the cached file at ``path`` is a whole result of ``case``, else what is wrong."""
    from granflow.io.netcdf import read_dataset

    try:
        ds = read_dataset(path)
    except Exception as exc:  # noqa: BLE001 - any damage: truncated, garbled, not NetCDF
        text = (getattr(exc, "strerror", None) or str(exc) or type(exc).__name__).splitlines()[0][:80]
        return f"cannot be read ({type(exc).__name__}: {text})"
    want = case_hash(case)
    have = ds.attrs.get("case_hash")
    if have is None and "case" in ds.attrs:  # written before the hash was stored: hash its case
        have = hashlib.sha256(str(ds.attrs["case"]).encode()).hexdigest()[:16]
    if have is None:
        return "carries no case (no case_hash or case attribute)"
    if have != want:
        other = ds.attrs.get("case_name", "")
        return f"holds another case's result (case hash {have}{f', case {other!r}' if other else ''}, not {want})"
    return None


def cached_result(case, cache_dir) -> Path | None:
    """The verified cached result of ``case`` in ``cache_dir``, or None (a bad entry is moved aside)."""
    path = cached_path(case, cache_dir)
    if not (path.exists() or path.is_symlink()):
        return None
    problem = entry_problem(case, path)
    if problem is None:
        return path
    _move_aside(path, problem)
    return None


def _check_checkpoint(ckpt: Path) -> None:
    """Move a damaged checkpoint of the cache aside, so the run starts again instead of failing."""
    from granflow.errors import InputError
    from granflow.io.checkpoint import load_checkpoint

    if not ckpt.is_dir():
        return
    for f in sorted(ckpt.glob("*.npz")):
        try:
            load_checkpoint(f)
        except InputError:
            _move_aside(f, "is a damaged checkpoint")


#: the file by which ``run_many`` tells the runs in its worker processes that Ctrl-C was pressed
STOP_NAME = ".interrupt"


def _interrupted(n_saved: int, n_runs: int, cache_dirs, n_finished: int = 0) -> Exception:
    from granflow.errors import RunInterrupted

    where = ", ".join(sorted({str(d) for d in cache_dirs}))
    return RunInterrupted(f"study interrupted: of {n_runs} runs to do, {n_finished} finished (cached) and "
                          f"{n_saved} saved a checkpoint (<case hash>.ckpt in {where}); the same study command "
                          f"continues from there")


@dataclass(frozen=True)
class RunFailed:
    """A run that stopped with ``RunAborted`` (its model failed: a time step that collapsed, a
    solve that diverged), in place of its result when a study records failures. Its checkpoint
    stays, so the next study run resumes it and meets the same failure or, after a fix, not."""

    case_name: str
    message: str


def run_one(case_data: dict, cache_dir: str, record_failure: bool = False):
    """Run one case (given as plain data, so it travels to a worker) unless cached; the path of
    its result, or None if it was interrupted (Ctrl-C of the study) after saving a checkpoint.
    With ``record_failure`` a run that aborts returns a ``RunFailed`` instead of raising."""
    from granflow.api import run
    from granflow.errors import RunAborted
    from granflow.io.case import load_case
    from granflow.io.netcdf import write_dataset

    case = load_case(case_data)
    path = cached_result(case, cache_dir)
    if path is not None:
        return str(path)
    path = cached_path(case, cache_dir)
    ckpt = Path(cache_dir) / f"{case_hash(case)}.ckpt"
    _check_checkpoint(ckpt)
    t0 = time.perf_counter()
    from granflow.simulation import watch_stop_file

    from granflow.errors import RunInterrupted

    with watch_stop_file(Path(cache_dir) / STOP_NAME):   # a Ctrl-C of the study (see run_many)
        try:
            ds = run(case, checkpoint_dir=ckpt, resume=True, quiet=True)
        except RunInterrupted:
            return None   # its checkpoint is saved (not an error: no worker traceback)
        except RunAborted as exc:
            if not record_failure:
                raise
            return RunFailed(case.name, str(exc).splitlines()[0][:300])
    ds.attrs["run_wall_time_s"] = time.perf_counter() - t0
    ds.attrs["case_hash"] = case_hash(case)  # what the cache checks on every reuse
    write_dataset(ds, path)
    shutil.rmtree(ckpt, ignore_errors=True)
    return str(path)


def _cost_text(cases, scheduler) -> str:
    """``; roughly a-b min of work ...`` for the runs still to do, from each kind's measured
    speed (``granflow.runs`` estimates), or "" where a kind has none. On n workers the wall
    time is at least the longest run's (a run does not split across workers) and at least the
    work over n."""
    import os

    from granflow.runs import run_spec

    lo = hi = 0.0
    longest = (0.0, 0.0)
    for case in cases:
        est = run_spec(case.kind).estimate
        if est is None:
            return ""
        a, b = est(case)
        lo, hi = lo + a, hi + b
        longest = (max(longest[0], a), max(longest[1], b))
    if not cases:
        return ""
    workers = 1 if scheduler else max(1, min(len(cases), os.cpu_count() or 1))
    wall_lo, wall_hi = max(lo / workers, longest[0]), max(hi / workers, longest[1])
    return (f"; roughly {lo / 60:.1f}-{hi / 60:.1f} min of work (measured speeds of this machine class), "
            f"{wall_lo / 60:.1f}-{wall_hi / 60:.1f} min on {workers} worker{'s' if workers > 1 else ''}"
            if not scheduler else f"; roughly {lo / 60:.1f}-{hi / 60:.1f} min of work")


def run_many(cases, cache_dir, scheduler: str | None = None, progress: bool = True,
             description: str = "runs", record_failures: bool = False) -> list:
    """Results of ``cases`` (in order), running the missing ones in parallel.

    ``record_failures``: a run that aborts (``RunAborted``) gives a ``RunFailed`` in its place
    instead of stopping the study (a model that cannot run a case is a result of a comparison).

    ``cache_dir``: one folder for all, or a list with one folder per case (so that several
    studies can send their runs out together). ``scheduler``: address of an existing dask
    scheduler; None starts a local cluster with one single-threaded worker process per core
    (at most one per missing run). With a single missing run, or none, no cluster is started.
    """
    dirs = [Path(d) for d in cache_dir] if isinstance(cache_dir, (list, tuple)) else [Path(cache_dir)] * len(cases)
    for d in set(dirs):
        d.mkdir(parents=True, exist_ok=True)
    paths = [cached_path(c, d) for c, d in zip(cases, dirs)]
    missing = [(c, d) for c, d in zip(cases, dirs) if cached_result(c, d) is None]
    if progress:
        _say(f"{description}: {len(cases)} runs, {len(cases) - len(missing)} cached, {len(missing)} to run"
             + _cost_text([c for c, _ in missing], scheduler))
    if not missing:
        return paths
    from granflow.runs.base import sigint_saves

    stops = [d / STOP_NAME for d in set(dirs)]
    for f in stops:
        f.unlink(missing_ok=True)
    if len(missing) == 1 and scheduler is None:
        (case, folder), = missing
        with sigint_saves():
            done = []
            _with_progress([lambda: done.append(run_one(case.model_dump(mode="json"), str(folder), record_failures))],
                           progress, description)
        if done[0] is None:
            raise _interrupted(1, 1, [folder])
        results = {case_hash(case): done[0]}
    else:
        with sigint_saves():
            try:
                results = _run_cluster(missing, dirs, stops, scheduler, progress, description, record_failures)
            finally:
                for f in stops:
                    f.unlink(missing_ok=True)
    return [results[h] if isinstance(results.get(h := case_hash(c)), RunFailed) else p for c, p in zip(cases, paths)]


def _run_cluster(missing, dirs, stops, scheduler, progress, description, record_failures=False):
    """``run_many``'s runs on a dask cluster. Its worker processes ignore SIGINT (they are
    started with it ignored); a Ctrl-C here writes the stop files, each run saves its
    checkpoint and stops, and the study ends with ``RunInterrupted``."""
    import signal
    import threading

    from dask.distributed import Client, LocalCluster, wait

    from granflow.simulation import interrupt_requested

    if scheduler:
        try:
            client = Client(scheduler, timeout=10)
        except (OSError, ValueError, TypeError) as exc:
            from granflow.errors import InputError

            raise InputError(f"--scheduler {scheduler!r}: cannot connect ({str(exc).splitlines()[0][:100]})") from None
        cluster = None
    else:
        workers = max(1, min(len(missing), os.cpu_count() or 1))
        # the worker processes inherit SIGINT ignored: a Ctrl-C reaches this process only
        main_thread = threading.current_thread() is threading.main_thread()
        handler = signal.signal(signal.SIGINT, signal.SIG_IGN) if main_thread else None
        try:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
        finally:
            if main_thread:
                signal.signal(signal.SIGINT, handler)
        client = Client(cluster)
    try:
        # longest first (DEM before continuum), so a short run never waits behind it at the end
        missing.sort(key=lambda cd: cd[0].kind != "couette_dem")
        futures = [client.submit(run_one, c.model_dump(mode="json"), str(d), record_failures, pure=False)
                   for c, d in missing]
        bar = _Bar(len(futures), description) if progress else None
        pending, stopping = set(futures), False
        while pending:
            try:
                done, pending = wait(pending, timeout=0.25, return_when="FIRST_COMPLETED")
            except TimeoutError:   # none finished in 0.25 s: look at the interrupt flag
                done = set()
            for fut in done:
                if fut.result() is None:   # re-raises a failed run's error here
                    stopping = True
                if bar:
                    bar.advance()
            if interrupt_requested() and not stopping:
                stopping = True
                for f in stops:   # runs not started yet stop after their first step
                    f.touch()
        if bar:
            bar.close()
        if stopping:
            saved = sum(1 for f in futures if f.result() is None)
            finished = len(futures) - saved
            raise _interrupted(saved, len(futures), dirs, finished)
        results = {case_hash(c): f.result() for (c, _), f in zip(missing, futures)}
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return results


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

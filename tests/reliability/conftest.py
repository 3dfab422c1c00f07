"""The reliability suite: every refusal is one line and exit 2, nothing half-done is left;
a run killed, interrupted or failed comes back whole with ``--resume``.

Each test records what it tried in ``TALLY`` (``record``); the totals are printed at the end
of the pytest run ("reliability: ..."), and the last test of the suite asserts that nothing
was accepted wrongly, no traceback escaped and no output was left behind. Interrupted runs
are counted apart (``record_run``: runs tried, identical after resume, runs lost).
"""
from __future__ import annotations

import sys
import traceback
from collections import Counter
from pathlib import Path

import pytest

TALLY: Counter = Counter()
PROBLEMS: list[str] = []
KEYS = ("inputs tried", "refused", "accepted wrongly", "tracebacks", "bad messages", "outputs left behind")

CASES_DIR = Path(__file__).resolve().parents[2] / "src" / "granflow" / "cases"


def record(what: str, outcome: str, detail: str = "") -> None:
    """Count one input: outcome is 'refused', 'accepted wrongly', 'tracebacks' or 'bad messages'."""
    TALLY["inputs tried"] += 1
    TALLY[outcome] += 1
    if outcome != "refused":
        PROBLEMS.append(f"{outcome}: {what}: {detail}".strip())


RUNS: Counter = Counter()
RUN_KEYS = ("runs tried", "identical after resume", "runs lost")


def record_run(what: str, identical: bool, detail: str = "") -> None:
    """Count one interrupted run (kill -9, SIGINT, a failure) and whether it came back whole."""
    RUNS["runs tried"] += 1
    RUNS["identical after resume" if identical else "runs lost"] += 1
    if not identical:
        PROBLEMS.append(f"run lost: {what}: {detail}".strip())


def left_behind(what: str, paths) -> None:
    for p in paths:
        TALLY["outputs left behind"] += 1
        PROBLEMS.append(f"output left behind: {what}: {p}")


def try_refusal(capsys, argv, needles=()) -> tuple[str, str]:
    """Run the CLI in-process on argv that must be refused; classify and record the outcome."""
    from granflow.cli import main

    what = " ".join(str(a) for a in argv)
    try:
        rc = main([str(a) for a in argv])
    except BaseException as exc:  # noqa: BLE001 - what escapes is what the suite counts
        capsys.readouterr()
        detail = "".join(traceback.format_exception_only(type(exc), exc)).strip()
        record(what, "tracebacks", detail)
        return "tracebacks", detail
    err = capsys.readouterr().err
    if rc != 2:
        record(what, "accepted wrongly", f"exit {rc}")
        return "accepted wrongly", err
    lines = err.strip().splitlines()
    if len(lines) != 1 or "Traceback" in err or not all(n in err for n in needles):
        record(what, "bad messages", f"{err.strip()!r} (wanted {list(needles)})")
        return "bad messages", err
    record(what, "refused")
    return "refused", err


def pytest_terminal_summary(terminalreporter):
    if TALLY["inputs tried"]:
        counts = ", ".join(f"{k} {TALLY[k]}" for k in KEYS)
        terminalreporter.write_line(f"reliability: {counts}")
        for p in PROBLEMS[:20]:
            terminalreporter.write_line(f"  {p}")
    if RUNS["runs tried"]:
        terminalreporter.write_line("reliability: " + ", ".join(f"{k} {RUNS[k]}" for k in RUN_KEYS))


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    """Run in an empty folder that has the shipped cases under ./cases."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "cases").symlink_to(CASES_DIR)
    return tmp_path


def snapshot(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}

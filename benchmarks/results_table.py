"""Benchmark records: one JSON object per line, and the Markdown pages generated from them.

``benchmarks/results.jsonl`` holds the benchmark rows (our figure, usually beside a peer's) and
``benchmarks/study_times.jsonl`` the whole-run timings of studies; ``RESULTS.md`` and
``STUDY_TIMES.md`` are generated from them by this script and are not edited by hand.

Run ``python3 benchmarks/results_table.py`` to regenerate both pages. A benchmark script
records a row with::

    from results_table import append_row
    append_row(benchmark="bin_discharge", case="S-S, uniform 8200 cells, ...", figure=66.0,
               unit="s wall per simulated s", peer=None, peer_figure=None, ratio=None,
               commit="945aef4", machine="x86_64, 2 cores", date="2026-12-16",
               command=".venv/bin/python benchmarks/bin.py", note="...")

Standard library only, so it runs with any Python 3.11 without the package installed.
"""
from __future__ import annotations

import datetime
import json
import platform
import os
import re
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results.jsonl"
STUDY_TIMES = HERE / "study_times.jsonl"

#: every row has exactly these keys, in this order
FIELDS = ("benchmark", "case", "figure", "unit", "peer", "peer_figure", "ratio", "commit",
          "machine", "date", "command", "note")

#: a path of a machine: a token starting with "/", "~/" or a drive letter (after a space,
#: "=", ":" or a quote), e.g. "/srv/granflow/results" or "PYTHONPATH=/home/x/src"
_ABSOLUTE = re.compile(r"""(^|[\s=:"'(,])(/|~/|[A-Za-z]:[\\/])""")
_COMMIT = re.compile(r"^[0-9a-f]{7,40}$")

PAGES = {
    RESULTS: ("RESULTS.md", "Benchmark results",
              "Our figure on a case, beside a peer's where there is one (`benchmarks/*.py`)."),
    STUDY_TIMES: ("STUDY_TIMES.md", "Study run times",
                  "Wall time of whole runs of a study, collected after the study by "
                  "`benchmarks/bin_study_times.py`; the runs shared the machine with each other."),
}


class RowError(ValueError):
    """A row that does not follow the schema."""


def _number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _figure_or_range(x):
    """A number, or a [low, high] pair of numbers (a peer quoted as a range)."""
    if _number(x):
        return True
    return isinstance(x, list) and len(x) == 2 and all(_number(v) for v in x) and x[0] <= x[1]


def is_absolute_command(command: str) -> bool:
    """True if ``command`` holds a path of a machine (absolute or home-relative)."""
    return bool(_ABSOLUTE.search(command))


def validate(row: dict) -> dict:
    """Check one row against the schema; return it with its keys in schema order."""
    if not isinstance(row, dict):
        raise RowError(f"a row must be an object, got {type(row).__name__}")
    missing = [k for k in FIELDS if k not in row]
    extra = [k for k in row if k not in FIELDS]
    if missing or extra:
        raise RowError(f"row keys: missing {missing}, unknown {extra}; allowed exactly {list(FIELDS)}")
    for key in ("benchmark", "case", "unit", "machine"):
        if not isinstance(row[key], str) or not row[key].strip():
            raise RowError(f"{key} = {row[key]!r}: a non-empty string")
    if not _number(row["figure"]):
        raise RowError(f"figure = {row['figure']!r}: a number")
    peer = row["peer"]
    if peer is None:
        if row["peer_figure"] is not None or row["ratio"] is not None:
            raise RowError("peer is null: peer_figure and ratio must be null too")
    else:
        if not isinstance(peer, str) or not peer.strip():
            raise RowError(f"peer = {peer!r}: a name, or null")
        if not _figure_or_range(row["peer_figure"]):
            raise RowError(f"peer_figure = {row['peer_figure']!r}: a number or [low, high]")
        if row["ratio"] is not None and not _figure_or_range(row["ratio"]):
            raise RowError(f"ratio = {row['ratio']!r}: figure / peer_figure, a number or [low, high], or null")
    if row["commit"] is not None and not (isinstance(row["commit"], str) and _COMMIT.match(row["commit"])):
        raise RowError(f"commit = {row['commit']!r}: a git hash (7-40 hex digits), or null")
    date = row["date"]
    try:
        ok = isinstance(date, str) and len(date) == 10 and datetime.date.fromisoformat(date).isoformat() == date
    except ValueError:
        ok = False
    if not ok:
        raise RowError(f"date = {date!r}: an ISO date YYYY-MM-DD")
    command = row["command"]
    if command is not None:
        if not isinstance(command, str) or not command.strip():
            raise RowError(f"command = {command!r}: a string, or null")
        if is_absolute_command(command):
            raise RowError(f"command = {command!r}: paths must be relative to the repository root")
    if row["note"] is not None and not isinstance(row["note"], str):
        raise RowError(f"note = {row['note']!r}: a string, or null")
    return {k: row[k] for k in FIELDS}


def read_rows(path: Path = RESULTS) -> list[dict]:
    """All rows of a .jsonl file, validated, in file (chronological) order."""
    rows = []
    for n, line in enumerate(Path(path).read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip():
            continue
        try:
            rows.append(validate(json.loads(line)))
        except (json.JSONDecodeError, RowError) as exc:
            raise RowError(f"{Path(path).name} line {n}: {exc}") from None
    return rows


# --------------------------------------------------------------------------- rendering
def _fmt(x) -> str:
    if x is None:
        return ""
    if isinstance(x, list):
        return "-".join(_fmt(v) for v in x)
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return f"{x:g}"


def _cell(text) -> str:
    return "" if text is None else str(text).replace("|", "\\|").replace("\n", " ")


def latest(rows: list[dict]) -> list[dict]:
    """The newest row of each (benchmark, case): the latest date, and of those the last in the
    file. Ordered by benchmark, then by first appearance of the case."""
    best, order = {}, []
    for i, r in enumerate(rows):
        key = (r["benchmark"], r["case"])
        if key not in best:
            order.append(key)
        if key not in best or (r["date"], i) >= (best[key][0]["date"], best[key][1]):
            best[key] = (r, i)
    order.sort(key=lambda k: k[0])
    return [best[k][0] for k in order]


def newest_first(rows: list[dict]) -> list[dict]:
    return [r for _, r in sorted(enumerate(rows), key=lambda t: (t[1]["date"], t[0]), reverse=True)]


HEADER_NOTES = """\
Columns: **figure** is ours, in **unit**; **peer** is the other code measured (or quoted) on the
same case, with its **peer_figure** in the same unit; **ratio** = figure / peer_figure. So for a
time (`s`, `s wall per simulated s`, `ms per outer pass`) a ratio **below 1** means granflow is
faster; for a throughput (`M particle-steps/s`) a ratio **above 1** means granflow is faster.
A range `a-b` is a peer quoted as a range, and the ratio then spans both ends. **commit** is the
code that was measured: the one the row names, or for rows converted from the old hand-written
log, the last commit before the row's time (the note says which); blank where it could not be
found. Commands are run from the repository root."""


def render(rows: list[dict], path: Path = RESULTS) -> str:
    """The Markdown page of ``rows`` (the rows of ``path``)."""
    fname, title, intro = PAGES.get(Path(path).resolve(), (Path(path).stem + ".md", "Results", ""))
    src = Path(path).name
    cols = "| benchmark | case | figure | unit | peer | peer figure | ratio | commit | date | machine |"
    rule = "|---|---|---|---|---|---|---|---|---|---|"

    def line(r):
        return "| " + " | ".join(_cell(v) for v in (
            r["benchmark"], r["case"], _fmt(r["figure"]), r["unit"], r["peer"], _fmt(r["peer_figure"]),
            _fmt(r["ratio"]), r["commit"], r["date"], r["machine"])) + " |"

    out = [f"# {title}", "",
           f"<!-- GENERATED from benchmarks/{src} by benchmarks/results_table.py: do not edit by hand -->", "",
           intro, "", HEADER_NOTES, "",
           "## Latest figures", "",
           "Generated: the newest row of each (benchmark, case). Do not edit by hand; add rows with "
           "`append_row` (or edit the .jsonl) and run `python3 benchmarks/results_table.py`.", "",
           cols, rule]
    out += [line(r) for r in latest(rows)]
    out += ["", "## Full history (newest first)", ""]
    for r in newest_first(rows):
        out.append(f"- **{_cell(r['benchmark'])}**, {_cell(r['case'])}: {_fmt(r['figure'])} {_cell(r['unit'])}"
                   + (f"; {_cell(r['peer'])} {_fmt(r['peer_figure'])}, ratio {_fmt(r['ratio']) or 'n/a'}" if r["peer"] else "")
                   + f" | {r['date']} | {r['commit'] or 'commit unknown'} | {r['machine']}"
                   + (f" | `{r['command']}`" if r["command"] else " | no command")
                   + (f" | {_cell(r['note'])}" if r["note"] else ""))
    return "\n".join(out) + "\n"


def page_path(path: Path) -> Path:
    fname = PAGES.get(Path(path).resolve(), (Path(path).stem.upper() + ".md",))[0]
    return Path(path).resolve().parent / fname


def regenerate(path: Path = RESULTS) -> Path:
    """Write the page of ``path`` (RESULTS.md for results.jsonl) next to it; return its path."""
    page = page_path(path)
    tmp = page.with_suffix(".md.tmp")
    tmp.write_text(render(read_rows(path), path), encoding="utf-8")
    os.replace(tmp, page)
    return page


def machine() -> str:
    """This machine as the rows name it, e.g. "x86_64, 2 cores"."""
    return f"{platform.machine()}, {os.cpu_count()} cores"


def append_row(path: Path = RESULTS, **fields) -> dict:
    """Validate one row (all of ``FIELDS``), append it to ``path`` and regenerate its page.

    ``path`` defaults to results.jsonl; pass ``STUDY_TIMES`` for whole-run timings. Nothing is
    written if the row is refused (``RowError``).
    """
    row = validate(fields)
    path = Path(path)
    rows = read_rows(path) if path.exists() else []
    with open(path, "a", encoding="utf-8") as f:
        f.write(json.dumps(row) + "\n")
    rows.append(row)
    page = page_path(path)
    page.write_text(render(rows, path), encoding="utf-8")
    return row


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    paths = [Path(a) for a in args] or [RESULTS, STUDY_TIMES]
    for p in paths:
        try:
            print(regenerate(p))
        except RowError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

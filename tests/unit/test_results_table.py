"""benchmarks/results_table.py: the shipped records follow the schema, carry no machine paths,
the generated pages match them, and append_row refuses a bad row (issue 13 item 7)."""
from __future__ import annotations

import json

import pytest

from tests.benchmark_scripts import BENCH, load

rt = load("results_table")
RECORDS = [BENCH / "results.jsonl", BENCH / "study_times.jsonl"]


def _good_row(**changes):
    row = dict(benchmark="couette_steady", case="S-S, 200 cells", figure=0.3, unit="s", peer="scipy solve_bvp",
               peer_figure=4.8, ratio=0.0625, commit="945aef4", machine="x86_64, 2 cores", date="2026-12-16",
               command=".venv/bin/python benchmarks/couette.py", note="test row")
    row.update(changes)
    return row


@pytest.mark.parametrize("path", RECORDS, ids=lambda p: p.name)
def test_every_shipped_row_has_the_schema(path):
    lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip()]
    assert lines
    for n, line in enumerate(lines, 1):
        row = json.loads(line)
        assert tuple(row) == rt.FIELDS, (path.name, n)
        rt.validate(row)


@pytest.mark.parametrize("path", RECORDS, ids=lambda p: p.name)
def test_no_command_holds_a_machine_path(path):
    for row in rt.read_rows(path):
        if row["command"] is not None:
            assert not rt.is_absolute_command(row["command"]), row["command"]
            for prefix in ("/work/", "/home/", "/tmp/", "/Users/"):
                assert prefix not in row["command"], row["command"]


@pytest.mark.parametrize("path", RECORDS, ids=lambda p: p.name)
def test_generated_page_is_up_to_date(path):
    page = rt.page_path(path)
    assert page.read_text(encoding="utf-8") == rt.render(rt.read_rows(path), path), (
        f"{page.name} is stale: run python3 benchmarks/results_table.py")


def test_latest_table_takes_the_newest_row_of_each_case():
    rows = [rt.validate(_good_row(figure=0.5, date="2026-12-14")), rt.validate(_good_row(figure=0.4, date="2026-12-16")),
            rt.validate(_good_row(figure=0.45, date="2026-12-15"))]
    (only,) = rt.latest(rows)
    assert only["figure"] == 0.4
    assert [r["figure"] for r in rt.newest_first(rows)] == [0.4, 0.45, 0.5]


@pytest.mark.parametrize("command", ["/usr/bin/python benchmarks/bin.py", ".venv/bin/python benchmarks/bin_study_times.py /srv/granflow/results",
                                     "PYTHONPATH=/home/me/src python benchmarks/bin.py", "python ~/granflow/benchmarks/bin.py"])
def test_append_row_refuses_an_absolute_path(tmp_path, command):
    path = tmp_path / "results.jsonl"
    with pytest.raises(rt.RowError, match="relative"):
        rt.append_row(path, **_good_row(command=command))
    assert not path.exists()


@pytest.mark.parametrize("changes, match", [({"date": "2026-12-16 10:01"}, "ISO"), ({"commit": "HEAD"}, "git hash"),
                                            ({"peer": None}, "null"), ({"figure": "fast"}, "number")])
def test_append_row_refuses_other_bad_rows(tmp_path, changes, match):
    with pytest.raises(rt.RowError, match=match):
        rt.append_row(tmp_path / "results.jsonl", **_good_row(**changes))
    bad = _good_row()
    del bad["note"]
    with pytest.raises(rt.RowError, match="missing"):
        rt.append_row(tmp_path / "results.jsonl", **bad)


def test_append_row_appends_and_regenerates(tmp_path):
    path = tmp_path / "results.jsonl"
    rt.append_row(path, **_good_row(figure=0.5, date="2026-12-14"))
    rt.append_row(path, **_good_row(figure=0.4))
    assert len(rt.read_rows(path)) == 2
    page = (tmp_path / "RESULTS.md").read_text(encoding="utf-8")
    assert page == rt.render(rt.read_rows(path), path)
    latest = page.split("## Latest figures")[1].split("## Full history")[0]
    assert "| 0.4 |" in latest and "| 0.5 |" not in latest

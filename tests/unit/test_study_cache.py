"""Issue 14, item 3: the study cache trusts nothing on disk. A cached file is used only if it
reads whole and carries the hash of the case asked for; a truncated, garbled or foreign entry
is said in one line, moved aside to ``.bad`` and computed again."""
import os
import shutil

import numpy as np
import pytest

from granflow.api import case_hash
from granflow.io.case import load_case
from granflow.io.checkpoint import save_checkpoint
from granflow.io.netcdf import read_dataset, write_dataset
from granflow.studies.runs import cached_path, run_many


@pytest.fixture(scope="module")
def cases():
    return {m: load_case(f"cases/couette_{m}.toml", ["numerics.n_cells=40"]) for m in ("ss", "sro")}


@pytest.fixture
def cache(tmp_path, cases):
    for c in cases.values():
        run_many([c], tmp_path, progress=False)
    return tmp_path


def test_result_carries_its_case_hash(cache, cases):
    for c in cases.values():
        assert read_dataset(cached_path(c, cache)).attrs["case_hash"] == case_hash(c)


def test_a_good_entry_is_reused_untouched(cache, cases, capsys):
    path = cached_path(cases["ss"], cache)
    stamp = path.stat().st_mtime_ns
    assert run_many([cases["ss"]], cache, progress=False) == [path]
    assert path.stat().st_mtime_ns == stamp and "cache" not in capsys.readouterr().err


def test_an_entry_written_before_the_hash_attribute_is_still_trusted(cache, cases, capsys):
    """Older caches: the hash of the resolved case stored in attrs['case'] stands in."""
    path = cached_path(cases["ss"], cache)
    ds = read_dataset(path)
    del ds.attrs["case_hash"]
    write_dataset(ds, path)
    stamp = path.stat().st_mtime_ns
    run_many([cases["ss"]], cache, progress=False)
    assert path.stat().st_mtime_ns == stamp and "cache" not in capsys.readouterr().err


@pytest.mark.parametrize("damage", ["truncated", "empty", "garbled"])
def test_a_damaged_entry_is_moved_aside_and_recomputed(cache, cases, capsys, damage):
    path = cached_path(cases["ss"], cache)
    data = path.read_bytes()
    path.write_bytes({"truncated": data[: len(data) // 2], "empty": b"", "garbled": os.urandom(len(data))}[damage])
    run_many([cases["ss"]], cache, progress=False)
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "cannot be read" in err and ".bad" in err
    assert path.with_name(path.name + ".bad").exists()
    assert read_dataset(path).attrs["case_hash"] == case_hash(cases["ss"])


def test_a_foreign_entry_is_moved_aside_and_recomputed(cache, cases, capsys):
    """The S-R-O result copied over the S-S name must not be reported as S-S."""
    ss, sro = (cached_path(cases[m], cache) for m in ("ss", "sro"))
    shutil.copyfile(sro, ss)
    run_many([cases["ss"]], cache, progress=False)
    err = capsys.readouterr().err
    assert "another case's result" in err and "couette_sro" in err and len(err.strip().splitlines()) == 1
    ds = read_dataset(ss)
    assert ds.attrs["case_name"] == "couette_ss" and ds.attrs["case_hash"] == case_hash(cases["ss"])


def test_a_damaged_checkpoint_in_the_cache_is_moved_aside(tmp_path, cases, capsys):
    ckpt = tmp_path / f"{case_hash(cases['ss'])}.ckpt"
    ckpt.mkdir()
    save_checkpoint(ckpt / "checkpoint.npz", {"a": np.arange(10.0)})
    (ckpt / "checkpoint.npz").write_bytes((ckpt / "checkpoint.npz").read_bytes()[:50])
    run_many([cases["ss"]], tmp_path, progress=False)
    assert "damaged checkpoint" in capsys.readouterr().err
    assert read_dataset(cached_path(cases["ss"], tmp_path)).attrs["case_hash"] == case_hash(cases["ss"])


def test_the_count_line_before_the_runs(tmp_path, cases, capsys):
    run_many([cases["ss"]], tmp_path, progress=True, description="Couette runs")
    assert "Couette runs: 1 runs, 0 cached, 1 to run" in capsys.readouterr().err


def test_study_cost_line_sums_the_runs_still_to_do():
    """The line before a study's runs estimates their work from each kind's measured speed: a
    bin run costs cells x t_end x 0.007-0.035 s (two runs twice one)."""
    import granflow
    from granflow.studies.runs import _cost_text

    tiny = ["numerics.dy=0.02", "numerics.dy_fine=0.02", "geometry.height=0.2", "geometry.fill_height=0.14",
            "geometry.extension=0.04", "output.t_end=0.5"]
    case = granflow.load_case("cases/bin_ss.toml", tiny)
    cells = round(case.geometry.width / case.numerics.dx) * round((0.2 + 0.04) / 0.02)
    one = _cost_text([case], scheduler="tcp://x")
    two = _cost_text([case, case], scheduler="tcp://x")
    assert one == f"; roughly {0.007 * cells * 0.5 / 60:.1f}-{0.035 * cells * 0.5 / 60:.1f} min of work"
    assert two == f"; roughly {2 * 0.007 * cells * 0.5 / 60:.1f}-{2 * 0.035 * cells * 0.5 / 60:.1f} min of work"
    assert _cost_text([], scheduler=None) == ""


def test_study_cost_line_wall_is_at_least_the_longest_run(monkeypatch):
    """On two workers, one run of 10-30 min beside four of 1-2 min takes at least the long
    run's 10-30 min of wall (runs do not split), not the work over two (7-19 min)."""
    import os
    from types import SimpleNamespace

    import granflow.runs
    from granflow.studies.runs import _cost_text

    times = {"long": (600.0, 1800.0), "short": (60.0, 120.0)}
    monkeypatch.setattr(granflow.runs, "run_spec",
                        lambda kind: SimpleNamespace(estimate=lambda case: times[case.name]))
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    cases = [SimpleNamespace(kind="x", name="long")] + [SimpleNamespace(kind="x", name="short")] * 4
    assert _cost_text(cases, scheduler=None) == \
        "; roughly 14.0-38.0 min of work (measured speeds of this machine class), 10.0-30.0 min on 2 workers"
    # many short runs: the work over the workers bounds it
    assert _cost_text([cases[1]] * 30, scheduler=None).endswith("30.0-60.0 min of work (measured speeds of this machine class), 15.0-30.0 min on 2 workers")

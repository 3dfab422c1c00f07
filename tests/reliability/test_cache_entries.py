"""Corrupt and foreign entries in a study's cache: each is said in one line, moved aside
(``.bad``) and computed again, and the study's table comes out as from a clean cache; an entry
that is good (also one written before the hash attribute existed) is reused untouched."""
from __future__ import annotations

import os
import shutil

import pytest

from granflow.cli import main
from granflow.io.netcdf import read_dataset, write_dataset

from .conftest import record

STUDY = ["study", "couette", "--preset", "tiny", "--quiet", "-o"]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("couette_study")
    assert main([*STUDY, str(out)]) == 0
    runs = out / "couette" / "runs"
    entries = {p.name.split("-")[1]: p for p in runs.glob("*.nc")}
    assert set(entries) == {"couette_ss", "couette_sro", "couette_dem"}
    return out, entries, (out / "couette" / "couette.md").read_text()


def _damage(kind, target, entries):
    data = target.read_bytes()
    if kind == "truncated":
        target.write_bytes(data[: len(data) // 3])
    elif kind == "empty":
        target.write_bytes(b"")
    elif kind == "garbled":
        target.write_bytes(os.urandom(len(data)))
    elif kind == "a folder":
        target.unlink()
        target.mkdir()
    elif kind == "a broken link":
        target.unlink()
        target.symlink_to(target.parent / "nowhere.nc")
    elif kind.startswith("foreign"):
        source = entries[kind.split(":")[1]]
        shutil.copyfile(source, target)


#: through the whole study (its table compared with the clean cache's); each rerun redraws the figures
STUDY_DAMAGES = [("couette_ss", "truncated"), ("couette_ss", "foreign:couette_sro"), ("couette_sro", "a folder")]
#: through the cache alone (``run_many`` with the study's own cases), which is what the study calls
CACHE_DAMAGES = [("couette_ss", "empty"), ("couette_sro", "garbled"), ("couette_sro", "foreign:couette_ss"),
                 ("couette_ss", "foreign:couette_dem"), ("couette_dem", "truncated"), ("couette_dem", "foreign:couette_ss"),
                 ("couette_sro", "a broken link")]


@pytest.mark.parametrize("name, kind", CACHE_DAMAGES)
def test_bad_entry_in_the_cache(study, capsys, name, kind):
    from granflow.api import case_hash
    from granflow.studies.couette import study_cases
    from granflow.studies.runs import run_many

    out, entries, _ = study
    dem, cont = study_cases("tiny")
    cases = {c.name: c for c in (dem, *cont.values())}
    target = entries[name]
    _damage(kind, target, entries)
    what = f"cache entry {name}: {kind}"
    try:
        run_many([cases[name]], out / "couette" / "runs", progress=False)
    except BaseException as exc:  # noqa: BLE001
        record(what, "tracebacks", repr(exc))
        raise
    err = capsys.readouterr().err
    bad = target.with_name(target.name + ".bad")
    ds = read_dataset(target)
    ok = ("cache:" in err and len(err.strip().splitlines()) == 1 and (bad.exists() or bad.is_symlink())
          and ds.attrs["case_hash"] == case_hash(cases[name]))
    record(what, "refused" if ok else "accepted wrongly", f"stderr {err!r}")
    assert ok, err
    bad.unlink()


@pytest.mark.parametrize("name, kind", STUDY_DAMAGES)
def test_bad_entry_said_moved_and_recomputed(study, capsys, name, kind):
    out, entries, table = study
    target = entries[name]
    _damage(kind, target, entries)
    what = f"cache entry {name}: {kind}"
    try:
        rc = main([*STUDY, str(out)])
    except BaseException as exc:  # noqa: BLE001
        record(what, "tracebacks", repr(exc))
        raise
    err = capsys.readouterr().err
    bad = target.with_name(target.name + ".bad")
    ok = (rc == 0 and len(err.strip().splitlines()) == 1 and "cache:" in err and bad.exists() or bad.is_symlink())
    same = (out / "couette" / "couette.md").read_text() == table
    record(what, "refused" if ok and same else "accepted wrongly", f"rc {rc}, table same {same}, stderr {err!r}")
    assert rc == 0 and "cache:" in err and len(err.strip().splitlines()) == 1, err
    assert bad.exists() or bad.is_symlink()
    assert same, "the study's table differs from the clean cache's"
    ds = read_dataset(target)
    assert ds.attrs["case_name"] == name and "case_hash" in ds.attrs
    shutil.rmtree(bad) if bad.is_dir() and not bad.is_symlink() else bad.unlink()


def test_good_and_older_entries_reused_untouched(study, capsys):
    out, entries, table = study
    ds = read_dataset(entries["couette_ss"])
    del ds.attrs["case_hash"]          # as written before the hash was stored
    write_dataset(ds, entries["couette_ss"])
    stamps = {p: p.stat().st_mtime_ns for p in entries.values()}
    assert main([*STUDY, str(out)]) == 0
    assert "cache:" not in capsys.readouterr().err
    assert stamps == {p: p.stat().st_mtime_ns for p in entries.values()}
    assert (out / "couette" / "couette.md").read_text() == table

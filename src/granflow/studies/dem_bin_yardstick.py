"""The particle yardstick of the bin: the DEM bin at the four orifices of the Beverloo study.

The shipped ``bin_dem.toml`` (8 cm bin, 20 cm bed held by recycling, disks of 1 mm +-10 %)
at each orifice of ``granflow.studies.beverloo.ORIFICES``; its plateau W is what every
continuum closure's W is judged against (``granflow study closures``). The ``full`` preset
runs the shipped discharge (2 s after the opening); ``quick`` stops 1.5 s after it, which
still leaves the 0.5 s plateau the detector needs (the flow is established within about
0.3 s of the opening). Each is long: the 14 mm bin (16 649 disks, quick) took 101 minutes of
one core on a loaded 2-core machine (docs/validation.md#closures-study).
"""
from __future__ import annotations

import math
from pathlib import Path

from granflow.io.case import load_case
from granflow.studies.beverloo import ORIFICES

#: overrides per preset (``tiny``: plumbing for tests, a 3 cm bin with a 2 cm bed and an orifice
#: of at most 8 mm, 0.05 s of discharge: no physics)
PRESETS = {
    "full": [],
    "quick": ["run.t_discharge=1.5"],
    "tiny": ["geometry.width=0.03", "geometry.fill_height=0.02", "geometry.chamber=0.01", "run.t_discharge=0.05",
             "run.settle_min=0.02", "run.settle_max=0.05", "run.plateau_min=0.02", "run.w_window=0.01",
             "run.field_from=0.0", "run.bulk_y_lo=0.005", "run.bulk_y_hi=0.015", "run.bulk_width=0.01",
             'run.preset="quick"'],
}


def cases_dir() -> Path:
    return Path(__file__).resolve().parent.parent / "cases"


def dem_bin_cases(preset: str = "quick", orifices=ORIFICES):
    """(D_o, case) of the DEM bin at each orifice (the tiny preset's bin is too narrow for them:
    its orifices are at most 8 mm, and D_o is the case's own)."""
    base = PRESETS[preset]
    out = []
    for d in orifices:
        d_case = min(d, 0.008) if preset == "tiny" else d
        case = load_case(cases_dir() / "bin_dem.toml",
                         base + [f"geometry.orifice={d_case}", f"name=bin_dem_{preset}_{round(d * 1000)}mm"])
        out.append((case.geometry.orifice, case))
    return out


#: the small DEM bin of ``granflow study paper``'s quick and tiny presets (``make run``): the
#: shipped ``bin_dem_quick.toml`` (4 cm wide, a 6 cm bed of about 2 500 disks, D_o = 1 cm, 1 s of
#: discharge; about 1.3e9 particle-steps, 4-5 minutes of one core) -- a yardstick that fits in
#: ``make run``, not the Beverloo study's bin or orifices; ``tiny`` shrinks it to plumbing
SMALL_BIN_PRESETS = {"quick": [], "tiny": PRESETS["tiny"] + ["geometry.orifice=0.008"]}


def small_dem_bin_case(preset: str):
    """The small DEM bin of ``preset`` (``SMALL_BIN_PRESETS``), or None where the preset has none
    (``full``: the four-orifice yardstick, ``dem_bin_cases``, is the full preset's)."""
    if preset not in SMALL_BIN_PRESETS:
        return None
    return load_case(cases_dir() / "bin_dem_quick.toml", SMALL_BIN_PRESETS[preset] + [f"name=bin_dem_small_{preset}"])


def dem_bin_row(d_o, ds, d_mean) -> dict:
    """The plateau W of one DEM bin result with its standard error, rho_B, the bulk fraction and
    the run's wall time; ``d_mean`` the case's mean diameter [m]."""
    a = ds.attrs
    return dict(D_o=d_o, d=d_mean, found=bool(a.get("plateau_found", 0)), W=float(a.get("W_plateau", math.nan)),
                W_err=float(a.get("W_plateau_err", math.nan)), rho_B=float(a.get("rho_B", math.nan)),
                eps_bulk=float(a.get("eps_bulk", math.nan)), wall=float(a.get("run_wall_time_s", math.nan)))

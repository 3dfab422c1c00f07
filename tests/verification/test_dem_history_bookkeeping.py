"""The engine's contact bookkeeping against an independent one keyed by particle id (issue 19).

At every step of a sheared cell the engine's neighbour list, pair and wall histories, forces
and torques are compared with ``dem_bookkeeping.reference_step``: an O(N^2) loop over original
particle ids that never re-sorts, keeps the history in a dense table oriented by id and
re-implements the LAMMPS law from its source. The expected values are the reference's own,
computed from the same positions and half-step velocities as the engine's force call, so any
history lost, kept too long or sign-flipped at a rebuild/re-sort, any overlapping pair missing
from the list, and any wall history that survives a break would fail the comparison (a
relative 1e-7, against round-off of ~1e-15). The small skin (0.02 d) makes rebuilds frequent.
"""
import pytest

from granflow.dem.cases import ShearCellParams, quick_preset, shear_cell

from .dem_bookkeeping import Mismatch, check_run


def _cell(skin_over_d=0.02):
    p = quick_preset(ShearCellParams(h=0.12, L=0.12, eps_mean=0.7, inertia="disk",
                                     v0_over_u_w=0.3, seed=3, skin_over_d=skin_over_d))
    s = shear_cell(p)
    s.run(20000)  # leave the lattice: dense, sheared, sliding contacts and wall contacts
    return s


@pytest.mark.parametrize("threads, steps", [(1, 2000), (2, 200)])
def test_dem_history_and_list_match_id_bookkeeping_over_rebuilds(threads, steps):
    s = _cell()
    s.threads = threads
    st = check_run(s, steps)
    # the comparison covered what it is meant to cover
    assert st["rebuilds"] >= (50 if threads == 1 else 5)
    assert st["pair_contacts"] > 3 * steps
    assert st["flipped_orientation"] > 0      # pairs stored against the id order after re-sorts
    assert st["sliding_contacts"] > 0         # Coulomb rescale of the history exercised
    assert st["wall_contacts"] > steps // 4
    if threads == 1:
        assert st["wall_recontacts"] > 0      # particles that left a moving wall and came back
    assert st["max_rel_hist"] < 1e-12 and st["max_rel_force"] < 1e-12


def test_dem_bookkeeping_check_can_fail():
    """A history sign-flipped right after a rebuild (the bug the check is for) is caught."""
    s = _cell()
    with pytest.raises(Mismatch, match="pair history differs"):
        check_run(s, 2000, corrupt_after_rebuild=True)

"""The bin's row heights: uniform, or a fine zone over the orifice graded into the coarse rows;
the case refuses fine zones the grid cannot be built from."""
import numpy as np
import pytest

from granflow.continuum.bin2d import BinGrid, BinModel, row_heights
from granflow.errors import InputError
from granflow.io.case import load_case


def test_uniform_rows_are_dy_everywhere():
    hy = row_heights(1.0, 0.04, 0.005)
    assert hy.size == 208 and np.all(hy == 0.005)
    # a "fine zone" as high as dy is the uniform grid (how a grid check makes one uniform)
    assert np.array_equal(row_heights(1.0, 0.04, 0.005, 0.005, 0.1), hy)


def test_fine_zone_rows_add_up_and_grade_by_at_most_two():
    # 1 m bin, 4 cm chamber, 1.25 mm rows up to 10 cm above the plate, 5 mm above: the chamber
    # takes 32 fine rows; the zone 0-10 cm holds 78 fine rows and one graded 2.5 mm row
    # (78 x 1.25 + 2.5 = 100 mm), and 180 rows of 5 mm fill the remaining 90 cm
    hy = row_heights(1.0, 0.04, 0.005, 0.00125, 0.1)
    assert hy.size == 32 + 78 + 1 + 180
    assert np.sum(hy) == pytest.approx(1.04, abs=1e-12)
    assert np.sum(hy[32:32 + 79]) == pytest.approx(0.1, abs=1e-12)
    assert np.all(hy[1:] / hy[:-1] <= 2.0 + 1e-12) and np.all(hy[1:] >= hy[:-1])
    assert set(np.round(hy * 1e5)) == {125.0, 250.0, 500.0}


def test_grid_puts_the_plate_on_a_face_and_the_cells_where_the_rows_say():
    case = load_case("cases/bin_ss.toml", ["numerics.dy_fine=0.0025", "numerics.fine_height=0.05",
                                           "geometry.extension=0.04"])
    gr = BinGrid.from_case(case)
    assert gr.yf[gr.j_plate] == pytest.approx(0.0, abs=1e-12)
    assert gr.yf[-1] == pytest.approx(1.0, abs=1e-12) and gr.yf[0] == pytest.approx(-0.04)
    assert np.allclose(gr.yc, 0.5 * (gr.yf[1:] + gr.yf[:-1]))
    assert np.allclose(gr.hv[1:-1], np.diff(gr.yc))
    # the initial bed fills 0 < y < 80 cm whatever the rows: the same mass as the uniform grid
    m_fine = BinModel(case).mass("bin")
    m_uni = BinModel(load_case("cases/bin_ss.toml", ["geometry.extension=0.04", "numerics.dy_fine=0.005"])).mass("bin")
    assert m_fine == pytest.approx(m_uni, rel=1e-12)
    assert m_uni == pytest.approx(0.6 * 2500.0 * 0.08 * 0.8, rel=1e-12)


@pytest.mark.parametrize("sets, needle", [
    (["numerics.dy_fine=0.002"], "power of two"),
    (["numerics.dy_fine=0.0025", "numerics.fine_height=0.0125"], "numerics.fine_height"),
    (["numerics.dy_fine=0.0025", "numerics.fine_height=1.0"], "numerics.fine_height"),
    (["numerics.dy_fine=0.0025", "geometry.extension=0.001"], "numerics.dy_fine"),
    (["numerics.dy_fine=0.0025", "numerics.eps_scheme=van_leer"], "uniform"),
])
def test_impossible_fine_zones_are_refused(sets, needle):
    with pytest.raises(InputError, match=needle):
        load_case("cases/bin_ss.toml", sets)

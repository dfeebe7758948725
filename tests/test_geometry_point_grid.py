"""OccupiedCells: a box it rules out holds no point; every box holding a point is kept."""

import numpy as np
import pytest

from auvsim.geometry.point_grid import OccupiedCells


def _holds(xy, lo_x, lo_y, hi_x, hi_y):
    return bool(np.any((xy[:, 0] >= lo_x) & (xy[:, 0] <= hi_x) & (xy[:, 1] >= lo_y) & (xy[:, 1] <= hi_y)))


def test_a_box_ruled_out_never_holds_a_point_and_most_empty_boxes_are_ruled_out():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 200.0, 2001)
    xy = np.column_stack([t - 50.0, 8.0 * np.sin(t / 15.0)])  # a winding cable at 0.1 m spacing
    cells = OccupiedCells(xy, cell_m=2.0)
    occupied = np.unique(np.floor(xy / 2.0).astype(int), axis=0)
    ruled_out = empty = 0
    for _ in range(3000):
        c = rng.uniform([-60.0, -20.0], [160.0, 20.0])
        w, h = rng.uniform(0.1, 6.0, 2)
        box = (c[0], c[1], c[0] + w, c[1] + h)
        holds = _holds(xy, *box)
        kept = cells.may_hold(*box)
        assert kept or not holds
        # Kept exactly when an occupied cell overlaps the box: no wider scan than the box's own cells.
        lo, hi = np.floor(np.array(box[:2]) / 2.0), np.floor(np.array(box[2:]) / 2.0)
        assert kept == bool(np.any(np.all((occupied >= lo) & (occupied <= hi), axis=1)))
        empty += not holds
        ruled_out += not kept
    assert empty > 1000 and ruled_out > 0.6 * empty


def test_points_on_the_box_edge_or_on_a_cell_border_are_kept():
    xy = np.array([[2.0, 4.0], [-2.0, -0.0], [5.999999, 1.0]])
    cells = OccupiedCells(xy, cell_m=2.0)
    assert cells.may_hold(0.5, 4.0, 2.0, 5.0)  # (2, 4) on the box's corner and on cell borders
    assert cells.may_hold(-2.0, -1.0, -1.0, 0.0)
    assert cells.may_hold(5.999999, 1.0, 5.999999, 1.0)  # a zero-size box on the point
    assert not cells.may_hold(6.0, 1.0, 7.0, 1.5)
    assert len(cells) == 3


def test_a_huge_box_is_kept_without_scanning_and_an_empty_set_holds_nothing():
    cells = OccupiedCells(np.array([[0.0, 0.0]]), cell_m=1.0)
    assert cells.may_hold(-1e6, -1e6, 1e6, 1e6)
    assert not OccupiedCells(np.zeros((0, 2))).may_hold(-1.0, -1.0, 1.0, 1.0)


def test_a_cell_size_that_is_not_positive_is_refused():
    with pytest.raises(ValueError, match="cell_m"):
        OccupiedCells(np.zeros((1, 2)), cell_m=0.0)

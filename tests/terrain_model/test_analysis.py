"""Terrain analysis fields (terrain_model/analysis.py) against shapes with known answers:
aspect on a cone, flow on planes, valleys, flats and pits, curvature of paraboloids,
the sky-view factor of a plane and a conical pit — on non-square cells where it matters."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from rtc_terrain.terrain_model import analysis as A
from rtc_terrain.terrain_model.errors import FieldError

F32 = np.float32


def metric_grid(rows, cols, dx, dy, centre=None):
    """(east, north) in metres of every sample, relative to ``centre`` (row, col)."""
    r0, c0 = centre if centre is not None else ((rows - 1) / 2, (cols - 1) / 2)
    r, c = np.mgrid[0:rows, 0:cols].astype(np.float64)
    return (c - c0) * dx, (r0 - r) * dy


def walk_to_sink(rcv, start, limit):
    i, steps = start, 0
    while rcv[i] != i:
        i = rcv[i]
        steps += 1
        assert steps <= limit
    return i


# --------------------------------------------------------------------------
# aspect
# --------------------------------------------------------------------------

@pytest.mark.parametrize("dx, dy", [(1.0, 1.0), (1.0, 2.0)])
def test_cone_faces_outward(dx, dy):
    rows, cols = 41, 61
    x, y = metric_grid(rows, cols, dx, dy, centre=(20, 30))
    h = (50.0 - 0.8 * np.hypot(x, y)).astype(F32)
    deg, flat = A.aspect(h, (dx, dy))
    assert deg.dtype == F32 and deg.shape == h.shape and flat.dtype == bool
    assert deg[5, 30] == pytest.approx(0.0, abs=1e-4)          # north side faces north
    assert deg[20, 50] == pytest.approx(90.0, abs=1e-4)        # east side faces east
    assert deg[35, 30] == pytest.approx(180.0, abs=1e-4)
    assert deg[20, 10] == pytest.approx(270.0, abs=1e-4)
    assert ((deg >= 0) & (deg < 360)).all()
    # everywhere away from the apex and the border: the compass bearing from the apex
    want = np.degrees(np.arctan2(x, y)) % 360
    far = np.hypot(x, y) > 8.0
    far[[0, -1]] = far[:, [0, -1]] = False
    diff = np.abs((deg - want + 180) % 360 - 180)
    assert diff[far].max() < 1.0
    assert flat[20, 30] and flat.sum() == 1                    # the apex has no aspect


def test_aspect_of_a_plane_and_a_flat():
    x, y = metric_grid(20, 30, 2.0, 3.0)
    deg, flat = A.aspect((0.1 * x - 0.1 * y).astype(F32), (2.0, 3.0))   # rises to the east-south
    assert np.allclose(deg, 315.0, atol=1e-3) and not flat.any()         # faces north-west
    deg, flat = A.aspect(np.full((5, 7), 12.5, F32), 1.0)
    assert flat.all() and not deg.any()


# --------------------------------------------------------------------------
# flow accumulation
# --------------------------------------------------------------------------

def test_tilted_plane_accumulates_downslope():
    rows, cols, dx, dy = 30, 20, 2.0, 3.0
    r = np.arange(rows, dtype=np.float64)[:, None] + 0 * np.arange(cols)
    h = (100.0 - 0.1 * dy * r).astype(F32)                    # falls to the south
    area = A.flow_accumulation(h, (dx, dy))
    assert area.dtype == F32 and area.shape == h.shape
    want = (np.arange(rows) + 1.0)[:, None] * dx * dy * np.ones(cols)
    np.testing.assert_array_equal(area, want.astype(F32))
    np.testing.assert_allclose(A.flow_log(area, (dx, dy)), np.log10(1 + want / (dx * dy)),
                               rtol=1e-6)


def test_d8_uses_the_true_distances():
    # falls 0.1 m per metre east and north; cells 1 m E-W × 3 m N-S: per metre the
    # north-east diagonal is steepest (0.4 m over 3.16 m), though a row step drops 0.3 m
    rows, cols, dx, dy = 12, 15, 1.0, 3.0
    x, y = metric_grid(rows, cols, dx, dy)
    h = (100.0 - 0.1 * x - 0.1 * y).astype(F32)
    rcv = A.flow_receivers(h, (dx, dy)).reshape(rows, cols)
    idx = np.arange(rows * cols).reshape(rows, cols)
    np.testing.assert_array_equal(rcv[1:, :-1], idx[:-1, 1:])      # every one to its NE


def test_valley_outlet_drains_the_whole_map():
    rows, cols, cell = 40, 31, 5.0
    r, c = np.mgrid[0:rows, 0:cols].astype(np.float64)
    h = (0.01 * (rows - 1 - r) + np.abs(c - 15)).astype(F32)  # sides to the axis, axis to the south
    area = A.flow_accumulation(h, cell)
    total = rows * cols * cell * cell
    assert area[-1, 15] == pytest.approx(total, rel=1e-6)
    assert (np.diff(area[:, 15]) > 0).all()                    # grows downslope along the axis
    rcv = A.flow_receivers(h, cell)
    assert (rcv == np.arange(rcv.size)).sum() == 1


def test_every_cell_drains_on_flats_and_pits():
    rows, cols = 32, 40
    r, c = np.mgrid[0:rows, 0:cols].astype(np.float64)
    h = np.round(0.05 * r + 0.03 * c).astype(F32)             # terraces: big flats
    h[10:16, 10:18] = -5.0                                      # a flat-bottomed pit (no outlet)
    h[25, 30] = -3.0                                            # a one-cell pit
    rcv = A.flow_receivers(h, (1.0, 1.5))
    i = np.arange(rcv.size)
    dr, dc = rcv // cols - i // cols, rcv % cols - i % cols
    assert (np.abs(dr) <= 1).all() and (np.abs(dc) <= 1).all()   # to a neighbour (or itself)
    hf = h.ravel()
    assert (hf[rcv] <= hf).all()                                 # never uphill
    sinks = np.flatnonzero(rcv == i)
    inner = [s for s in sinks if 0 < s // cols < rows - 1 and 0 < s % cols < cols - 1]
    assert sorted(inner) == [10 * cols + 10, 25 * cols + 30]     # one sink per pit
    for start in range(0, rcv.size, 7):
        walk_to_sink(rcv, start, rcv.size)
    area = A.flow_accumulation(h, (1.0, 1.5))
    assert area.ravel()[sinks].sum() == pytest.approx(rows * cols * 1.5, rel=1e-6)
    assert area[10, 10] >= 6 * 8 * 1.5                           # the pit gathers its floor


def test_flat_map_drains_to_the_border():
    h = np.zeros((21, 25), F32)
    rcv = A.flow_receivers(h, 1.0)
    sinks = rcv == np.arange(rcv.size)
    border = np.zeros(h.shape, bool)
    border[[0, -1]] = border[:, [0, -1]] = True
    np.testing.assert_array_equal(sinks.reshape(h.shape), border)
    area = A.flow_accumulation(h, 1.0)
    assert area.sum() > h.size and area.ravel()[sinks].sum() == h.size


def test_flow_accumulation_is_fast_at_1025():
    rng = np.random.default_rng(0)
    n = 1025
    coarse = rng.random((33, 33))
    h = np.kron(coarse, np.ones((32, 32)))[:n - 1, :n - 1]
    h = np.pad(h, ((0, 1), (0, 1)), mode="edge") * 50 + rng.random((n, n)) * 0.1
    t = time.perf_counter()
    area = A.flow_accumulation(h.astype(F32), 1.0)
    elapsed = time.perf_counter() - t
    rcv = A.flow_receivers(h.astype(F32), 1.0)
    assert area.ravel()[rcv == np.arange(rcv.size)].sum() == pytest.approx(n * n, rel=1e-6)
    assert elapsed < 6.0                                        # 3 s budget, 2× for a busy box


# --------------------------------------------------------------------------
# curvature
# --------------------------------------------------------------------------

@pytest.mark.parametrize("shape", ["dome", "bowl"])
def test_curvature_of_a_paraboloid(shape):
    a, dx, dy = 0.02, 1.0, 2.0
    x, y = metric_grid(33, 45, dx, dy)
    sign = -1.0 if shape == "dome" else 1.0
    h = (sign * a * (x * x + y * y) + 40.0).astype(F32)
    k = A.curvature(h, (dx, dy))
    r2 = x * x + y * y
    want = -sign * a * (2 + 4 * a * a * r2) / (1 + 4 * a * a * r2) ** 1.5
    assert k.dtype == F32 and k.shape == h.shape
    np.testing.assert_allclose(k, want, rtol=2e-3, atol=2e-5)
    centre = k[16, 22]
    assert centre == pytest.approx(-sign * 2 * a, rel=1e-3)     # 2a at the top (1/m)
    assert (k > 0).all() if shape == "dome" else (k < 0).all()


def test_curvature_of_a_plane_is_zero_and_small_maps_work():
    x, y = metric_grid(10, 12, 3.0, 1.0)
    assert np.abs(A.curvature((0.3 * x + 0.2 * y).astype(F32), (3.0, 1.0))).max() < 1e-6
    k = A.curvature(np.array([[1.0, 2.0], [3.0, 5.0]], F32), 1.0)
    assert k.shape == (2, 2) and np.isfinite(k).all()


# --------------------------------------------------------------------------
# exposure
# --------------------------------------------------------------------------

def test_exposure_of_a_plain_is_one():
    e = A.exposure(np.full((30, 40), 7.0, F32), (1.0, 2.0))
    assert e.dtype == F32 and e.shape == (30, 40)
    np.testing.assert_array_equal(e, np.ones((30, 40), F32))


@pytest.mark.parametrize("dx, dy", [(1.0, 1.0), (2.0, 1.0)])
def test_exposure_at_the_bottom_of_a_conical_pit(dx, dy):
    # walls of slope 1 (45°) out to a rim 12 m away: the horizon is 45° all round
    x, y = metric_grid(61, 61, dx, dy)
    h = np.minimum(0.0, np.hypot(x, y) - 12.0).astype(F32)
    e = A.exposure(h, (dx, dy), directions=16)
    assert ((e >= 0) & (e <= 1)).all()
    assert e[30, 30] == pytest.approx(1 - math.sin(math.radians(45)), abs=1e-3)
    assert e[0, 0] == 1.0 and e[30, 60] == 1.0                  # the plain around it
    assert e[30, 30] < e[33, 30] < e[36, 30] < 1.0              # opens toward the rim


def test_exposure_max_distance_ignores_far_ridges():
    h = np.zeros((20, 80), F32)
    h[:, 70:] = 30.0                                             # a wall 60+ m east
    near = A.exposure(h, 1.0, directions=8)[10, 5]
    assert near < 1.0
    assert A.exposure(h, 1.0, directions=8, max_distance_m=40.0)[10, 5] == 1.0


# --------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------

@pytest.mark.parametrize("call, field", [
    (lambda h: A.exposure(h, 1.0, directions=0), "exposure.directions"),
    (lambda h: A.exposure(h, 1.0, max_distance_m=-5.0), "exposure.max_distance_m"),
    (lambda h: A.curvature(h, (1.0, 0.0)), "cell_xy_m"),
    (lambda h: A.aspect(h, float("nan")), "cell_xy_m"),
    (lambda h: A.flow_accumulation(h[0], 1.0), "heights"),
    (lambda h: A.aspect(h[:1], 1.0), "heights"),
    (lambda h: A.flow_accumulation(h * np.nan, 1.0), "heights"),
])
def test_bad_arguments_name_the_field(call, field):
    with pytest.raises(FieldError) as info:
        call(np.zeros((4, 5), F32))
    assert info.value.field == field

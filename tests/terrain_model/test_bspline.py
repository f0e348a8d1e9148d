"""The terrain's B-spline surface (``terrain_model.bspline``): its normals are the exact
derivatives of its heights, a plane stays a plane to the map's edge, and a texture of its
control points under a cubic B-spline filter at ``control_grid``'s texel mapping — what
Cycles' *Cubic* does with ``"RTC Surface"`` — is the surface."""

from __future__ import annotations

import numpy as np
import pytest

from rtc_terrain.terrain_model import bspline
from rtc_terrain.terrain_model.heightmap import Heightmap
from rtc_terrain.terrain_model.layers import Layer, Conditions
from rtc_terrain.terrain_model.scene import Scene
from rtc_terrain.terrain_model.terrain import plan_for


def _map(rows=9, cols=12, cell=(2.0, 1.5), seed=3):
    rng = np.random.default_rng(seed)
    return Heightmap(rng.uniform(0, 6, (rows, cols)), cell_size_m=cell[0], cell_size_y_m=cell[1])


def _points(hm, n=60, seed=0):
    ex, ey = hm.extent_m
    rng = np.random.default_rng(seed)
    return rng.uniform(-ex / 2, ex / 2, n), rng.uniform(-ey / 2, ey / 2, n)


def test_normals_are_the_derivatives_of_the_heights():
    hm = _map()
    xs, ys = _points(hm)
    h = 1e-5
    for x, y in zip(xs, ys):
        def z(a, b):
            return bspline.surface_heights(hm, np.array([a]), np.array([b]))[0, 0]

        gx = (z(x + h, y) - z(x - h, y)) / (2 * h)
        gy = (z(x, y + h) - z(x, y - h)) / (2 * h)
        want = np.array([-gx, -gy, 1.0]) / np.linalg.norm([-gx, -gy, 1.0])
        got = bspline.surface_normals(hm, np.array([x]), np.array([y]))[0, 0]
        np.testing.assert_allclose(got, want, atol=1e-7)


def test_a_plane_stays_a_plane_to_the_edge():
    rows, cols, dx, dy = 7, 10, 3.0, 2.0
    x = (np.arange(cols) - (cols - 1) / 2) * dx
    y = ((rows - 1) / 2 - np.arange(rows)) * dy
    X, Y = np.meshgrid(x, y)
    hm = Heightmap(0.4 * X - 0.25 * Y + 50.0, cell_size_m=dx, cell_size_y_m=dy)
    xs = np.linspace(x[0], x[-1], 23)                      # edges included
    ys = np.linspace(y[0], y[-1], 17)
    z = bspline.surface_heights(hm, xs, ys)
    want = 0.4 * xs[None, :] - 0.25 * ys[:, None]
    np.testing.assert_allclose(z - z.min(), want - want.min(), atol=1e-5)   # float32 samples
    n = bspline.surface_normals(hm, xs, ys)
    np.testing.assert_allclose(n, np.broadcast_to(
        np.array([-0.4, 0.25, 1.0]) / np.linalg.norm([-0.4, 0.25, 1.0]), n.shape), atol=1e-6)


def _cubic_texture(tex, grid, x, y):
    """A cubic B-spline filter of ``tex`` (row 0 = top = north) at u′ = ½ + x·sx,
    v′ = ½ + y·sy, texels clamped — Cycles' *Cubic* with *Extend*."""
    sx, sy = grid.texel_scale
    rows, cols = tex.shape
    X = (0.5 + x * sx) * cols - 0.5
    Yb = (0.5 + y * sy) * rows - 0.5                       # from the bottom row up
    ix, iy = int(np.floor(X)), int(np.floor(Yb))
    tx, ty = X - ix, Yb - iy
    _, wx = bspline.span_weights(np.array([tx]), 1)
    _, wy = bspline.span_weights(np.array([ty]), 1)
    out = 0.0
    for a in range(4):
        for b in range(4):
            c = min(max(ix - 1 + a, 0), cols - 1)
            r_bottom = min(max(iy - 1 + b, 0), rows - 1)
            out += wx[0, a] * wy[0, b] * tex[rows - 1 - r_bottom, c]
    return out


def test_the_control_point_texture_is_the_surface():
    hm = _map()
    grid = bspline.control_grid(hm)
    tex = bspline.control_points(hm)
    assert tex.shape == (grid.rows, grid.cols) == (hm.rows + 2, hm.cols + 2)
    xs, ys = _points(hm, 40, seed=5)
    for x, y in zip(xs, ys):
        want = bspline.surface_heights(hm, np.array([x]), np.array([y]))[0, 0]
        assert _cubic_texture(tex, grid, x, y) == pytest.approx(want, abs=1e-9)


def _scene(conditions):
    child = Layer("Child", conditions=conditions)
    root = Layer("Base", children=[child])
    return Scene(root=root)


@pytest.mark.parametrize("conditions, reads", [
    (Conditions(use_max_slope=True, max_slope=30.0, crossover_slope=5.0), True),
    (Conditions(use_min_height=True, min_height=0.5), False),
])
def test_plan_for_asks_for_the_surface_where_a_layer_reads_the_normal(conditions, reads):
    hm = _map()
    plan = plan_for(_scene(conditions), hm)
    assert plan.reads_normal is reads
    assert (plan.surface_grid == bspline.control_grid(hm)) if reads else plan.surface_grid is None

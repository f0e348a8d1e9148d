"""Erosion (terrain_model/erosion.py): the volume balance, determinism, the hard cases
(flat, spike, cliff, huge rain, zero steps, 2×2, non-square cells) and validation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rtc_terrain.terrain_model import erosion as E
from rtc_terrain.terrain_model.errors import FieldError
from rtc_terrain.terrain_model.generators import generate
from rtc_terrain.terrain_model.heightmap import Heightmap

F32 = np.float32


def noisy_map(rows=48, cols=64, cell=(2.0, 3.0), relief=30.0, seed=7) -> Heightmap:
    """Perlin noise plus fine white noise on non-square cells (2 m E-W × 3 m N-S)."""
    g = generate("multi_perlin", cols, rows, seed, relief_m=relief, cell_size_m=cell[0])
    rng = np.random.default_rng(seed)
    h = g.heights + rng.random((rows, cols), dtype=F32) * F32(0.5) + F32(100.0)
    return Heightmap(h, cell[0], "noisy", "generated", cell_size_y_m=cell[1])


def max_slope(h, dx, dy) -> float:
    """Steepest rise over run between 8-neighbours, at the true distances."""
    s = 0.0
    for di, dj, dist in ((0, 1, dx), (1, 0, dy), (1, 1, math.hypot(dx, dy)),
                         (1, -1, math.hypot(dx, dy))):
        a, b = E._pair_slices(di, dj)
        s = max(s, float(np.abs(h[a].astype(np.float64) - h[b]).max()) / dist)
    return s


def rel_balance(r: E.ErosionResult) -> float:
    """|before − after − out| / before."""
    return abs(r.volume_before_m3 - r.volume_after_m3 - r.volume_out_m3) / r.volume_before_m3


def recomputed_volume(hm: Heightmap, reference_m: float) -> float:
    return float(np.sum(hm.heights.astype(np.float64) - reference_m)) * hm.cell_x_m * hm.cell_y_m


# --------------------------------------------------------------------------
# the volume balance
# --------------------------------------------------------------------------

def test_closed_edges_conserve_volume():
    hm = noisy_map()
    r = E.erode(hm, E.ErosionParams(iterations=200, capacity=0.05, edges="closed"))
    assert r.volume_out_m3 == 0.0 and r.water_out_m3 == 0.0
    assert r.wear.max() > 0.05 and r.deposition.max() > 0.05      # something moved
    assert abs(r.volume_after_m3 - r.volume_before_m3) <= 1e-4 * r.volume_before_m3
    # the reported volumes are the maps' own (float64 sums above the input's minimum)
    ref = float(hm.heights.min())
    assert r.volume_before_m3 == pytest.approx(recomputed_volume(hm, ref), rel=1e-12)
    assert r.volume_after_m3 == pytest.approx(recomputed_volume(r.heightmap, ref), rel=1e-12)
    # what moved is what the fields say moved: deposition − wear is the height change
    change = r.heightmap.heights.astype(np.float64) - hm.heights
    np.testing.assert_allclose(r.deposition - r.wear, change, atol=1e-5)
    assert r.suspended_m3 > 0


def test_open_edges_report_what_left():
    # a dome: everything runs off toward the border
    rows, cols = 40, 56
    y, x = np.mgrid[0:rows, 0:cols].astype(np.float64)
    h = (30.0 - 0.02 * ((x - cols / 2) ** 2 + (y - rows / 2) ** 2)).astype(F32)
    hm = Heightmap(h, 1.5, "dome", "generated", cell_size_y_m=2.0)
    r = E.erode(hm, E.ErosionParams(iterations=200, capacity=0.05, edges="open"))
    assert r.volume_out_m3 > 0 and r.water_out_m3 > 0
    assert rel_balance(r) <= 1e-4
    closed = E.erode(hm, E.ErosionParams(iterations=200, capacity=0.05, edges="closed"))
    assert closed.volume_after_m3 > r.volume_after_m3


def test_open_edges_on_a_bowl_lose_little():
    # water collects in the middle; little reaches the border (the balance still holds)
    h = noisy_map(cell=(1.0, 1.0)).heights
    y, x = np.mgrid[0:h.shape[0], 0:h.shape[1]].astype(np.float64)
    bowl = (h + 0.05 * ((x - 32) ** 2 + (y - 24) ** 2)).astype(F32)
    r = E.erode(Heightmap(bowl, 1.0), E.ErosionParams(iterations=100, edges="open"))
    assert 0 <= r.volume_out_m3 < 1e-3 * r.volume_before_m3
    assert rel_balance(r) <= 1e-4


# --------------------------------------------------------------------------
# determinism and the identity
# --------------------------------------------------------------------------

def test_byte_identical_and_seeded():
    hm = noisy_map()
    p = E.ErosionParams(iterations=60, rain_jitter=0.5, seed=11, edges="open",
                        thermal_iterations=5, talus_deg=20)
    a, b = E.erode(hm, p), E.erode(hm, p)
    for name in ("flow", "deposition", "wear"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes()
    assert a.heightmap.heights.tobytes() == b.heightmap.heights.tobytes()
    assert (a.volume_after_m3, a.volume_out_m3) == (b.volume_after_m3, b.volume_out_m3)
    c = E.erode(hm, dataclasses.replace(p, seed=12))
    assert c.heightmap.heights.tobytes() != a.heightmap.heights.tobytes()


def test_zero_steps_return_the_input_exactly():
    hm = noisy_map()
    before = hm.heights.copy()
    r = E.erode(hm, E.ErosionParams(iterations=0, thermal_iterations=0))
    assert r.heightmap.heights.tobytes() == hm.heights.tobytes()
    assert r.heightmap.heights is not hm.heights
    assert not r.flow.any() and not r.deposition.any() and not r.wear.any()
    assert r.volume_after_m3 == r.volume_before_m3
    # erosion leaves its input alone
    E.erode(hm, E.ErosionParams(iterations=20))
    assert hm.heights.tobytes() == before.tobytes()


def test_result_keeps_the_cells_and_adds_a_note():
    hm = noisy_map()
    hm.notes.append("loaded")
    r = E.erode(hm, E.ErosionParams(iterations=5))
    out = r.heightmap
    assert (out.cell_size_m, out.cell_size_y_m, out.source) == (2.0, 3.0, "noisy")
    assert out.notes[0] == "loaded" and "eroded: 5 hydraulic" in out.notes[-1]
    assert hm.notes == ["loaded"]
    for f in (r.flow, r.deposition, r.wear):
        assert f.dtype == F32 and f.shape == hm.heights.shape
        assert (f >= 0).all() and np.isfinite(f).all()


def test_flow_concentrates_in_the_valley():
    # a V valley running south: the water gathers along its axis
    rows, cols = 48, 41
    y, x = np.mgrid[0:rows, 0:cols].astype(np.float64)
    h = (0.3 * np.abs(x - 20) + 0.1 * (rows - y)).astype(F32)
    r = E.erode(Heightmap(h, 1.0), E.ErosionParams(iterations=150, edges="open",
                                                    thermal_iterations=0))
    mid = r.flow[10:40]
    assert (mid[:, 20] > 3 * mid[:, 5]).all() and (mid[:, 20] > 3 * mid[:, 35]).all()
    assert r.flow[40:, 20].mean() > r.flow[5:15, 20].mean()        # grows downstream
    assert r.wear[:, 18:23].sum() > 0


# --------------------------------------------------------------------------
# hard cases
# --------------------------------------------------------------------------

@pytest.mark.parametrize("edges", ["closed", "open"])
def test_flat_map(edges):
    hm = Heightmap(np.full((20, 30), 250.0, F32), 2.0, cell_size_y_m=1.0)
    r = E.erode(hm, E.ErosionParams(iterations=100, rain=0.05, edges=edges,
                                    thermal_iterations=50, talus_deg=0.0))
    if edges == "closed":                 # water stands still: nothing moves
        assert r.heightmap.heights.tobytes() == hm.heights.tobytes()
        assert not r.flow.any()
    else:                                 # it drains over the border, barely touching the ground
        assert r.water_out_m3 > 0
        assert float(np.abs(r.heightmap.heights - 250.0).max()) < 0.05
        area = 20 * 30 * 2.0
        # the volume above the minimum is 0 here: compare with the whole column's
        assert abs(r.volume_before_m3 - r.volume_after_m3 - r.volume_out_m3) <= 1e-7 * 250 * area
    assert np.isfinite(r.flow).all()


def test_spike_spreads_to_the_talus_angle():
    h = np.zeros((41, 41), F32)
    h[20, 20] = 10.0
    talus = 30.0
    r = E.erode(Heightmap(h, 1.0), E.ErosionParams(iterations=0, thermal_iterations=500,
                                                   talus_deg=talus))
    out = r.heightmap.heights
    assert math.degrees(math.atan(max_slope(out, 1.0, 1.0))) <= talus + 0.01
    assert out.max() < 3.0 and out[20, 20] == out.max()
    assert abs(r.volume_after_m3 - r.volume_before_m3) <= 1e-5 * r.volume_before_m3
    assert r.wear[20, 20] > 7 and r.deposition[19:22, 19:22].sum() > 0


def test_spike_on_non_square_cells_uses_the_true_distances():
    h = np.zeros((41, 41), F32)
    h[20, 20] = 10.0
    dx, dy, talus = 1.0, 2.5, 30.0
    r = E.erode(Heightmap(h, dx, cell_size_y_m=dy),
                E.ErosionParams(iterations=0, thermal_iterations=500, talus_deg=talus))
    out = r.heightmap.heights
    assert math.degrees(math.atan(max_slope(out, dx, dy))) <= talus + 0.01
    # the pile is round in metres (5 m E-W × 7.5 m N-S), not in cells (it would be
    # 5 × 12.5 m if the cells were taken as square)
    rr, cc = np.nonzero(out > 0.01)
    ew, ns = (cc.max() - cc.min() + 1) * dx, (rr.max() - rr.min() + 1) * dy
    assert 0.5 <= ns / ew <= 2.0
    assert (out[20, 20] - out[20, 21]) / dx > math.tan(math.radians(talus)) * 0.95


@pytest.mark.parametrize("along", ["north-south", "east-west"])
def test_ramp_just_under_the_talus_stays_put(along):
    # long cells N-S (3 m) and short E-W (1 m): 0.97 × the talus slope in metres
    dx, dy, talus = 1.0, 3.0, 35.0
    slope = 0.97 * math.tan(math.radians(talus))
    rows, cols = 24, 30
    r_, c_ = np.mgrid[0:rows, 0:cols].astype(np.float64)
    h = (slope * (r_ * dy if along == "north-south" else c_ * dx)).astype(F32)
    hm = Heightmap(h, dx, cell_size_y_m=dy)
    p = E.ErosionParams(iterations=0, thermal_iterations=200, talus_deg=talus, thermal_rate=1.0)
    assert E.erode(hm, p).heightmap.heights.tobytes() == h.tobytes()
    # 3 % steeper than the talus, it slides
    steep = (h * F32(1.06 / 0.97)).astype(F32)
    moved = E.erode(Heightmap(steep, dx, cell_size_y_m=dy), p).heightmap.heights
    assert float(np.abs(moved - steep).max()) > 0.01


def test_vertical_cliff():
    h = np.zeros((32, 48), F32)
    h[:, 24:] = 100.0
    hm = Heightmap(h, 1.0)
    r = E.erode(hm, E.ErosionParams(iterations=100, capacity=0.1, thermal_iterations=300,
                                    talus_deg=45.0))
    out = r.heightmap.heights
    assert np.isfinite(out).all() and np.isfinite(r.flow).all()
    assert abs(r.volume_after_m3 - r.volume_before_m3) <= 1e-4 * r.volume_before_m3
    assert max_slope(out, 1.0, 1.0) < 0.2 * max_slope(h, 1.0, 1.0)
    assert out.min() >= -1.0 and out.max() <= 100.5      # material moves, not created
    assert out[:, :20].mean() > 1.0                        # the foot got the scree


@pytest.mark.parametrize("edges", ["closed", "open"])
def test_huge_rain(edges):
    hm = noisy_map(rows=24, cols=20)
    r = E.erode(hm, E.ErosionParams(iterations=40, rain=1000.0, evaporation=0.0,
                                    capacity=1000.0, erosion_rate=1.0, edges=edges))
    for a in (r.heightmap.heights, r.flow, r.deposition, r.wear):
        assert np.isfinite(a).all()
    assert all(math.isfinite(v) for v in (r.volume_after_m3, r.volume_out_m3, r.water_out_m3))
    assert rel_balance(r) <= 1e-4


@pytest.mark.parametrize("edges", ["closed", "open"])
def test_two_by_two(edges):
    h = np.array([[3.0, 1.0], [0.0, 2.0]], F32)
    r = E.erode(Heightmap(h, 1.0, cell_size_y_m=2.0),
                E.ErosionParams(iterations=50, edges=edges, thermal_iterations=20, talus_deg=10))
    assert r.heightmap.heights.shape == (2, 2) and np.isfinite(r.heightmap.heights).all()
    assert rel_balance(r) <= 1e-4
    assert r.heightmap.heights.tobytes() != h.tobytes()


_CORNERS = {"iterations": (0, 100), "rain": (0.0, 1000.0), "evaporation": (0.0, 1.0),
            "capacity": (0.0, 1000.0), "erosion_rate": (0.0, 1.0),
            "deposition_rate": (0.0, 1.0), "min_slope": (0.0, 1.0), "gravity": (1e-6, 1000.0),
            "time_step": (1e-6, 1e6), "talus_deg": (0.0, 90.0), "thermal_rate": (0.0, 1.0),
            "rain_jitter": (0.0, 1.0)}


@pytest.mark.parametrize("name, value", [(k, v) for k, vs in _CORNERS.items() for v in vs])
@pytest.mark.parametrize("edges", ["closed", "open"])
def test_every_range_corner_is_finite(name, value, edges):
    hm = noisy_map(rows=17, cols=13, cell=(0.5, 40.0))
    r = E.erode(hm, dataclasses.replace(E.ErosionParams(iterations=30, thermal_iterations=10,
                                                        edges=edges), **{name: value}))
    for a in (r.heightmap.heights, r.flow, r.deposition, r.wear):
        assert np.isfinite(a).all()
    assert rel_balance(r) <= 1e-4


def test_time_step_is_capped_at_the_stable_limit():
    hm = noisy_map(cell=(1.0, 1.0))
    r = E.erode(hm, E.ErosionParams(iterations=3, time_step=10.0))
    limit = E.stable_time_step((1.0, 1.0), 9.81)
    assert limit == pytest.approx(1 / math.sqrt(2 * 9.81))
    assert r.time_step_s == pytest.approx(0.5 * limit)
    assert any("capped" in n for n in r.heightmap.notes)
    small = E.erode(hm, E.ErosionParams(iterations=3, time_step=0.05))
    assert small.time_step_s == 0.05 and not any("capped" in n for n in small.heightmap.notes)


# --------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------

@pytest.mark.parametrize("name, value, shown", [
    ("iterations", -1, "-1"), ("iterations", 100_001, "100001"), ("iterations", 2.5, "2.5"),
    ("iterations", True, "True"), ("thermal_iterations", -3, "-3"), ("seed", -1, "-1"),
    ("rain", -0.1, "-0.1"), ("rain", float("nan"), "nan"), ("evaporation", 1.5, "1.5"),
    ("capacity", -1.0, "-1"), ("erosion_rate", 2.0, "2"), ("deposition_rate", -0.5, "-0.5"),
    ("min_slope", float("inf"), "inf"), ("gravity", 0.0, "0"), ("time_step", 0.0, "0"),
    ("time_step", -1.0, "-1"), ("talus_deg", 91.0, "91"), ("thermal_rate", 1.01, "1.01"),
    ("rain_jitter", "a lot", "'a lot'"), ("edges", "wrap", "'wrap'")])
def test_validation_names_field_and_value(name, value, shown):
    p = dataclasses.replace(E.ErosionParams(), **{name: value})
    with pytest.raises(FieldError) as info:
        p.validate()
    assert info.value.field == f"terrain.erosion.{name}"
    assert shown in info.value.reason
    with pytest.raises(FieldError):
        E.erode(noisy_map(rows=4, cols=4), p)


def test_defaults_validate():
    assert E.ErosionParams().validate() == E.ErosionParams()

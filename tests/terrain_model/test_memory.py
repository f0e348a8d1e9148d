"""terrain_model.memory and terrain_model.dicing: the estimate that picks the mesh and
guards every build, and the micropolygon count it rests on (no bpy)."""

import dataclasses

import numpy as np
import pytest

from rtc_terrain.terrain_model import dicing, memory
from rtc_terrain.terrain_model.heightmap import Heightmap
from rtc_terrain.terrain_model.scene import CameraSpec, Scene

GB = 2 ** 30


def budget(avail_gb=None, as_left_gb=None, rss_gb=0.5):
    return memory.MemoryBudget(None if avail_gb is None else int(avail_gb * GB),
                               None if as_left_gb is None else int(as_left_gb * GB),
                               int(rss_gb * GB))


def test_full_mesh_grows_with_the_subdivision_and_adaptive_with_the_view():
    full = [memory.estimate(2049, 2049, level, 320, 180, "full").peak_bytes for level in range(4)]
    assert full[0] < full[1] < full[2] < full[3] and full[3] / full[2] > 3.0
    small = memory.estimate(8193, 8193, 2, 320, 180, "adaptive", micropolygons=5e5)
    more = memory.estimate(8193, 8193, 2, 320, 180, "adaptive", micropolygons=5e6)
    assert 1 * GB < small.peak_bytes < 2 * GB < more.peak_bytes
    assert more.parts["micropolygons"] == pytest.approx(10 * small.parts["micropolygons"])
    with pytest.raises(ValueError):
        memory.estimate(9, 9, 0, 8, 8, "lod")


def test_auto_is_full_when_it_fits_else_adaptive():
    args = (1025, 1025, 2, 320, 180)
    full = memory.estimate(*args, "full")
    assert memory.choose_mesh("auto", *args, budget(avail_gb=64)).method == "full"
    assert memory.choose_mesh("auto", *args, budget(avail_gb=2)).method == "adaptive"
    assert memory.choose_mesh("full", *args, budget(avail_gb=0.1)).method == "full"
    assert memory.choose_mesh("adaptive", *args, budget(avail_gb=64)).method == "adaptive"
    # the address space left counts too, less what a render reserves without using
    b = budget(avail_gb=64, as_left_gb=full.growth_bytes(int(0.5 * GB)) / GB / memory.HEADROOM)
    assert b.growth_bytes < full.growth_bytes(b.rss_bytes)
    assert memory.choose_mesh("auto", *args, b).method == "adaptive"


def test_growth_counts_the_base_only_when_not_yet_resident():
    est = memory.estimate(513, 513, 2, 320, 180, "full")
    base = est.parts[memory.BASE_PART]
    assert est.growth_bytes(0) == est.peak_bytes
    assert est.growth_bytes(int(base)) == est.peak_bytes - int(base)
    assert est.growth_bytes(10 * GB) == est.peak_bytes - int(base)      # never below the new parts


def test_refusal_names_estimate_available_and_what_to_lower():
    est = memory.estimate(4097, 4097, 2, 320, 180, "full")
    with pytest.raises(memory.MemoryBudgetError) as ei:
        memory.check_fits(est, "terrain.mesh", budget(avail_gb=4, as_left_gb=8), lower="lower X")
    msg = str(ei.value)
    assert msg.startswith("terrain.mesh: the build would need about ") and "(full mesh)" in msg
    assert "the most of it for the subdivided render mesh" in msg
    assert "4.0 GB available (MemAvailable)" in msg and "8.0 GB of address space left" in msg
    assert msg.endswith("; lower X")
    assert memory.check_fits(memory.estimate(65, 65, 0, 8, 8, "full"), "x", budget(avail_gb=4))


def test_budget_reads_this_process(monkeypatch):
    b = memory.budget()
    assert b.rss_bytes > 10 * 2 ** 20
    assert b.available_bytes is None or b.available_bytes > 0
    monkeypatch.setenv("RTC_MEMORY_AVAILABLE_MB", "123")
    assert memory.budget().available_bytes == 123 * 2 ** 20


# ---------------------------------------------------------------------------
# dicing
# ---------------------------------------------------------------------------

def _scene(h_m=40.0, pitch=-12.0, y=-300.0):
    s = Scene()
    s.camera = CameraSpec(x_m=0.0, y_m=y, height_above_terrain_m=h_m, pitch_deg=pitch)
    return s


def _hills(n=1025, cell=1.0):
    y, x = np.mgrid[0:n, 0:n]
    return Heightmap((30 * np.sin(x / 40.0) * np.cos(y / 50.0)).astype(np.float32), cell)


def test_coarse_indices():
    np.testing.assert_array_equal(dicing.coarse_indices(10, 4), [0, 3, 6, 9])
    np.testing.assert_array_equal(dicing.coarse_indices(11, 4), [0, 3, 6, 9, 10])
    assert len(dicing.coarse_indices(16385)) == 257


def test_micropolygons_follow_the_pixel_count_and_the_view():
    hm, s = _hills(), _scene()
    m1 = dicing.micropolygons(s, hm, 320, 180, subdivisions=12)
    m2 = dicing.micropolygons(s, hm, 640, 360, subdivisions=12)
    assert 3.0 < m2 / m1 < 4.1                       # on-screen quads: ∝ pixels; off-screen too
    coarser = dicing.micropolygons(s, hm, 320, 180, dicing_px=2.0, subdivisions=12)
    assert coarser < m1 / 1.5                         # (each quad keeps at least one)
    high = dicing.micropolygons(_scene(h_m=2000.0, pitch=-60.0), hm, 320, 180, subdivisions=12)
    assert high < m1                                  # far away: fewer
    quads = (len(dicing.coarse_indices(1025)) - 1) ** 2
    assert m1 >= quads                                # at least one a coarse quad


def test_the_subdivision_limit_bounds_any_view():
    """Two micropolygons a texel at most: a view from 1 m above the ground (or any other)
    cannot make more than 4^levels a coarse quad."""
    assert dicing.coarse_step(1025, 1025) == 4 and dicing.max_subdivisions(1025, 1025) == 3
    assert dicing.max_subdivisions(129, 129) == 1 and dicing.max_subdivisions(8193, 8193) == 6
    hm = _hills()
    quads = (len(dicing.coarse_indices(1025)) - 1) ** 2
    close = dicing.micropolygons(_scene(h_m=0.5, pitch=-89.0, y=0.0), hm, 1920, 1080)
    assert close <= quads * 4 ** 3


def test_float32_texel_centres_at_16385_samples():
    """The displacement looks a sample up at u′ = (u·(cols − 1) + ½)/cols with u = col/(cols − 1),
    all in float32 (UVs, Mapping node): within 0.002 texel of the centre at 16385 columns."""
    cols = 16385
    col = np.arange(cols, dtype=np.float64)
    u = (col / (cols - 1)).astype(np.float32)
    up = (u * np.float32((cols - 1) / cols) + np.float32(0.5 / cols)).astype(np.float32)
    texel = up.astype(np.float64) * cols - 0.5
    assert np.max(np.abs(texel - col)) < 0.002


def test_positions_resolve_a_millimetre_at_8192_m():
    assert np.spacing(np.float32(8192.0)) <= 1e-3


def test_dataclass_frozen():
    est = memory.estimate(9, 9, 0, 8, 8, "full")
    with pytest.raises(dataclasses.FrozenInstanceError):
        est.method = "adaptive"

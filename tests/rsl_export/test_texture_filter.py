"""rsl_export/texture_filter.py without Aqsis: the modelled point lookup, its weight, and the
presharpening that inverts it (the real Aqsis: test_aqsis_texture_filter.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rtc_terrain.rsl_export import texture_filter as TF


def test_neighbour_weight_is_aqsis_table_value():
    # exp(−q), q = ½·1/(1.3/2π) = 2.4166, read linearly from the 20-entry table over 0..6
    q = 0.5 / (1.3 / (2 * math.pi))
    step = 6.0 / 19
    i = int(q / step)
    t = q / step - i
    want = (1 - t) * math.exp(-i * step) + t * math.exp(-(i + 1) * step)
    assert TF.NEIGHBOUR_WEIGHT == pytest.approx(want, rel=1e-12)
    assert 0.0895 < TF.NEIGHBOUR_WEIGHT < 0.0905 and TF.NEIGHBOUR_WEIGHT != math.exp(-q)
    assert TF._weight(0.0) == 1.0 and TF._weight(2.0) == 0.0      # diagonals beyond the cut-off


def test_point_lookup_blurs_a_peak_and_keeps_a_constant():
    v = np.full((5, 6), 2.0)
    np.testing.assert_allclose(TF.point_lookup(v), v)          # edges clamped: no darkening
    v[2, 3] = 12.0
    got = TF.point_lookup(v)
    w = TF.NEIGHBOUR_WEIGHT
    assert got[2, 3] == pytest.approx((12 + 4 * w * 2) / (1 + 4 * w))
    assert got[2, 2] == pytest.approx((2 + w * (12 + 3 * 2)) / (1 + 4 * w))


@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (9, 4), (64, 80)])
def test_presharpen_inverts_the_lookup(shape):
    rng = np.random.default_rng(sum(shape))
    v = (rng.random(shape) * 5).astype(np.float32)
    v.flat[v.size // 2] = 40.0
    t = TF.presharpen(v)
    assert t.dtype == np.float32 and t.shape == v.shape
    np.testing.assert_allclose(TF.point_lookup(t), v, atol=2e-5 * 40)


def test_presharpen_refuses_what_is_not_a_grid():
    with pytest.raises(ValueError, match="grid"):
        TF.presharpen(np.zeros(5))

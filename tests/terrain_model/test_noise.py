"""Cycles-exact noise: the test vectors of cycles-nodes.md §1–§3."""

import numpy as np
import pytest

from rtc_terrain.terrain_model import noise

POINTS = np.array([(0.5, 0.25, 0.125), (1.3, -2.7, 0.45), (-3.21, 4.56, 7.89),
                   (10.5, 20.25, -30.75), (1234.5678, -8765.4321, 0.001)], np.float32)


@pytest.mark.parametrize("keys,expected", [
    ((0, 0, 0), 0x9C6EEDFB), ((1, 2, 3), 0xB8D17A0A), ((-1, 0, 5), 0xA9CB9BA0),
    ((100, -7, 42), 0xBDDBF413)])
def test_hash3_vectors(keys, expected):
    assert int(noise.hash3_u32(*keys)) == expected


def test_hash2_of_float_bits():
    assert int(noise.hash2_u32(noise.float_bits(3.0), noise.float_bits(1.0))) == 0xA0AFC6CE


def test_snoise3_vectors():
    expected = np.array([-0.40261766, 0.35426348, 0.054270823, -0.044249542, -0.086970508])
    np.testing.assert_allclose(noise.snoise3(POINTS), expected, atol=2e-7)


def test_noise_texture_defaults_vectors():
    expected = np.array([0.47120935, 0.51089132, 0.67559052, 0.66487122, 0.47735623])
    np.testing.assert_allclose(noise.noise_texture_fac(POINTS), expected, atol=2e-7)


def test_seed_offsets_table():
    table = {0: (186.03128051757812, 114.9559555053711, 154.447509765625),
             3: (165.44528198242188, 162.76821899414062, 193.40841674804688),
             4: (155.58091735839844, 177.15463256835938, 138.14002990722656)}
    for seed, xyz in table.items():
        np.testing.assert_array_equal(noise.random_float3_offset(seed), np.array(xyz, np.float32))


def test_unsigned_noise_is_rsl_range_and_signed_relation():
    rng = np.random.default_rng(0)
    p = rng.uniform(-50, 50, (20000, 3)).astype(np.float32)
    n = noise.noise3(p)
    assert n.dtype == np.float32
    assert 0.0 <= n.min() and n.max() <= 1.0
    np.testing.assert_allclose(2 * n - 1, noise.snoise3(p), atol=1e-6)


def test_noise_is_zero_on_lattice_points_and_finite_for_bad_input():
    lattice = np.array([(0, 0, 0), (3, -2, 7), (100, 5, -9)], np.float32)
    np.testing.assert_array_equal(noise.snoise3(lattice), 0.0)
    bad = np.array([(np.nan, 0, 0), (np.inf, 1, 2), (0.3, -np.inf, 0.1)], np.float32)
    out = noise.snoise3(bad)
    assert np.all(np.isfinite(out)) and np.all(out == 0.0)


def test_wrap_is_identity_below_1e5_and_shifts_half_cell_above_1e6():
    p = np.array([12345.678, -99999.5, 1.5e6, -2.5e6], np.float32)
    w = noise.wrap_coordinate(p)
    assert w[0] == p[0] and w[1] == p[1]
    assert w[2] == np.float32(0.5) and w[3] == np.float32(0.5)


def test_lattice_table_path_is_bit_identical_to_hashing():
    rng = np.random.default_rng(3)
    p = rng.uniform(-10, 10, (50000, 3)).astype(np.float32)
    x, y, z = (np.ascontiguousarray(p[:, k]) for k in range(3))
    table = noise._lattice_for(x, y, z)
    assert table is not None
    np.testing.assert_array_equal(noise._perlin3_chunk(x, y, z, table), noise._perlin3_chunk(x, y, z))
    wide = rng.uniform(-5000, 5000, (50000, 3)).astype(np.float32)
    assert noise._lattice_for(*(np.ascontiguousarray(wide[:, k]) for k in range(3))) is None

"""Baked noise without Aqsis: the textures hold the reference's coarse octaves on the export's
B-spline surface, the split is the first octave a texel cannot resolve, and the shader reads
exactly the baked turbulences from them."""

from __future__ import annotations

import numpy as np
import pytest

from rtc_terrain.rsl_export import export_scene
from rtc_terrain.rsl_export.noise_bake import (MARGIN, RESOLVED, bake_textures, bspline_heights,
                                               decode, plan_noise_bake, texture_files)
from rtc_terrain.rsl_export.texture_filter import point_lookup
from rtc_terrain.terrain_model import reference
from rtc_terrain.terrain_model.heightmap import Heightmap
from rtc_terrain.terrain_model.layers import BumpParams, Conditions, Layer, NoiseParams
from rtc_terrain.terrain_model.scene import CameraSpec, ImageSpec, Scene, TerrainSpec
from rtc_terrain.terrain_model.terrain import plan_for


def _map(rows=21, cols=27, cell=3.0):
    r, c = np.mgrid[0:rows, 0:cols]
    return Heightmap((8 * np.sin(r / 4.0) * np.cos(c / 5.0) + 0.2 * c + 10).astype(np.float32), cell)


def _scene():
    root = Layer("Base", colours=[(0.3, 0.3, 0.2), (0.5, 0.4, 0.2), (0.2, 0.3, 0.1), (0.6, 0.6, 0.5)],
                 colour_noise=NoiseParams(0.05, 0.8, 6, 0.5),
                 bump=BumpParams(True, NoiseParams(0.2, 0.5, 4, 0.5), size_m=0.3))
    root.children = [Layer("Snow", colours=[(1.0, 1.0, 1.0)] * 4, bump=BumpParams(False), noise_seed=3,
                           conditions=Conditions(use_min_height=True, min_height=0.6, height_unit="ratio",
                                                 crossover_height=0.2, use_crossover_noise=True,
                                                 crossover_noise=NoiseParams(0.1, 0.6, 8, 0.5)))]
    return Scene(name="bake", root=root, terrain=TerrainSpec(path="x.raw", cell_size_m=3.0),
                 camera=CameraSpec(x_m=0.0, y_m=-60.0, height_above_terrain_m=30.0, pitch_deg=-20.0),
                 image=ImageSpec(width=64, height=40, samples=4))


def _bspline_point(cp, i, j, s, t):
    def basis(x):
        return np.array([(1 - x) ** 3, 3 * x ** 3 - 6 * x ** 2 + 4, -3 * x ** 3 + 3 * x ** 2 + 3 * x + 1,
                         x ** 3]) / 6.0
    return np.einsum("i,j,ij->", basis(s), basis(t), cp[i:i + 4, j:j + 4])


def test_bspline_heights_are_the_patch_mesh_surface():
    hm = _map()
    h = hm.heights.astype(np.float64) - hm.heights.min()
    cp = np.pad(h, 1)
    cp[0], cp[-1] = 2 * cp[1] - cp[2], 2 * cp[-2] - cp[-3]
    cp[:, 0], cp[:, -1] = 2 * cp[:, 1] - cp[:, 2], 2 * cp[:, -2] - cp[:, -3]
    rows, cols = h.shape
    rng = np.random.default_rng(0)
    for _ in range(20):
        u, v = rng.uniform(0, cols - 1), rng.uniform(0, rows - 1)    # sample-index coordinates
        x = (u - (cols - 1) / 2) * hm.cell_size_m
        y = ((rows - 1) / 2 - v) * hm.cell_size_m
        i, j = min(int(v), rows - 2), min(int(u), cols - 2)
        want = _bspline_point(cp, i, j, v - i, u - j)
        got = bspline_heights(hm, np.array([x]), np.array([y]))[0, 0]
        assert got == pytest.approx(want, abs=1e-9)
    # at a sample the surface is the B-spline average of its neighbours, not the sample itself
    mid = bspline_heights(hm, np.array([0.0]), np.array([0.0]))[0, 0]
    r0, c0 = (rows - 1) // 2, (cols - 1) // 2
    ring = h[r0 - 1:r0 + 2, c0 - 1:c0 + 2]
    w = np.array([1, 4, 1]) / 6.0
    assert mid == pytest.approx(w @ ring @ w, abs=1e-9)


def test_split_is_the_first_octave_a_texel_cannot_resolve():
    scene, hm = _scene(), _map()
    plan = plan_for(scene, hm)
    bake = plan_noise_bake(plan, hm, 256)
    texel = max(bake.extent_x / bake.width, bake.extent_y / bake.height)
    assert bake.entries
    for e in bake.entries.values():
        f = np.asarray(e.tp.frequencies, np.float64)
        assert np.all(f[:e.split] * texel <= RESOLVED)
        assert e.split == e.tp.octaves or f[e.split] * texel > RESOLVED
        assert e.scale == pytest.approx(float(np.sum(e.tp.amplitudes[:e.split])))
    # 5 turbulences (3 colour, bump, crossover) in 2 textures of 3 channels
    assert sorted(bake.entries) == [(0, 0), (0, 1), (0, 2), (0, 3), (1, 4)] and bake.textures == 2
    # a coarser texture bakes fewer octaves, never none of a baked turbulence
    coarse = plan_noise_bake(plan, hm, 32)
    for key, e in (coarse.entries.items() if coarse else ()):
        assert 1 <= e.split <= bake.entries[key].split


def test_textures_hold_the_reference_coarse_octaves_on_the_surface():
    scene, hm = _scene(), _map()
    plan = plan_for(scene, hm)
    bake = plan_noise_bake(plan, hm, 128)
    textures = dict(bake_textures(bake, hm, rows_per_chunk=7))       # chunking must not matter
    xs = bake.x0 + (np.arange(bake.width) + 0.5) * bake.extent_x / bake.width
    ys = bake.y0 + bake.extent_y - (np.arange(bake.height) + 0.5) * bake.extent_y / bake.height
    z = bspline_heights(hm, xs, ys)
    pts = np.stack(np.broadcast_arrays(xs[None, :], ys[:, None], z), axis=-1).astype(np.float32)
    for e in bake.entries.values():
        import dataclasses

        low = dataclasses.replace(e.tp, frequencies=e.tp.frequencies[:e.split],
                                  amplitudes=e.tp.amplitudes[:e.split])
        want = reference.turbulence(pts, low).astype(np.float64)
        texels = decode(textures[e.texture][..., e.channel], e.scale)
        # Aqsis's lookup at the texel centres (texture_filter) gives T_low back, to a code
        got = point_lookup(texels)
        assert np.max(np.abs(got - want)) <= 2 * e.scale * (1 + 2 * MARGIN) / 65535 + 1e-6, \
            (e.layer, e.slot)
        assert want.std() > 0
        assert np.max(np.abs(texels - want)) > 10 * e.scale / 65535     # presharpened


def test_baked_export_reads_its_textures(tmp_path):
    scene, hm = _scene(), _map()
    files = export_scene(scene, tmp_path / "b", heightmap=hm)
    names = [f.name for f in files]
    bake = plan_noise_bake(plan_for(scene, hm), hm, 256)
    assert [n for n in names if n.startswith("rtc_noise_")] == \
        [texture_files(k)[0] for k in range(bake.textures)]
    rib = (tmp_path / "b" / "terrain.rib").read_text()
    for k in range(bake.textures):
        tif, tex = texture_files(k)
        assert f'MakeTexture "{tif}" "{tex}"' in rib
    setting = (tmp_path / "b" / "setting.h").read_text()
    shader_text = "".join((tmp_path / "b" / n).read_text() for n in
                          ("colour.h", "resolve_function.h", "terrain_shader.sl"))
    for e in bake.entries.values():
        kind = {0: "COLOUR1", 1: "COLOUR2", 2: "COLOUR3", 3: "BUMP", 4: "CROSS"}[e.slot]
        key = f"L{e.layer}_{kind}"
        assert f'#define {key}_MAP "{texture_files(e.texture)[1]}"' in setting
        assert f"#define {key}_REST_OCTAVES {e.tp.octaves - e.split}" in setting
        assert f"{key}_MAP" in shader_text
    procedural = export_scene(scene, tmp_path / "p", heightmap=hm, noise="procedural")
    assert not [f for f in procedural if f.name.startswith("rtc_noise_")]
    assert "rtc_turbulence_baked" not in (tmp_path / "p" / "turbulence.h").read_text()


def test_noise_resolution_is_the_users(tmp_path):
    """``noise_resolution`` (--noise-resolution, Export › Noise Resolution) sets the baked
    textures' texels along the map's longer side, and with them the octave split (a finer
    texel bakes more octaves); outside 256..4096 it is one ExportError naming the option,
    nothing written."""
    from OpenImageIO import ImageInput

    from rtc_terrain.rsl_export.rsl_writer import ExportError

    scene, hm = _scene(), _map()
    plan = plan_for(scene, hm)
    for texels in (256, 1024):
        export_scene(scene, tmp_path / f"r{texels}", heightmap=hm, noise_resolution=texels)
        inp = ImageInput.open(str(tmp_path / f"r{texels}" / texture_files(0)[0]))
        assert max(inp.spec().width, inp.spec().height) == texels
        inp.close()
        bake = plan_noise_bake(plan, hm, texels)
        setting = (tmp_path / f"r{texels}" / "setting.h").read_text()
        for e in bake.entries.values():
            if e.slot == 4:
                assert f"#define L{e.layer}_CROSS_REST_OCTAVES {e.tp.octaves - e.split}" in setting
    splits = [plan_noise_bake(plan, hm, t).entries[(1, 4)].split for t in (256, 1024)]
    assert splits[0] < splits[1]
    for bad in (0, 255, 4097, 1024.0, True, "2048"):
        with pytest.raises(ExportError, match="noise resolution") as exc:
            export_scene(scene, tmp_path / f"bad{bad}", heightmap=hm, noise_resolution=bad)
        assert "--noise-resolution" in str(exc.value)
        assert not (tmp_path / f"bad{bad}").exists()

"""The RenderMan export judged by the real renderer: Aqsis 1.8.4's aqsl compiles every shader
and aqsis renders every preset and every case of the hard-case matrix with no ERROR or WARNING
line, into a finite image whose layer masks (AOVs) are the ones the shader computes.

Needs Aqsis (``RTC_AQSIS=prefix``, ``PATH``, or /tmp/aqsis-prefix); skips with how to get it.
Renders are tiny (the presets at 64×40, the hard cases at 32×20) so the file takes about a
minute on two cores.
"""

from __future__ import annotations

import dataclasses
import pathlib
import re

import numpy as np
import pytest

from hard_cases import CASES

from rtc_terrain.rsl_export import aqsis, export_scene
from rtc_terrain.rsl_export.export import aov_names
from rtc_terrain.rsl_export.rib_writer import IMAGE_FILE, RIB_FILE
from rtc_terrain.rsl_export.export import compile_hint
from rtc_terrain.rtc_addon.renderman import export_renderman
from rtc_terrain.terrain_model.scene_io import load_scene
from rtc_terrain.terrain_model.terrain import load_terrain, plan_for

ROOT = pathlib.Path(__file__).resolve().parents[2]
PRESETS = sorted(p.stem for p in (ROOT / "scenes").glob("*.toml"))
ACCEPTED = [c for c in CASES if c.error is None]

TOOLS = aqsis.find_aqsis()
needs_aqsis = pytest.mark.skipif(TOOLS is None, reason=f"Aqsis is not installed: {aqsis.HOW_TO_GET}")


def _small(scene, width, height, samples=4):
    return dataclasses.replace(scene, image=dataclasses.replace(scene.image, width=width,
                                                                height=height, samples=samples))


def _read(path) -> np.ndarray:
    import OpenImageIO as oiio  # noqa: N813

    buf = oiio.ImageBuf(str(path))
    pixels = buf.get_pixels(oiio.FLOAT)
    assert pixels is not None and not buf.has_error, buf.geterror()
    return np.asarray(pixels, dtype=np.float64)


def _render(out: pathlib.Path, files, images):
    for f in files:
        if f.suffix == ".sl":
            slx = aqsis.compile_shader(TOOLS, f)
            assert slx.stat().st_size > 0
    return aqsis.render_rib(TOOLS, out, RIB_FILE, images)


def _check_aovs(out: pathlib.Path, masks, what: str, *, in_unit_range: bool = True):
    """The linear colour AOV is finite and ≥ 0; every mask AOV finite (and within 0..1)."""
    linear = _read(out / "out_linear.exr")
    assert np.all(np.isfinite(linear)) and linear.min() >= 0, f"{what}: non-finite colour"
    for name in masks:
        m = _read(out / f"{name}.exr")
        assert np.all(np.isfinite(m)), (what, name)
        if in_unit_range:
            assert m.min() >= -1e-6 and m.max() <= 1 + 1e-6, (what, name)


@needs_aqsis
@pytest.mark.parametrize("preset", PRESETS)
def test_every_preset_renders_clean_in_aqsis(preset, tmp_path):
    """The one-call path of ``rtc export-rsl --render`` (Cycles' sky baked where the scene has a
    physical sky), then the same export with AOVs: finite colours and masks."""
    scene = _small(load_scene(ROOT / "scenes" / f"{preset}.toml"), 64, 40)
    lines = []
    result = export_renderman(scene, tmp_path / "one", render=True, progress=lines.append)
    assert result.image == tmp_path / "one" / IMAGE_FILE and result.image.stat().st_size > 0
    assert any(line.startswith("compiled terrain_shader.sl") for line in lines)
    assert result.sky_baked == (scene.effects.sky.kind == "physical")
    assert not [p for p in (tmp_path / "one").iterdir() if p.name.startswith(".rtc-aqsis-")]

    out = tmp_path / "aov"
    files = export_scene(scene, out, aovs=True)
    names = aov_names(plan_for(scene, load_terrain(scene)))
    _render(out, files, [IMAGE_FILE] + [n + ".exr" for n in names])
    image = _read(out / IMAGE_FILE)
    assert image.shape[2] == 3 and image.std() > 0, f"{preset}: a blank image"
    _check_aovs(out, names[:-1], preset)


@needs_aqsis
def test_cycles_pixel_filter_renders_finer_and_filters_down(tmp_path):
    """``--pixel-filter cycles``: Aqsis renders 4x finer into ``*_x4.exr``, ``--render`` (and
    ``pixel_filter.finish`` for the AOVs) filters them to the scene's size; the picture and
    the masks are those of Aqsis's own filter, registered (no shift, no flip)."""
    from rtc_terrain.rsl_export.pixel_filter import aqsis_images, finish

    scene = _small(load_scene(ROOT / "scenes" / "default.toml"), 48, 30, 16)
    lines = []
    result = export_renderman(scene, tmp_path / "one", render=True, pixel_filter="cycles",
                              progress=lines.append)
    image = _read(result.image)
    assert image.shape == (30, 48, 3) and np.all(np.isfinite(image)) and image.std() > 0
    assert any("Blackman-Harris" in line for line in lines)
    assert not list((tmp_path / "one").glob("*_x4.exr"))

    names = aov_names(plan_for(scene, load_terrain(scene)))
    outputs = [IMAGE_FILE] + [n + ".exr" for n in names]
    got = {}
    for pf in ("mitchell", "cycles"):
        out = tmp_path / pf
        files = export_scene(scene, out, aovs=True, pixel_filter=pf)
        _render(out, files, aqsis_images(outputs, pf))
        if pf == "cycles":
            assert finish(out, outputs, (48, 30)) == [out / n for n in outputs]
        _check_aovs(out, names[:-1], pf)
        got[pf] = [_read(out / n) for n in outputs]
    assert got["cycles"][0].shape == got["mitchell"][0].shape == (30, 48, 3)
    assert np.abs(got["cycles"][0] - got["mitchell"][0]).mean() < 0.02
    for a, b in zip(got["cycles"][1:-1], got["mitchell"][1:-1]):
        assert np.abs(a - b).mean() < 0.02


@needs_aqsis
@pytest.mark.parametrize("case", ACCEPTED, ids=lambda c: c.name)
def test_every_hard_case_renders_clean_in_aqsis(case, tmp_path):
    scene, heightmap, _, _ = case.make()
    scene = _small(scene, 32, 20, samples=1)
    out = tmp_path / re.sub(r"[^A-Za-z0-9]+", "_", case.name)
    files = export_scene(scene, out, heightmap=heightmap, aovs=True)
    names = aov_names(plan_for(scene, heightmap))
    _render(out, files, [IMAGE_FILE] + [n + ".exr" for n in names])
    image = _read(out / IMAGE_FILE)
    assert image.shape[:2] == (20, 32)
    _check_aovs(out, names[:-1], case.name, in_unit_range=False)


@needs_aqsis
def test_a_failed_render_moves_nothing_and_names_the_problem(tmp_path):
    """A shader the RIB asks for but that is not compiled: aqsis exits 0 and says ERROR; the
    runner raises with that line and leaves no image behind."""
    scene = _small(load_scene(ROOT / "scenes" / "desert.toml"), 32, 20)
    out = tmp_path / "x"
    files = export_scene(scene, out)
    for f in files:
        if f.suffix == ".sl" and f.name != "terrain_shader.sl":
            aqsis.compile_shader(TOOLS, f)
    with pytest.raises(aqsis.AqsisError) as err:
        aqsis.render_rib(TOOLS, out, RIB_FILE, [IMAGE_FILE])
    assert "terrain_shader" in str(err.value) and "ERROR" in str(err.value)
    assert not (out / IMAGE_FILE).exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".rtc-aqsis-")]


@needs_aqsis
def test_a_compile_error_is_reported_even_though_aqsl_exits_0(tmp_path):
    bad = tmp_path / "bad.sl"
    bad.write_text('#include "missing.h"\nsurface bad() { Ci = 1; }\n')
    with pytest.raises(aqsis.AqsisError) as err:
        aqsis.compile_shader(TOOLS, bad)
    assert "missing.h" in str(err.value) or "could not find" in str(err.value)
    assert not (tmp_path / "bad.slx").exists()


def test_missing_aqsis_is_one_clear_error(tmp_path, monkeypatch):
    """Without Aqsis, ``--render`` refuses before writing anything, saying how to get it."""
    monkeypatch.setattr(aqsis, "find_aqsis", lambda env=None: None)
    scene = _small(load_scene(ROOT / "scenes" / "desert.toml"), 32, 20)
    with pytest.raises(aqsis.AqsisError) as err:
        export_renderman(scene, tmp_path / "x", render=True)
    assert "build-aqsis.sh" in str(err.value) and "RTC_AQSIS" in str(err.value)
    assert not (tmp_path / "x").exists()


def test_find_aqsis_looks_at_rtc_aqsis_then_path(tmp_path):
    prefix = tmp_path / "prefix"
    (prefix / "bin").mkdir(parents=True)
    for name in ("aqsl", "aqsis"):
        f = prefix / "bin" / name
        f.write_text("#!/bin/sh\n")
        f.chmod(0o755)
    found = aqsis.find_aqsis({"RTC_AQSIS": str(prefix), "PATH": ""})
    assert found is not None and found.aqsl == str(prefix / "bin" / "aqsl")
    assert found.found_by == "RTC_AQSIS"
    on_path = aqsis.find_aqsis({"PATH": str(prefix / "bin")})
    assert on_path is not None and on_path.found_by == "PATH"


def test_the_printed_hint_compiles_every_shader(tmp_path):
    scene = load_scene(ROOT / "scenes" / "lake.toml")       # haze and water: three extra shaders
    files = export_scene(scene, tmp_path / "x")
    hint = compile_hint(files)
    for name in ("terrain_shader.sl", "rtc_sky.sl", "rtc_haze.sl", "rtc_water.sl"):
        assert f"aqsl {name} -o {name[:-3]}.slx" in hint
    assert hint.endswith("aqsis terrain.rib")


# ---------------------------------------------------------------------------
# big terrains: a coarse patch mesh displaced by the height texture
# ---------------------------------------------------------------------------

def _big_scene(tmp_path, n=1025, mesh="adaptive", cell_y=None):
    y, x = np.mgrid[0:n, 0:n]
    z = 0.5 + 0.3 * np.sin(x / 61.0) * np.cos(y / 47.0) + 0.15 * np.sin((x + 2 * y) / 23.0)
    (tmp_path / "big.r16").write_bytes((z * 65535).astype("<u2").tobytes())
    scene = load_scene(ROOT / "scenes" / "default.toml")
    scene.terrain = dataclasses.replace(scene.terrain, path=str(tmp_path / "big.r16"),
                                        generator=None, cell_size_m=1.0, cell_size_y_m=cell_y,
                                        elevation_range_m=(0.0, 150.0), mesh=mesh)
    scene.camera = dataclasses.replace(scene.camera, x_m=0.0, y_m=-0.35 * n,
                                       height_above_terrain_m=40.0, pitch_deg=-12.0)
    return _small(scene, 96, 54)


def test_a_big_map_exports_a_small_displaced_rib(tmp_path):
    """No Aqsis needed: the displaced export's files, and a RIB a fraction of the full one."""
    import OpenImageIO as oiio  # noqa: N813

    from rtc_terrain.rsl_export.displacement import HEIGHTS_SL, HEIGHTS_TIFF

    scene = _big_scene(tmp_path)
    full = export_scene(dataclasses.replace(scene, terrain=dataclasses.replace(
        scene.terrain, mesh="full")), tmp_path / "full", noise="procedural")
    disp = export_scene(scene, tmp_path / "disp", noise="procedural")
    names = [f.name for f in disp]
    assert HEIGHTS_SL in names and HEIGHTS_TIFF in names
    assert HEIGHTS_SL not in [f.name for f in full]
    rib = (tmp_path / "disp" / RIB_FILE).read_text()
    full_size = (tmp_path / "full" / RIB_FILE).stat().st_size
    assert (tmp_path / "disp" / RIB_FILE).stat().st_size < full_size / 4
    assert rib.index('MakeTexture "rtc_heights.tif" "rtc_heights.tex"') < rib.index("FrameBegin 1")
    assert rib.count('Displacement "rtc_heights"') == 2          # the sun's depth pass too
    bound = float(re.search(r'"displacementbound" "float sphere" \[([0-9.e+-]+)\]', rib).group(1))
    assert 0 < bound <= 0.5 * scene.camera.height_above_terrain_m
    hm = load_terrain(scene)
    back = np.asarray(oiio.ImageBuf(str(tmp_path / "disp" / HEIGHTS_TIFF)).get_pixels(oiio.FLOAT))
    np.testing.assert_array_equal(back.reshape(hm.heights.shape), hm.heights - hm.heights.min())


@needs_aqsis
@pytest.mark.parametrize("cell_y", [None, 1.6], ids=["square", "non-square"])
def test_a_displaced_terrain_renders_clean_and_like_the_full_patch_mesh(tmp_path, cell_y):
    """The displacement shader reads the heights at the patch mesh's samples (with
    non-square cells too: cellx, celly)."""
    scene = _big_scene(tmp_path, cell_y=cell_y)
    pictures = {}
    for mesh in ("full", "adaptive"):
        s = dataclasses.replace(scene, terrain=dataclasses.replace(scene.terrain, mesh=mesh))
        out = tmp_path / mesh
        files = export_scene(s, out, noise="procedural")
        r = _render(out, files, [IMAGE_FILE])
        assert not aqsis.problem_lines(r.log), r.log[-2000:]
        pictures[mesh] = _read(out / IMAGE_FILE)
        assert np.all(np.isfinite(pictures[mesh]))
    diff = np.abs(pictures["full"] - pictures["adaptive"])
    # the same surface (B-spline of the samples); shading normals and the sun's depth map
    # differ a little: measured 0.0095 mean on the default scene
    assert diff.mean() < 0.02, diff.mean()

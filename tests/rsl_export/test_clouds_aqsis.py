"""Clouds (issue 18) rendered by the real Aqsis 1.8.4: the light shader ``rtc_sun.sl`` and the
cloud term of the ``rtc_sky`` imager, against the numpy reference (``CloudPlan``).

* the cloud shadows on flat white ground (sun 60° up, opaque clouds), camera looking straight
  down: the rendered transmittance's IoU of T < ½ ≥ 0.95 and its mean error small;
* the layer seen straight up from below (ambient off: the pixel is opacity × the cloud's
  radiance): IoU of opacity ≥ ½ ≥ 0.95;
* the hard-case matrix's cloud cases: compiled by ``aqsl``, rendered at 32×20 by ``aqsis`` with
  no ERROR or WARNING line, the linear colour AOV finite, the picture not black.

Skipped, saying how to get Aqsis, when it is absent. ``RTC_CLOUDS_REPORT=1`` prints the IoUs.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re

import numpy as np
import pytest

from hard_cases import CLOUD_CASES

from rtc_terrain.rsl_export import aqsis, export_scene
from rtc_terrain.rsl_export.export import aov_names
from rtc_terrain.rsl_export.rib_writer import IMAGE_FILE, RIB_FILE, camera_position, camera_world_matrix
from rtc_terrain.terrain_model.colour import srgb_to_linear
from rtc_terrain.terrain_model.effects import plan_effects
from rtc_terrain.terrain_model.heightmap import Heightmap
from rtc_terrain.terrain_model.layers import BumpParams, Layer
from rtc_terrain.terrain_model.scene import CameraSpec, ImageSpec, Scene, SunSpec, TerrainSpec
from rtc_terrain.terrain_model.terrain import plan_for

TOOLS = aqsis.find_aqsis()
pytestmark = pytest.mark.skipif(TOOLS is None,
                                reason=f"Aqsis is not installed: {aqsis.HOW_TO_GET}")
IOU_MIN = 0.95
W, H = 96, 60
#: The reference is averaged over SS × SS points a pixel (Aqsis antialiases: its pixels are
#: filtered, its texture lookups too).
SS = 4


def _report(what, value):
    if os.environ.get("RTC_CLOUDS_REPORT"):
        print(f"\n[clouds] {what}: {value}")


def flat_map(n=65, cell=8.0) -> Heightmap:
    return Heightmap(np.zeros((n, n), np.float32), cell, "flat", "generated")


def flat_scene(camera, **clouds) -> Scene:
    """A flat white 512 m map, ambient off, Ka 0, sun 60° up with strength π (RenderMan
    intensity 1): the ground shows sin 60° × the transmittance."""
    s = Scene(name="clouds",
              root=Layer("White", colours=[(1.0, 1.0, 1.0)] * 4, bump=BumpParams(enabled=False),
                         ka=0.0),
              terrain=TerrainSpec(path="unused.r16"), camera=camera,
              sun=SunSpec(azimuth_deg=120.0, elevation_deg=60.0, strength=math.pi, angle_deg=0.0,
                          colour=(1.0, 1.0, 1.0)),
              image=ImageSpec(width=W, height=H, samples=4, denoise=False))
    s.ambient.strength = 0.0
    c = s.effects.clouds
    c.enabled, c.altitude_m, c.feature_size_m, c.coverage, c.density = True, 150.0, 80.0, 0.5, 1e6
    c.softness, c.seed = 0.2, 4
    for k, v in clouds.items():
        setattr(c, k, v)
    return s


def _render(scene, heightmap, out, aovs=False):
    files = export_scene(scene, out, heightmap=heightmap, aovs=aovs)
    for f in files:
        if f.suffix == ".sl":
            assert aqsis.compile_shader(TOOLS, f).stat().st_size > 0
    images = [IMAGE_FILE] + ([n + ".exr" for n in aov_names(plan_for(scene, heightmap))]
                             if aovs else [])
    result = aqsis.render_rib(TOOLS, out, RIB_FILE, images)   # raises on ERROR/WARNING lines
    assert not aqsis.problem_lines(result.log)
    return files


def _read(path) -> np.ndarray:
    import OpenImageIO as oiio  # noqa: N813

    buf = oiio.ImageBuf(str(path))
    px = buf.get_pixels(oiio.FLOAT)
    assert px is not None and not buf.has_error, buf.geterror()
    return np.asarray(px, dtype=np.float64)


def _pixel_rays(scene, heightmap, ss=1):
    """(eye, (H·ss, W·ss, 3) ray directions through ss × ss points a pixel) as the rtc_sky
    imager makes them (``world.sky_request``)."""
    pos = camera_position(scene, heightmap)
    m = camera_world_matrix(pos, scene.camera.heading_deg, scene.camera.pitch_deg)
    tan_x = math.tan(math.radians(scene.camera.fov_deg) / 2)
    tan_y = tan_x * H / W
    sx = 2 * (np.arange(W * ss) + 0.5) / (W * ss) - 1
    sy = 1 - 2 * (np.arange(H * ss) + 0.5) / (H * ss)
    d = (-m[:3, 2][None, None, :] + sx[None, :, None] * (m[:3, 0] * tan_x)[None, None, :]
         + sy[:, None, None] * (m[:3, 1] * tan_y)[None, None, :])
    return pos, d


def _on_plane(pos, d, z):
    k = (z - pos[2]) / d[..., 2]
    return pos[0] + k * d[..., 0], pos[1] + k * d[..., 1]


def _pixel_mean(v, ss=SS):
    return v.reshape(H, ss, W, ss).mean(axis=(1, 3))


def _iou(a, b):
    return float((a & b).sum()) / max(float((a | b).sum()), 1.0)


def test_aqsis_cloud_shadows_are_the_reference_transmittance(tmp_path):
    hm = flat_map()
    s = flat_scene(CameraSpec(x_m=0.0, y_m=0.0, height_above_terrain_m=100.0, pitch_deg=-90.0,
                              fov_deg=100.0))
    _render(s, hm, tmp_path / "shadow")
    lin = srgb_to_linear(_read(tmp_path / "shadow" / IMAGE_FILE)[..., :3]).mean(axis=-1)
    t = lin / math.sin(math.radians(60.0))
    c = plan_effects(s, hm).clouds
    pos, d = _pixel_rays(s, hm, SS)
    x, y = _on_plane(pos, d, 0.0)
    want = _pixel_mean(c.transmittance(np.stack([x, y, np.zeros_like(x)], -1)))
    iou = _iou(t < 0.5, want < 0.5)
    _report("Aqsis shadow IoU", round(iou, 4))
    _report("Aqsis shadow mean |dT|", round(float(np.abs(t - want).mean()), 5))
    assert 0.2 < float((want < 0.5).mean()) < 0.8           # a pattern, not a flat field
    assert iou >= IOU_MIN
    assert float(np.abs(t - want).mean()) < 0.04


def test_aqsis_sky_shows_the_reference_coverage(tmp_path):
    hm = flat_map()
    s = flat_scene(CameraSpec(x_m=10.0, y_m=-20.0, height_above_terrain_m=10.0, pitch_deg=90.0,
                              fov_deg=100.0), density=3.0)
    _render(s, hm, tmp_path / "view")
    lin = srgb_to_linear(_read(tmp_path / "view" / IMAGE_FILE)[..., :3])
    c = plan_effects(s, hm).clouds
    o = (lin / c.radiance[None, None, :]).mean(axis=-1)     # world black: pixel = o · cloud
    pos, d = _pixel_rays(s, hm, SS)
    x, y = _on_plane(pos, d, c.altitude_m)
    want = _pixel_mean(c.opacity(x, y))
    half = 0.5 * c.opacity_max
    iou = _iou(o >= half, want >= half)
    _report("Aqsis sky opacity IoU", round(iou, 4))
    _report("Aqsis sky opacity mean |diff|", round(float(np.abs(o - want).mean()), 5))
    assert 0.2 < float((want >= half).mean()) < 0.8
    assert iou >= IOU_MIN
    assert float(np.abs(o - want).mean()) < 0.05


@pytest.mark.parametrize("case", [c for c in CLOUD_CASES if c.error is None],
                         ids=lambda c: c.name)
def test_cloud_hard_case_renders_clean_in_aqsis(case, tmp_path):
    scene, heightmap, _, _ = case.make()
    scene = dataclasses.replace(scene, image=dataclasses.replace(scene.image, width=32,
                                                                 height=20, samples=1))
    out = tmp_path / re.sub(r"[^A-Za-z0-9]+", "_", case.name)
    _render(scene, heightmap, out, aovs=True)
    image = _read(out / IMAGE_FILE)
    assert image.shape[:2] == (20, 32) and np.all(np.isfinite(image))
    assert image.mean() > 1e-3, f"{case.name}: a black frame"
    linear = _read(out / "out_linear.exr")
    assert np.all(np.isfinite(linear)) and linear.min() >= 0, case.name

"""A latitude–longitude picture of the scene's Cycles world, for the RenderMan export's sky.

RenderMan has no sky model: the export's ``rtc_sky`` imager looks the sky up
in this picture instead (``rsl_export.world``). :func:`bake_world_latlong`
builds the world exactly as ``build_scene`` does (``scene_setup.setup_world``:
the physical sky with its sun where the lamp is, the haze below the horizon)
in a temporary scene with nothing else in it, renders it with an
equirectangular camera and returns linear RGB. Layout (measured): image row 0
is the zenith, the last row the nadir; column centres run from azimuth −180°
at the left over north (0°) in the middle to east (+90°) at three quarters:
``s = 0.5 + azimuth/360°``, ``t = 0.5 − elevation/180°``.
"""

from __future__ import annotations

import math
import os
import pathlib
import tempfile

import numpy as np

import bpy

from ..terrain_model.terrain import sun_direction
from .render_file import read_pixels
from .scene_setup import setup_world

__all__ = ["bake_world_latlong", "SKY_BAKE_WIDTH"]

#: Columns of the baked picture (rows: half as many): 0.7° a texel.
SKY_BAKE_WIDTH = 512


def bake_world_latlong(scene_spec, effects=None, *, width: int = SKY_BAKE_WIDTH,
                       samples: int = 16) -> np.ndarray:
    """(width/2, width, 3) float32 linear radiance of the scene's world, lat-long (see above).

    ``effects`` is the scene's ``EffectsPlan`` (for the haze below the horizon). Everything
    it creates (scene, world, camera) is removed again, also when the render fails.
    """
    width = max(8, int(width))
    height = width // 2
    bake = bpy.data.scenes.new("RTC Sky Bake")
    cam_data = obj = world = None
    fd, tmp = tempfile.mkstemp(prefix="rtc-sky-", suffix=".exr")
    os.close(fd)
    try:
        world = setup_world(scene_spec, bake, name="RTC Sky Bake World",
                            sun_direction=tuple(sun_direction(scene_spec.sun.azimuth_deg,
                                                              scene_spec.sun.elevation_deg)),
                            haze=effects.haze if effects is not None else None)
        cam_data = bpy.data.cameras.new("RTC Sky Bake Camera")
        cam_data.type = "PANO"
        if hasattr(cam_data, "panorama_type"):
            cam_data.panorama_type = "EQUIRECTANGULAR"
        else:                                              # Blender 4.2–4.x
            cam_data.cycles.panorama_type = "EQUIRECTANGULAR"
        obj = bpy.data.objects.new("RTC Sky Bake Camera", cam_data)
        obj.rotation_euler = (math.radians(90.0), 0.0, 0.0)   # centre of the picture: north
        bake.collection.objects.link(obj)
        bake.camera = obj
        r = bake.render
        r.engine = "CYCLES"
        r.resolution_x, r.resolution_y, r.resolution_percentage = width, height, 100
        r.film_transparent = False
        bake.cycles.samples = int(samples)
        bake.cycles.use_denoising = False
        bake.cycles.use_adaptive_sampling = False
        bake.cycles.device = "CPU"
        r.image_settings.file_format = "OPEN_EXR"
        r.image_settings.color_depth = "32"
        r.filepath = tmp
        r.use_file_extension = False
        bpy.ops.render.render(write_still=True, scene=bake.name)
        rgb = read_pixels(tmp)[::-1, :, :3]          # linear float RGBA, bottom row first
        return np.ascontiguousarray(np.nan_to_num(rgb, nan=0.0, posinf=0.0, neginf=0.0).clip(0.0, None))
    finally:
        bpy.data.scenes.remove(bake)
        if obj is not None:
            bpy.data.objects.remove(obj)
        if cam_data is not None:
            bpy.data.cameras.remove(cam_data)
        if world is not None:
            bpy.data.worlds.remove(world)
        pathlib.Path(tmp).unlink(missing_ok=True)

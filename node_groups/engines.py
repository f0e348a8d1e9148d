"""The render engine of a built scene: Cycles (the default) or EEVEE.

The node groups are plain shader nodes, so EEVEE renders the same materials (its
own approximation of the light transport: a bias against Cycles that the quality
probe measures per scene, ``node_groups.probe``). EEVEE's identifier changed:
``BLENDER_EEVEE_NEXT`` in Blender 4.2 – 4.4, ``BLENDER_EEVEE`` from 4.5/5.0.
"""

from __future__ import annotations

import bpy

from ..terrain_model.scene import ENGINES

__all__ = ["ENGINES", "EEVEE_SAMPLES", "eevee_identifier", "use_engine", "gpu_devices"]

#: EEVEE's render samples (temporal anti-aliasing) when a target chooses it.
EEVEE_SAMPLES = 16


def eevee_identifier() -> str | None:
    """This Blender's identifier for EEVEE (None when it has none)."""
    items = {i.identifier for i in
             bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items}
    for name in ("BLENDER_EEVEE_NEXT", "BLENDER_EEVEE"):
        if name in items:
            return name
    return None


def use_engine(scene, engine: str, samples: int | None = None) -> None:
    """Render ``scene`` with ``engine`` ("cycles" or "eevee"); for EEVEE, ``samples`` are
    its render samples (default :data:`EEVEE_SAMPLES`). Cycles' own settings are kept."""
    if engine == "eevee":
        ident = eevee_identifier()
        if ident is None:
            raise RuntimeError("this Blender has no EEVEE render engine")
        scene.render.engine = ident
        scene.eevee.taa_render_samples = int(samples or EEVEE_SAMPLES)
    else:
        scene.render.engine = "CYCLES"


#: The GPU compute back ends Cycles can list (their devices are real GPUs).
GPU_KINDS = ("OPTIX", "CUDA", "HIP", "METAL", "ONEAPI")


def gpu_devices() -> list:
    """Names of the GPUs Cycles finds here (empty: none — EEVEE would then run through
    software OpenGL, where compiling the terrain's shaders took over 20 CPU minutes on the
    2-core test machine). The bpy module has no GPU query in background mode, so Cycles'
    device list stands in for it."""
    try:
        prefs = bpy.context.preferences.addons["cycles"].preferences
    except (KeyError, AttributeError):
        return []
    names = []
    for kind in GPU_KINDS:
        try:
            devices = prefs.get_devices_for_type(kind) or []
        except (RuntimeError, TypeError, ValueError):
            continue
        names += [d.name for d in devices if getattr(d, "type", "") == kind]
    return names

"""RSL/RIB export: the thesis's original path to Aqsis 1.8, from the same model.

No bpy here: the exporter compiles the model's :class:`ScenePlan` into the
shader modules (``setting.h``, ``turbulence.h``, ``colour.h``,
``bump_mapping.h``, ``resolve_function.h``, ``terrain_shader.sl``) and a RIB
scene (``terrain.rib``). See ``docs/aqsis.md``.
"""

from .export import EXPORT_FILES, export_scene
from .rsl_writer import ExportError, rtc_version

__all__ = ["export_scene", "ExportError", "EXPORT_FILES", "rtc_version"]

"""The Cycles back end: a ``ScenePlan`` compiled into shader node groups (bpy).

Groups mirror the thesis's RSL modules (spec §4):

=========================== ============================= =========================
group                       module                        built by
=========================== ============================= =========================
"RTC Turbulence <n>"        ``turbulence.h`` (n octaves)  :func:`build_turbulence_group`
"RTC Four Colour"           ``colour.h`` (colour mix)     :func:`build_four_colour_group`
"RTC Bump"                  ``bump_mapping.h``            :func:`build_bump_group`
"RTC Resolve <signature>"   ``resolve_function.h``        :func:`build_resolve_group`
"RTC Terrain Inputs"        P, height, slope              :func:`build_terrain_inputs_group`
=========================== ============================= =========================

:func:`build_terrain_material` assembles them into the terrain material
(``terrain_shader.sl``); :func:`declare_aovs` declares its test AOVs on a view
layer.
Mesh, scene set-up and orchestration live in ``mesh.py``, ``scene_setup.py``
and ``build.py``.
"""

from .bump import build_bump_group
from .datablocks import PREFIX, TAG, remove_unused_rtc_groups
from .four_colour import build_four_colour_group
from .material import build_terrain_material, declare_aovs, rebuild_report
from .resolve import build_resolve_group, resolve_group_name
from .terrain_inputs import build_terrain_inputs_group
from .turbulence import build_turbulence_group, turbulence_group_name

__all__ = [
    "PREFIX", "TAG",
    "build_bump_group", "build_four_colour_group", "build_resolve_group",
    "build_terrain_inputs_group", "build_terrain_material", "build_turbulence_group",
    "declare_aovs", "rebuild_report", "remove_unused_rtc_groups", "resolve_group_name",
    "turbulence_group_name",
]

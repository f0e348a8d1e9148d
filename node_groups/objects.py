"""Get or create the tagged object RTC builds into (terrain, camera, sun, water, haze box).

One rule for all of them: an object of that name is reused if it has the right type
(and, with ``own_only``, is RTC's); its data is reused when it is RTC's and used by
this object alone, else the object gets fresh data of the same name (a mesh keeps its
material slots) and the old data is removed if nothing uses it any more. Object and
data are tagged (``datablocks.tag``) and the object is linked into ``collection``
unless it is in it (or in one of its children) already. A name taken by something
else raises :class:`~.errors.SetupError` naming it and the fix.
"""

from __future__ import annotations

import bpy

from .datablocks import is_rtc, tag
from .errors import SetupError

__all__ = ["get_or_create_object"]

_DATA = {"MESH": "meshes", "CAMERA": "cameras", "LIGHT": "lights"}


def get_or_create_object(name: str, kind: str, collection, *, new_data=None,
                         own_only: bool = False):
    """The object ``name`` of type ``kind`` ("MESH", "CAMERA", "LIGHT"), set up as above.

    ``new_data(name)`` makes fresh data (default ``bpy.data.meshes.new`` /
    ``cameras.new``; lights need one, e.g. ``lambda n: bpy.data.lights.new(n, "SUN")``).
    """
    datas = getattr(bpy.data, _DATA[kind])
    new_data = new_data or datas.new
    obj = bpy.data.objects.get(name)
    if obj is not None and obj.type != kind:
        raise SetupError(f"an object named {name!r} exists and is a {obj.type.lower()}, not a "
                         f"{kind.lower()} (rename or delete it)")
    if obj is not None and own_only and not is_rtc(obj):
        raise SetupError(f"an object named {name!r} exists and is not RTC's (rename or delete it)")
    if obj is None:
        data = datas.get(name)
        if data is None or not is_rtc(data) or data.users:
            data = new_data(name)
        obj = bpy.data.objects.new(name, data)
    data = obj.data
    if not is_rtc(data) or data.users > 1:
        old = data
        data = new_data(name)
        if kind == "MESH":
            for mat in old.materials:
                data.materials.append(mat)
        obj.data = data
        if old.users == 0:
            datas.remove(old)
    if data.name != name:
        clash = datas.get(name)
        if clash is not None and clash is not data and clash.users == 0 and is_rtc(clash):
            datas.remove(clash)
        data.name = name
    tag(obj)
    tag(data)
    if obj.name not in collection.all_objects:
        collection.objects.link(obj)
    return obj

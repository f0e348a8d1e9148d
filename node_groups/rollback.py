"""Undo a failed build: remove every datablock created since a snapshot.

``with rollback_on_error(): ...`` — the one implementation the scene build, the
sidebar's terrain import and any other multi-datablock step use, so an
exception half-way leaves no new objects, meshes, materials, node groups,
lights, cameras, images, worlds or textures behind (datablocks that existed
before are not touched: they are restored by the caller's own logic or by undo).
"""

from __future__ import annotations

import contextlib

import bpy

__all__ = ["COLLECTIONS", "snapshot", "remove_created", "rollback_on_error"]

#: The bpy.data collections a build can add to; objects first (they use the others).
COLLECTIONS = ("objects", "meshes", "materials", "node_groups", "lights", "cameras", "images",
               "worlds", "textures")


def snapshot() -> dict:
    """The pointers of every datablock now in :data:`COLLECTIONS`."""
    return {name: {id_.as_pointer() for id_ in getattr(bpy.data, name)} for name in COLLECTIONS}


def remove_created(before: dict) -> list:
    """Remove every datablock not in ``before`` (objects first, then their data); their names."""
    removed = []
    for name in COLLECTIONS:
        coll = getattr(bpy.data, name)
        for id_ in [i for i in coll if i.as_pointer() not in before[name]]:
            try:
                label = id_.name
                coll.remove(id_)
                removed.append(label)
            except (ReferenceError, RuntimeError):
                pass
    return removed


@contextlib.contextmanager
def rollback_on_error():
    """Run the block; if it raises (anything, also Ctrl-C), remove what it created."""
    before = snapshot()
    try:
        yield
    except BaseException:
        remove_created(before)
        raise

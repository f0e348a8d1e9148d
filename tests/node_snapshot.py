"""Canonical, JSON-ready dump of an RTC material's node graph (for tests).

``snapshot_material(material)`` returns::

    {"material": name,
     "tree": {"nodes": [...], "links": [...]},
     "groups": {group name: {"interface": [...], "nodes": [...], "links": [...]}}}

* nodes are sorted by (bl_idname, name); each lists its semantic properties
  (operation, data type, …; see :data:`PROPERTIES`), the group it
  instantiates, and the values of its enabled, unlinked inputs that differ
  from a fresh node's defaults (a group node's defaults are its interface's);
* socket keys are names, with ``[k]`` appended where several enabled
  sockets of a node share a name (Math's "Value", Mix Shader's "Shader");
  identifiers are not used (group sockets' identifiers are generated);
  names that Blender renamed between 4.2 and 5.0 are written with their 5.0
  name (:data:`SOCKET_NAME_ALIASES`);
* links are ``[from node, from socket, to node, to socket]``, sorted;
* floats are rounded to 6 significant digits;
* RTC groups (tagged ``rtc_generated``) reached from the material are dumped
  once each, recursively.
"""

from __future__ import annotations

import json
import os
import pathlib

import bpy

from rtc_terrain.node_groups.datablocks import is_rtc

#: Node properties recorded when a node has them.
PROPERTIES = (
    "operation", "data_type", "blend_type", "clamp_factor", "clamp_result", "factor_mode",
    "interpolation_type", "clamp", "use_clamp", "noise_dimensions", "noise_type", "normalize",
    "vector_type", "convert_from", "convert_to", "aov_name", "target", "is_active_output",
    "invert", "from_instancer", "object",
)


def _round(v):
    if isinstance(v, bool) or v is None or isinstance(v, (int, str)):
        return v
    if isinstance(v, float):
        r = float(f"{v:.6g}")
        return 0.0 if r == 0 else r
    if isinstance(v, bpy.types.ID):
        return v.name
    try:
        return [_round(x) for x in v]
    except TypeError:
        return str(v)


#: Socket names that changed between Blender versions → the 5.0 name, so one
#: snapshot serves every supported version (Blender 4.2 still calls the Noise
#: Texture's and the Mix Shader's "Factor" "Fac"; the identifier is "Fac" in both).
SOCKET_NAME_ALIASES = {"Fac": "Factor"}


def _name(s) -> str:
    return SOCKET_NAME_ALIASES.get(s.name, s.name)


def _key(sockets, s):
    same = [x for x in sockets if x.enabled and _name(x) == _name(s)]
    if len(same) <= 1:
        return _name(s)
    ptr = s.as_pointer()
    return f"{_name(s)}[{[x.as_pointer() for x in same].index(ptr)}]"


class _Defaults:
    """Socket defaults of fresh nodes, by node type and socket identifier."""

    def __init__(self):
        self._tree = None
        self._cache = {}

    def get(self, node):
        if node.bl_idname not in self._cache:
            if self._tree is None:
                self._tree = bpy.data.node_groups.new("snapshot scratch", "ShaderNodeTree")
            fresh = self._tree.nodes.new(node.bl_idname)
            self._cache[node.bl_idname] = {
                s.identifier: _round(s.default_value) for s in fresh.inputs
                if hasattr(s, "default_value")}
        return self._cache[node.bl_idname]

    def close(self):
        if self._tree is not None:
            bpy.data.node_groups.remove(self._tree)
            self._tree = None


def _group_defaults(node):
    out = {}
    if node.node_tree is None:
        return out
    for item in node.node_tree.interface.items_tree:
        if item.item_type == "SOCKET" and item.in_out == "INPUT" and hasattr(item, "default_value"):
            out[item.identifier] = _round(item.default_value)
    return out


def _dump_node(node, defaults, groups, pending):
    entry = {"name": node.name, "type": node.bl_idname}
    if node.label:
        entry["label"] = node.label
    props = {}
    for attr in PROPERTIES:
        if hasattr(node, attr):
            props[attr] = _round(getattr(node, attr))
    if node.bl_idname == "ShaderNodeGroup":
        entry["group"] = node.node_tree.name if node.node_tree else None
        if node.node_tree is not None and is_rtc(node.node_tree) and node.node_tree.name not in groups:
            groups[node.node_tree.name] = None
            pending.append(node.node_tree)
        base = _group_defaults(node)
    elif node.bl_idname in ("NodeGroupInput", "NodeGroupOutput"):
        base = None
    else:
        base = defaults.get(node)
    if props:
        entry["props"] = props
    values = {}
    if base is not None:
        for s in node.inputs:
            if not s.enabled or s.is_linked or not hasattr(s, "default_value"):
                continue
            v = _round(s.default_value)
            if v != base.get(s.identifier):
                values[_key(node.inputs, s)] = v
    if node.bl_idname in ("ShaderNodeRGB", "ShaderNodeValue"):
        values["<output>"] = _round(node.outputs[0].default_value)
    if values:
        entry["inputs"] = values
    if node.mute:
        entry["mute"] = True
    return entry


def _dump_tree(tree, defaults, groups, pending):
    nodes = sorted(tree.nodes, key=lambda n: (n.bl_idname, n.name))
    links = sorted(
        [lk.from_node.name, _key(lk.from_node.outputs, lk.from_socket),
         lk.to_node.name, _key(lk.to_node.inputs, lk.to_socket)]
        + (["muted"] if lk.is_muted else [])
        for lk in tree.links)
    return {"nodes": [_dump_node(n, defaults, groups, pending) for n in nodes], "links": links}


def _interface(tree):
    out = []
    for item in tree.interface.items_tree:
        if item.item_type != "SOCKET":
            continue
        row = [item.in_out, item.name, item.socket_type]
        if item.in_out == "INPUT" and hasattr(item, "default_value"):
            row.append(_round(item.default_value))
            if item.hide_value:
                row.append("hide_value")
        out.append(row)
    return out


def snapshot_tree(tree) -> dict:
    """Canonical dump of any shader node tree (and the RTC groups it uses)."""
    defaults = _Defaults()
    groups, pending = {}, []
    try:
        body = _dump_tree(tree, defaults, groups, pending)
        while pending:
            g = pending.pop()
            groups[g.name] = {"interface": _interface(g), **_dump_tree(g, defaults, groups, pending)}
    finally:
        defaults.close()
    return {"tree": body, "groups": {k: groups[k] for k in sorted(groups)}}


def snapshot_material(material) -> dict:
    """Canonical dump of ``material``'s node tree, recursing into RTC groups."""
    return {"material": material.name, **snapshot_tree(material.node_tree)}


# ---------------------------------------------------------------------------
# reviewed snapshot files (tests/snapshots/*.json)
# ---------------------------------------------------------------------------

SNAPSHOTS = pathlib.Path(__file__).resolve().parent / "snapshots"


def format_snapshot(obj, indent: str = "") -> str:
    """JSON with sorted keys; lists of scalars (links, vectors) kept on one line."""
    inner = indent + "  "
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        items = [f"{inner}{json.dumps(k)}: {format_snapshot(obj[k], inner)}" for k in sorted(obj)]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(obj, list) and any(isinstance(x, (dict, list)) for x in obj):
        return "[\n" + ",\n".join(inner + format_snapshot(x, inner) for x in obj) + "\n" + indent + "]"
    return json.dumps(obj)


def check_snapshot(name: str, snap: dict) -> None:
    """``snap`` equals the reviewed ``tests/snapshots/<name>.json``; a missing file is written
    and fails (review it); ``RTC_UPDATE_SNAPSHOTS=1`` rewrites it."""
    import pytest

    path = SNAPSHOTS / f"{name}.json"
    text = format_snapshot(snap) + "\n"
    if os.environ.get("RTC_UPDATE_SNAPSHOTS") or not path.exists():
        SNAPSHOTS.mkdir(exist_ok=True)
        existed = path.exists()
        path.write_text(text, encoding="utf-8")
        if not existed:
            pytest.fail(f"snapshot {path.name} was missing and has been written: review it")
        return
    assert json.loads(text) == json.loads(path.read_text(encoding="utf-8")), (
        f"graph differs from reviewed snapshot {path.name}; if intended, rerun with "
        "RTC_UPDATE_SNAPSHOTS=1 and review the diff")

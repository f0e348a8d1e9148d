"""Dotted field paths into a scene dict, and the values a sweep or ``--set`` gives them.

A path addresses one field of the dict that ``scene_io.scene_to_dict`` makes
(the TOML file's own structure)::

    sun.elevation_deg
    image.seed
    terrain.generator.seed
    terrain.generator.params.octaves      # params is free-form: new keys allowed
    layers[3].conditions.min_height       # layers in pre-order, [0] = the base
    layers[Snow].conditions.min_height    # ... or by (unique) layer name
    layers[1].colours[2]                  # an element of a list

Values are TOML scalars or arrays (``30``, ``2.5``, ``true``, ``"#ffffff"``,
``[1, 0.9, 0.8]``); anything that is not valid TOML is taken as a plain
string. A list of values is split at top-level commas
(``sun.colour=[1,1,1],[1,0.9,0.8]`` is two values).

No bpy, no dask. Errors are :class:`FieldPathError` (an ``RTCError``) naming
the path and what is wrong.
"""

from __future__ import annotations

import re
import tomllib

from ..terrain_model.errors import RTCError

__all__ = ["FieldPathError", "parse_path", "format_path", "get_field", "set_field",
           "parse_value", "split_values", "parse_assignment", "FREE_FORM_TABLES"]

#: Tables whose keys are not fixed by the schema (generator keywords): a path may add keys.
FREE_FORM_TABLES = ("params",)

_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
_SEGMENT = re.compile(rf"({_NAME})((?:\[[^\[\]]+\])*)")
_INDEX = re.compile(r"\[([^\[\]]+)\]")


class FieldPathError(RTCError):
    """A dotted field path that does not name a field, or a value that cannot be parsed."""

    def __init__(self, path: str, reason: str):
        self.path = path
        self.reason = reason
        super().__init__(f"{path}: {reason}")


class ByName(str):
    """A list index given as a name (``layers[Snow]``): the item whose ``name`` is this."""


def parse_path(text: str) -> list:
    """``"layers[3].conditions.min_height"`` → ``["layers", 3, "conditions", "min_height"]``.

    Integer indices become ints; other bracketed indices :class:`ByName`.
    """
    if not isinstance(text, str) or not text.strip():
        raise FieldPathError(repr(text), "is not a field path (e.g. sun.elevation_deg)")
    text = text.strip()
    out = []
    for part in text.split("."):
        m = _SEGMENT.fullmatch(part)
        if not m:
            raise FieldPathError(text, f"{part!r} is not a field name (letters, digits, _ and "
                                       "[index])")
        out.append(m.group(1))
        for idx in _INDEX.findall(m.group(2)):
            idx = idx.strip()
            if re.fullmatch(r"-?\d+", idx):
                out.append(int(idx))
            else:
                out.append(ByName(idx.strip("'\"")))
    return out


def format_path(parts) -> str:
    text = ""
    for p in parts:
        if isinstance(p, ByName):
            text += f"[{p}]"
        elif isinstance(p, int):
            text += f"[{p}]"
        else:
            text += ("." if text else "") + p
    return text


def _step(node, part, parts_so_far, full):
    where = format_path(parts_so_far) or "the scene"
    if isinstance(part, (int, ByName)):
        if not isinstance(node, list):
            raise FieldPathError(full, f"{where} is not a list; it cannot take [{part}]")
        if isinstance(part, ByName):
            hits = [i for i, item in enumerate(node)
                    if isinstance(item, dict) and item.get("name") == str(part)]
            if len(hits) != 1:
                names = [item.get("name") for item in node if isinstance(item, dict)]
                raise FieldPathError(full, f"{where} has {'no' if not hits else 'several'} "
                                           f"entries named {str(part)!r}; names: "
                                           + ", ".join(repr(n) for n in names))
            return hits[0]
        if not 0 <= part < len(node):
            raise FieldPathError(full, f"{where} has {len(node)} entries "
                                       f"(indices 0..{len(node) - 1}), not [{part}]")
        return part
    if node is None:
        raise FieldPathError(full, f"{where} is not set in this scene")
    if not isinstance(node, dict):
        raise FieldPathError(full, f"{where} is a value, not a table: it has no field {part!r}")
    if part not in node:
        raise FieldPathError(full, f"{part!r} is not a field of {where}; known: "
                                   + ", ".join(sorted(node)))
    return part


def get_field(data: dict, path):
    """The value at ``path`` (a string or the list from :func:`parse_path`)."""
    parts = parse_path(path) if isinstance(path, str) else list(path)
    full = format_path(parts)
    node = data
    for i, part in enumerate(parts):
        key = _step(node, part, parts[:i], full)
        node = node[key]
    return node


def set_field(data: dict, path, value) -> None:
    """Set the field at ``path`` in ``data`` (in place).

    The field must exist (so a typo fails here, naming the known fields),
    except inside a free-form table (:data:`FREE_FORM_TABLES`). It must be a
    value, not a whole table. An int given for a float field becomes a float
    (so ``min_height=30`` and ``=30.0`` are one task); the scene's own
    validation (``scene_from_dict``) checks everything else.
    """
    parts = parse_path(path) if isinstance(path, str) else list(path)
    full = format_path(parts)
    node = data
    for i, part in enumerate(parts[:-1]):
        key = _step(node, part, parts[:i], full)
        node = node[key]
    last = parts[-1]
    free = (isinstance(node, dict) and len(parts) >= 2 and isinstance(parts[-2], str)
            and parts[-2] in FREE_FORM_TABLES and isinstance(last, str))
    if free and last not in node:
        node[last] = value
        return
    key = _step(node, last, parts[:-1], full)
    old = node[key]
    if isinstance(old, dict):
        raise FieldPathError(full, "is a table; name one of its fields: " + ", ".join(sorted(old)))
    if isinstance(old, float) and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    node[key] = value


def parse_value(text: str):
    """A TOML scalar or array (``30``, ``2.5``, ``true``, ``[1, 2]``, ``"a b"``), else the text."""
    s = text.strip()
    if not s:
        raise FieldPathError(repr(text), "is an empty value")
    try:
        return tomllib.loads(f"v = {s}")["v"]
    except tomllib.TOMLDecodeError:
        return s


def split_values(text: str) -> list:
    """Split at commas that are outside brackets, braces and quotes."""
    parts, depth, quote, cur = [], 0, None, []
    for ch in text:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = None
            continue
        if ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur))
    return parts


def parse_assignment(text: str, *, many: bool = True) -> tuple:
    """``"KEY=V1,V2"`` → ``("KEY", [v1, v2])`` (``many=False``: ``("KEY", v)``).

    The path is parsed (syntax only; whether it exists is checked against a
    scene by :func:`set_field`).
    """
    key, eq, rest = text.partition("=")
    key = key.strip()
    if not eq or not key:
        raise FieldPathError(repr(text), "is not KEY=VALUE (e.g. sun.elevation_deg=20,35)")
    parse_path(key)
    if not many:
        return key, parse_value(rest)
    raw = split_values(rest)
    if any(not r.strip() for r in raw):
        raise FieldPathError(key, f"has an empty value in {rest!r}")
    return key, [parse_value(r) for r in raw]

"""Load and save scenes as TOML files (schema version :data:`~.scene.SCHEMA_VERSION`).

Why TOML: it is meant to be edited by hand (comments, no braces or trailing-comma
traps), Python ≥ 3.11 — and so every Blender from 4.2 — reads it with the
standard library's ``tomllib``, and its tables map one-to-one onto the scene's
dataclasses. (JSON has no comments; YAML needs a third-party parser.)

Layers are written as a flat ``[[layers]]`` array in pre-order with a ``depth``
(0 = base, children one deeper), which reads like an outline. Colours are
``"#rrggbb"`` sRGB strings when they are exact 8-bit values, else [r, g, b]
floats in 0..1.
"""

from __future__ import annotations

import dataclasses
import pathlib
import tomllib
import types
import typing

from . import toml_writer
from .atomic import write_text
from .errors import FieldError, RTCError, SceneFileError, SceneValidationError
from .layers import Layer, flatten, unflatten
from .scene import SCHEMA_VERSION, Scene, validate_scene

_COLOUR_FIELDS = {"colour"}


def parse_colour(value, field: str, source=None) -> tuple:
    """'#rrggbb' or [r, g, b] (floats 0..1) → sRGB float triple."""
    if isinstance(value, str):
        s = value.strip()
        if len(s) == 7 and s[0] == "#":
            try:
                return tuple(int(s[i:i + 2], 16) / 255.0 for i in (1, 3, 5))
            except ValueError:
                pass
        raise SceneValidationError(field, value, "is not a colour: use '#rrggbb' or [r, g, b] in 0..1",
                                   source)
    if isinstance(value, (list, tuple)) and len(value) == 3:
        out = []
        for k, c in enumerate(value):
            if isinstance(c, bool) or not isinstance(c, (int, float)):
                raise SceneValidationError(f"{field}[{k}]", c, "must be a number in 0..1", source)
            out.append(float(c))
        return tuple(out)
    raise SceneValidationError(field, value, "is not a colour: use '#rrggbb' or [r, g, b] in 0..1",
                               source)


def format_colour(c) -> str | list:
    """sRGB triple → '#rrggbb' when exactly 8-bit, else a list of floats."""
    codes = [round(float(v) * 255.0) for v in c]
    if all(0 <= k <= 255 and abs(k / 255.0 - float(v)) < 1e-9 for k, v in zip(codes, c)):
        return "#" + "".join(f"{k:02x}" for k in codes)
    return [float(v) for v in c]


def _dataclass_type(hint):
    """The dataclass in a hint such as ``X``, ``X | None`` or ``Optional[X]``."""
    if dataclasses.is_dataclass(hint):
        return hint
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        for a in args:
            if dataclasses.is_dataclass(a):
                return a
    return None


def _from_dict(cls, data, path: str, source):
    if not isinstance(data, dict):
        raise SceneValidationError(path or "scene", data, "must be a table", source)
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls) if f.name not in ("source_dir", "children")}
    kwargs = {}
    for key, value in data.items():
        fpath = f"{path}.{key}" if path else key
        if key not in known:
            raise SceneValidationError(fpath, value, "is not a known field; known: "
                                       + ", ".join(sorted(known)), source)
        sub = _dataclass_type(hints[key])
        if sub is not None and isinstance(value, dict):
            kwargs[key] = _from_dict(sub, value, fpath, source)
        elif key in _COLOUR_FIELDS:
            kwargs[key] = parse_colour(value, fpath, source)
        elif key == "colours":
            if not isinstance(value, list):
                raise SceneValidationError(fpath, value, "must be a list of four colours", source)
            kwargs[key] = [parse_colour(c, f"{fpath}[{i}]", source) for i, c in enumerate(value)]
        elif isinstance(value, list):
            kwargs[key] = tuple(value)
        else:
            kwargs[key] = value
    return cls(**kwargs)


def _to_dict(obj) -> dict:
    out = {}
    for f in dataclasses.fields(obj):
        if f.name in ("source_dir", "children"):
            continue
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            out[f.name] = _to_dict(v)
        elif f.name in _COLOUR_FIELDS:
            out[f.name] = format_colour(v)
        elif f.name == "colours":
            out[f.name] = [format_colour(c) for c in v]
        elif isinstance(v, tuple):
            out[f.name] = list(v)
        elif isinstance(v, dict):
            out[f.name] = dict(v)
        else:
            out[f.name] = v
    return out


def scene_from_dict(data: dict, source: str | None = None) -> Scene:
    """Build and validate a :class:`Scene` from parsed TOML data."""
    data = dict(data)
    version = data.pop("schema_version", None)
    if version is None:
        raise SceneValidationError("schema_version", None,
                                   f"is missing: add 'schema_version = {SCHEMA_VERSION}'", source)
    if version != SCHEMA_VERSION:
        raise SceneValidationError("schema_version", version,
                                   f"is not supported (this version reads {SCHEMA_VERSION})", source)
    raw_layers = data.pop("layers", None)
    if not isinstance(raw_layers, list) or not raw_layers:
        raise SceneValidationError("layers", raw_layers,
                                   "must be a non-empty [[layers]] array (the first is the base)",
                                   source)
    items = []
    for i, entry in enumerate(raw_layers):
        if not isinstance(entry, dict):
            raise SceneValidationError(f"layers[{i}]", entry, "must be a table", source)
        entry = dict(entry)
        depth = entry.pop("depth", 0 if i == 0 else 1)
        if isinstance(depth, bool) or not isinstance(depth, int):
            raise SceneValidationError(f"layers[{i}].depth", depth, "must be an integer", source)
        entry.setdefault("noise_seed", i)
        items.append((_from_dict(Layer, entry, f"layers[{i}]", source), depth))
    try:
        root = unflatten(items)
    except FieldError as exc:
        raise SceneValidationError(exc.field, "", exc.reason, source) from None
    scene = _from_dict(Scene, data, "", source)
    scene.root = root
    try:
        return validate_scene(scene, source)
    except (TypeError, AttributeError) as exc:  # wrong type deep inside a field
        raise SceneValidationError("scene", "", f"has a field of the wrong type ({exc})", source)


def scene_to_dict(scene: Scene) -> dict:
    data = {"schema_version": SCHEMA_VERSION}
    data.update(_to_dict(scene))
    data.pop("root", None)
    layers = []
    for layer, depth in flatten(scene.root):
        d = {"name": layer.name, "depth": depth}
        d.update({k: v for k, v in _to_dict(layer).items() if k != "name"})
        layers.append(d)
    data["layers"] = layers
    return data


def loads_scene(text: str, source: str | None = None) -> Scene:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneFileError(source or "<text>", f"is not valid TOML: {exc}",
                             "fix the syntax at the line named") from None
    return scene_from_dict(data, source)


def load_scene(path) -> Scene:
    """Read a scene file; relative terrain paths resolve against its folder."""
    path = pathlib.Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SceneFileError(path, f"cannot be read: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SceneFileError(path, f"is not UTF-8 text (byte {exc.start})") from None
    scene = loads_scene(text, str(path))
    scene.source_dir = str(path.resolve().parent)
    return scene


def dumps_scene(scene: Scene) -> str:
    validate_scene(scene)
    header = (f"RTC Terrain scene (schema {SCHEMA_VERSION}). Units: metres, degrees, "
              "sRGB colours.\nLayers are in tree order; depth 0 is the base.")
    return toml_writer.dumps(scene_to_dict(scene), header=header)


def save_scene(scene: Scene, path, overwrite: bool = False) -> pathlib.Path:
    """Write ``scene`` atomically; refuses to replace an existing file unless ``overwrite``."""
    return write_text(path, dumps_scene(scene), overwrite=overwrite, error=SceneFileError)


__all__ = ["load_scene", "save_scene", "loads_scene", "dumps_scene", "scene_from_dict",
           "scene_to_dict", "RTCError"]

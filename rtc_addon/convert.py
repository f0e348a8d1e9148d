"""Blender properties (``properties.py``) ⇄ the model's :class:`Scene`, losslessly.

``scene_to_props(scene, props)`` writes a model scene into ``scene.rtc``;
``props_to_scene(props)`` reads it back. For every valid scene
``props_to_scene(scene_to_props(s))`` equals ``s`` field for field (the tests
check every preset), although Blender keeps floats in single precision:

* each group keeps the doubles it was given in an ID property
  (:data:`~.properties.EXACT_KEY`); a float whose single-precision value
  still matches its stored double reads back as that double;
* a float the user changed reads back as the shortest decimal that rounds to
  the single-precision value (typing 13.38 gives 13.38), a colour component
  as k/255 when it is an 8-bit value (so saved files keep ``"#rrggbb"``).

Optional model fields map to ``use_*`` switches (see ``properties.py``); the
generator's parameters are typed properties per kind, and ``explicit`` records
which of them the scene sets so that a round trip neither adds nor drops keys.

The layer list is the model's ``flatten`` form; :func:`props_to_root` and
:func:`root_to_props` go through ``layers.unflatten``/``flatten`` so the tree
operators act on a real model tree. The UI state of each item (``expanded``)
travels with the layer objects through the model's tree operations as an
attribute ``_rtc_ui`` (not a dataclass field, so it never affects equality).
The functions work on whatever RTC property groups they are handed (any
scene's ``rtc``); they never touch other Blender data.
"""

from __future__ import annotations

import dataclasses
import json
import typing

import numpy as np

from ..terrain_model.erosion import ErosionParams
from ..terrain_model.generators import GENERATOR_PARAMS, KINDS
from ..terrain_model.layers import Layer, flatten, iter_preorder, unflatten
from ..terrain_model.scene import GeneratorSpec, Scene, TerrainSpec
from .properties import COLOUR_PROPS, EXACT_KEY, params_attr, updates_suspended

UI_ATTR = "_rtc_ui"

_TERRAIN_SPECIAL = ("path", "format", "generator", "cell_size_m", "cell_size_y_m",
                    "elevation_range_m", "raw_width", "byte_order", "erosion")

# --------------------------------------------------------------------------
# Floats: single precision in Blender, doubles in the model
# --------------------------------------------------------------------------


def nice_float(value, exact=None, colour: bool = False) -> float:
    """The double a single-precision property ``value`` stands for.

    ``exact`` (the double stored when the model wrote the property) wins when
    it still rounds to ``value``; else an 8-bit colour level k/255 (``colour``),
    else the shortest decimal that rounds to ``value``.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        f = np.float32(value)
        if exact is not None:
            try:
                e = float(exact)
            except (TypeError, ValueError):
                e = None
            if e is not None and np.float32(e) == f:
                return e
    if not np.isfinite(f):
        return float(value)
    if colour:
        k = round(float(f) * 255.0)
        if 0 <= k <= 255 and np.float32(k / 255.0) == f:
            return k / 255.0
    return float(np.format_float_positional(f, unique=True, trim="-"))


def _exact_of(pg) -> dict:
    raw = pg.get(EXACT_KEY)
    if raw is None:
        return {}
    try:
        data = raw.to_dict()
    except AttributeError:
        data = dict(raw)
    return {k: (list(v) if not isinstance(v, (int, float)) else v) for k, v in data.items()}


def _set_exact(pg, exact: dict) -> None:
    pg[EXACT_KEY] = exact


def _rna(pg, name):
    return pg.bl_rna.properties[name]


def _is_colour(prop) -> bool:
    return prop.subtype in ("COLOR", "COLOR_GAMMA")


def _read_float(pg, name, exact: dict):
    prop = _rna(pg, name)
    value = getattr(pg, name)
    ex = exact.get(name)
    if prop.array_length:
        ex = list(ex) if ex is not None and not isinstance(ex, (int, float)) else [None] * len(value)
        if len(ex) != len(value):
            ex = [None] * len(value)
        return tuple(nice_float(v, e, _is_colour(prop)) for v, e in zip(value, ex))
    return nice_float(value, ex, _is_colour(prop))


def _dataclass_type(hint):
    if dataclasses.is_dataclass(hint):
        return hint
    for a in typing.get_args(hint):
        if dataclasses.is_dataclass(a):
            return a
    return None


# --------------------------------------------------------------------------
# Generic dataclass ⇄ property group
# --------------------------------------------------------------------------


def _store(pg, obj, skip=(), exact=None) -> dict:
    """Write the dataclass ``obj``'s fields into the same-named properties of ``pg``."""
    exact = {} if exact is None else exact
    for f in dataclasses.fields(obj):
        if f.name in skip:
            continue
        value = getattr(obj, f.name)
        prop = _rna(pg, f.name)
        if prop.type == "POINTER":
            _store(getattr(pg, f.name), value)
        elif prop.type == "FLOAT":
            if prop.array_length:
                vals = [float(v) for v in value]
                setattr(pg, f.name, vals)
                exact[f.name] = vals
            else:
                setattr(pg, f.name, float(value))
                exact[f.name] = float(value)
        elif prop.type == "INT":
            setattr(pg, f.name, int(value))
        elif prop.type == "BOOLEAN":
            setattr(pg, f.name, bool(value))
        else:
            setattr(pg, f.name, value)
    _set_exact(pg, exact)
    return exact


def _load(pg, cls, skip=()) -> dict:
    """Keyword arguments of ``cls`` read from ``pg`` (fields in ``skip`` left out)."""
    hints = typing.get_type_hints(cls)
    exact = _exact_of(pg)
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        prop = _rna(pg, f.name)
        if prop.type == "POINTER":
            sub = _dataclass_type(hints[f.name])
            kwargs[f.name] = sub(**_load(getattr(pg, f.name), sub))
        elif prop.type == "FLOAT":
            kwargs[f.name] = _read_float(pg, f.name, exact)
        elif prop.type == "INT":
            kwargs[f.name] = int(getattr(pg, f.name))
        elif prop.type == "BOOLEAN":
            kwargs[f.name] = bool(getattr(pg, f.name))
        else:
            kwargs[f.name] = str(getattr(pg, f.name))
    return kwargs


# --------------------------------------------------------------------------
# Layers
# --------------------------------------------------------------------------


def layer_to_item(layer: Layer, item, depth: int) -> None:
    """Write one model layer (its own fields, not its children) into a list item."""
    exact = {"colours": [[float(v) for v in c] for c in layer.colours]}
    for name, colour in zip(COLOUR_PROPS, layer.colours):
        setattr(item, name, [float(v) for v in colour])
    _store(item, layer, skip=("colours", "children"), exact=exact)
    item.depth = int(depth)
    ui = getattr(layer, UI_ATTR, None) or {}
    item.expanded = bool(ui.get("expanded", True))


def item_to_layer(item) -> Layer:
    """The model layer (without children) a list item holds; its UI state in ``_rtc_ui``."""
    kwargs = _load(item, Layer, skip=("colours", "children"))
    exact = _exact_of(item).get("colours")
    colours = []
    for k, name in enumerate(COLOUR_PROPS):
        value = getattr(item, name)
        ex = None
        if exact is not None and k < len(exact):
            ex = list(exact[k])
        ex = ex if ex is not None and len(ex) == 3 else [None] * 3
        colours.append(tuple(nice_float(v, e, True) for v, e in zip(value, ex)))
    layer = Layer(colours=colours, **kwargs)
    setattr(layer, UI_ATTR, {"expanded": bool(item.expanded)})
    return layer


def props_to_root(props) -> Layer:
    """The layer tree of ``props.layers`` (raises ValueError on an inconsistent depth list)."""
    return unflatten([(item_to_layer(item), int(item.depth)) for item in props.layers])


def root_to_props(root: Layer, props) -> None:
    """Replace ``props.layers`` by the tree ``root`` in pre-order."""
    with updates_suspended():
        props.layers.clear()
        for layer, depth in flatten(root):
            layer_to_item(layer, props.layers.add(), depth)
        if props.active_layer_index >= len(props.layers):
            props.active_layer_index = max(0, len(props.layers) - 1)


def index_of_path(root: Layer, path) -> int:
    """Pre-order index of the layer at ``path``."""
    path = tuple(path)
    for entry in iter_preorder(root):
        if entry.path == path:
            return entry.index
    raise IndexError(f"no layer at path {path}")


def path_of(props, index: int) -> tuple:
    """Tree path of the list item at ``index`` computed from the depths alone."""
    path: list[int] = []
    counts: list[int] = []  # children seen so far at each depth below the current one
    for i, item in enumerate(props.layers):
        d = int(item.depth)
        if i == 0:
            path, counts = [], [0]
        else:
            del counts[d:]
            del path[d - 1:]
            path.append(counts[d - 1])
            counts[d - 1] += 1
            counts.append(0)
        if i == index:
            return tuple(path)
    raise IndexError(f"no layer at index {index}")


# --------------------------------------------------------------------------
# Generator parameters
# --------------------------------------------------------------------------


def _reset_params(group, kind):
    for name, spec in GENERATOR_PARAMS[kind].items():
        setattr(group, name, spec[0])
    group.explicit = ""
    group.extra = ""
    _set_exact(group, {})


def _store_params(gen_props, spec: GeneratorSpec) -> None:
    for kind in KINDS:
        _reset_params(getattr(gen_props, params_attr(kind)), kind)
    group = getattr(gen_props, params_attr(spec.kind))
    table = GENERATOR_PARAMS[spec.kind]
    explicit, extra, exact = [], {}, {}
    for key, value in (spec.params or {}).items():
        numeric = not isinstance(value, bool) and isinstance(value, (int, float))
        default = table[key][0] if key in table else None
        if numeric and isinstance(default, int) and float(value).is_integer():
            setattr(group, key, int(value))
            if isinstance(value, float):
                exact[key] = value          # keep a "6.0" a float
        elif numeric and isinstance(default, float):
            setattr(group, key, float(value))
            exact[key] = float(value)
        else:
            extra[key] = value
            continue
        explicit.append(key)
    group.explicit = ",".join(explicit)
    group.extra = json.dumps(extra) if extra else ""
    _set_exact(group, exact)


def _load_params(gen_props, kind: str) -> dict:
    group = getattr(gen_props, params_attr(kind))
    table = GENERATOR_PARAMS[kind]
    exact = _exact_of(group)
    params = {}
    for key in (k for k in group.explicit.split(",") if k):
        if key not in table:
            continue
        if isinstance(table[key][0], int):
            value = int(getattr(group, key))
            ex = exact.get(key)
            params[key] = float(value) if isinstance(ex, float) and ex == value else value
        else:
            params[key] = nice_float(getattr(group, key), exact.get(key))
    if group.extra:
        try:
            params.update(json.loads(group.extra))
        except ValueError:
            pass
    return params


# --------------------------------------------------------------------------
# Terrain
# --------------------------------------------------------------------------


def terrain_to_props(spec: TerrainSpec, tp, keep_generator: bool = False) -> None:
    """Write a terrain section into ``tp`` (an RTC_TerrainSettings).

    Without a generator in ``spec`` the generator settings are reset to the
    defaults, or left as they are with ``keep_generator`` (an import keeps
    what the user set up for generating).
    """
    with updates_suspended():
        _store_terrain(tp, spec, keep_generator)


def _store_terrain(tp, spec: TerrainSpec, keep_generator: bool = False) -> None:
    exact = {}
    tp.path = spec.path or ""
    tp.format = spec.format or "AUTO"
    tp.use_generator = spec.generator is not None
    if spec.generator is not None or not keep_generator:
        gen = spec.generator if spec.generator is not None else GeneratorSpec()
        _store(tp.generator, gen, skip=("params",))
        _store_params(tp.generator, gen)
    tp.use_cell_size = spec.cell_size_m is not None
    tp.cell_size_m = float(spec.cell_size_m) if spec.cell_size_m is not None else 1.0
    exact["cell_size_m"] = float(tp.cell_size_m if spec.cell_size_m is None else spec.cell_size_m)
    tp.use_cell_size_y = spec.cell_size_y_m is not None
    tp.cell_size_y_m = float(spec.cell_size_y_m) if spec.cell_size_y_m is not None else 1.0
    exact["cell_size_y_m"] = float(tp.cell_size_y_m if spec.cell_size_y_m is None
                                   else spec.cell_size_y_m)
    tp.use_elevation_range = spec.elevation_range_m is not None
    rng = [float(v) for v in spec.elevation_range_m] if spec.elevation_range_m is not None else [0.0, 100.0]
    tp.elevation_range_m = rng
    exact["elevation_range_m"] = rng
    tp.raw_width = int(spec.raw_width) if spec.raw_width is not None else 0
    tp.byte_order = spec.byte_order or "AUTO"
    tp.use_erosion = spec.erosion is not None
    _store(tp.erosion, spec.erosion if spec.erosion is not None else ErosionParams())
    _store(tp, spec, skip=_TERRAIN_SPECIAL, exact=exact)


def camera_to_props(camera, cam_props) -> None:
    """Write a model CameraSpec into an RTC_CameraSettings (no update callbacks run)."""
    with updates_suspended():
        _store(cam_props, camera)


def erosion_spec(terrain_props) -> ErosionParams | None:
    """The ErosionParams an RTC_TerrainSettings holds, or None when Erosion is off."""
    if not terrain_props.use_erosion:
        return None
    return ErosionParams(**_load(terrain_props.erosion, ErosionParams))


def generator_spec(gen_props) -> GeneratorSpec:
    """The GeneratorSpec an RTC_GeneratorSettings holds (whether or not it is in use)."""
    g = _load(gen_props, GeneratorSpec, skip=("params",))
    return GeneratorSpec(params=_load_params(gen_props, gen_props.kind), **g)


def reset_generator_params(gen_props, kind: str | None = None) -> None:
    """Put ``kind``'s (default: the active kind's) parameters back to their defaults."""
    kind = kind or gen_props.kind
    with updates_suspended():
        _reset_params(getattr(gen_props, params_attr(kind)), kind)


def _load_terrain(tp) -> TerrainSpec:
    kwargs = _load(tp, TerrainSpec, skip=_TERRAIN_SPECIAL)
    exact = _exact_of(tp)
    gen = generator_spec(tp.generator) if tp.use_generator else None
    return TerrainSpec(
        path=tp.path or None,
        format=None if tp.format == "AUTO" else tp.format,
        generator=gen,
        cell_size_m=_read_float(tp, "cell_size_m", exact) if tp.use_cell_size else None,
        cell_size_y_m=(_read_float(tp, "cell_size_y_m", exact)
                       if tp.use_cell_size and tp.use_cell_size_y else None),
        elevation_range_m=(_read_float(tp, "elevation_range_m", exact)
                           if tp.use_elevation_range else None),
        raw_width=int(tp.raw_width) if tp.raw_width > 0 else None,
        byte_order=None if tp.byte_order == "AUTO" else tp.byte_order,
        erosion=erosion_spec(tp),
        **kwargs)


# --------------------------------------------------------------------------
# The scene
# --------------------------------------------------------------------------

_SCENE_SPECIAL = ("terrain", "root", "source_dir")


def scene_to_props(scene: Scene, props) -> None:
    """Write the model ``scene`` into ``props`` (an RTC_SceneSettings), replacing everything.

    The selection goes to the base layer; the coverage preview, output paths
    and the terrain object pointer (UI state) are left as they are.
    """
    with updates_suspended():
        _store(props, scene, skip=_SCENE_SPECIAL)
        _store_terrain(props.terrain, scene.terrain)
        props.source_dir = scene.source_dir or ""
        props.active_layer_index = 0
        root_to_props(scene.root, props)
        props.active_layer_index = 0
        props.initialised = True


def props_to_scene(props) -> Scene:
    """The model scene ``props`` holds (not validated: see ``scene.validate_scene``)."""
    kwargs = _load(props, Scene, skip=_SCENE_SPECIAL)
    return Scene(terrain=_load_terrain(props.terrain), root=props_to_root(props),
                 source_dir=props.source_dir or None, **kwargs)


def ensure_initialised(props) -> bool:
    """Fill a never-initialised ``scene.rtc`` with the model's default scene; True if it did."""
    if props.initialised and len(props.layers):
        return False
    scene_to_props(Scene(), props)
    return True


def strip_ui(root: Layer) -> Layer:
    """Drop the ``_rtc_ui`` attributes (a tree for comparisons and files)."""
    for entry in iter_preorder(root):
        entry.layer.__dict__.pop(UI_ATTR, None)
    return root

"""Surface layers (subtextures) and their ordered tree (spec §4.1–§4.4).

A :class:`Layer` holds everything one surface needs: four colours with their
colour noise, bump, placement conditions, and Ka/Kd. The root layer is the base
surface; its conditions are ignored (it covers everywhere).

Units: heights in metres above the terrain's lowest point, as a ratio of the
terrain's height range, or in metres above the water level
(``Conditions.height_unit``); slopes in degrees
(0 = horizontal, 90 = vertical); noise frequency in cycles per metre.
Colours are sRGB triples in [0, 1] (the thesis gives 8-bit sRGB).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Iterator

from .errors import FieldError

HEIGHT_UNITS = ("metres", "ratio", "above_water")
#: Terrain-analysis fields a layer can be placed by, and their units (``terrain_fields``).
FIELD_UNITS = {"flow": "log10 of the cells drained (0 on ridges)",
               "curvature": "1/m, convex positive", "exposure": "sky-view factor 0..1",
               "deposition": "metres laid down by erosion"}
FIELD_QUANTITIES = tuple(FIELD_UNITS)
#: Units of the water level (``effects.water.level_unit``): a level cannot be above itself.
LEVEL_UNITS = ("metres", "ratio")


@dataclass
class NoiseParams:
    """Turbulence parameters T(P; f, a, n, p) of spec §3.1.

    frequency : cycles per metre, finite and > 0
    amplitude : ≥ 0 (0 switches the noise off)
    octaves : integer 0..64 (0 switches the noise off)
    persistence : in (0, 1]; each octave multiplies the frequency by 1/p and the
        amplitude by p
    """

    frequency: float = 0.2
    amplitude: float = 0.7
    octaves: int = 4
    persistence: float = 0.5


@dataclass
class BumpParams:
    """Bump mapping of spec §4.2: P' = P + size · T(P; mimic·f, bumpiness·a, n, p) · N."""

    enabled: bool = True
    noise: NoiseParams = field(default_factory=lambda: NoiseParams(0.4, 0.7, 4, 0.5))
    size_m: float = 0.25
    """Scale of the displacement in metres (≥ 0; the Bump node's Distance)."""
    bumpiness: float = 1.0
    """Multiplies the bump amplitude (≥ 0)."""
    mimic: float = 1.0
    """Multiplies the bump frequency (> 0)."""


@dataclass
class Conditions:
    """Where a layer shows (spec §4.3). A switched-off limit is a factor of 1.

    Heights are in ``height_unit``: ``"metres"`` above the terrain's lowest point,
    ``"ratio"`` of its height range (0 = lowest, 1 = highest) or ``"above_water"``:
    metres above the water level (``effects.water``; negative = below it), so a
    beach band follows the water when the level changes. Crossover widths use
    the same unit (height; metres for ``above_water``) or degrees (slope) and
    must be ≥ 0; 0 is a hard step.
    """

    height_unit: str = "metres"
    use_min_height: bool = False
    min_height: float = 0.0
    use_max_height: bool = False
    max_height: float = 0.0
    crossover_height: float = 0.0
    use_min_slope: bool = False
    min_slope: float = 0.0
    use_max_slope: bool = False
    max_slope: float = 90.0
    crossover_slope: float = 0.0
    use_crossover_noise: bool = False
    crossover_noise: NoiseParams = field(default_factory=lambda: NoiseParams(0.8, 0.7, 4, 0.5))
    # Terrain-analysis limits (``terrain_fields``; beyond the thesis): min/max and a crossover
    # width in the field's unit (:data:`FIELD_UNITS`), exactly like height.
    use_min_flow: bool = False
    min_flow: float = 0.0
    use_max_flow: bool = False
    max_flow: float = 0.0
    crossover_flow: float = 0.0
    use_min_curvature: bool = False
    min_curvature: float = 0.0
    use_max_curvature: bool = False
    max_curvature: float = 0.0
    crossover_curvature: float = 0.0
    use_min_exposure: bool = False
    min_exposure: float = 0.0
    use_max_exposure: bool = False
    max_exposure: float = 1.0
    crossover_exposure: float = 0.0
    use_min_deposition: bool = False
    min_deposition: float = 0.0
    use_max_deposition: bool = False
    max_deposition: float = 0.0
    crossover_deposition: float = 0.0
    # Aspect: the compass sector from min_aspect clockwise to max_aspect (degrees, 0 = north,
    # 90 = east; 315..45 faces north), crossover_aspect degrees wide inside its edges.
    use_aspect: bool = False
    min_aspect: float = 0.0
    max_aspect: float = 360.0
    crossover_aspect: float = 0.0

    def any_limit(self) -> bool:
        return (self.use_min_height or self.use_max_height or self.use_min_slope
                or self.use_max_slope or self.use_aspect
                or any(getattr(self, f"use_{b}_{q}") for q in FIELD_QUANTITIES
                       for b in ("min", "max")))


def _grey():
    return [(0.5, 0.5, 0.5)] * 4


@dataclass
class Layer:
    """One surface layer and its children (tree order = list order)."""

    name: str = "Layer"
    enabled: bool = True
    colours: list = field(default_factory=_grey)
    """Four sRGB colours c1..c4, each (r, g, b) in [0, 1]."""
    colour_noise: NoiseParams = field(default_factory=NoiseParams)
    bump: BumpParams = field(default_factory=BumpParams)
    conditions: Conditions = field(default_factory=Conditions)
    ka: float = 1.0
    """Ambient coefficient (≥ 0)."""
    kd: float = 1.0
    """Diffuse coefficient (≥ 0)."""
    noise_seed: int = 0
    """Chooses the layer's fixed noise offsets (see ``plan.layer_noise_offset``)."""
    children: list = field(default_factory=list)

    def copy(self) -> "Layer":
        return copy.deepcopy(self)


# --------------------------------------------------------------------------
# Traversal. A layer is addressed by its *path*: the tuple of child indices
# from the root (the root is ``()``).
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class TreeEntry:
    """One layer in pre-order: the layer, its path, depth and parent's pre-order index."""

    layer: Layer
    path: tuple
    depth: int
    parent: int  # pre-order index of the parent, -1 for the root
    index: int   # pre-order index


def iter_preorder(root: Layer) -> Iterator[TreeEntry]:
    """Walk the tree parent-before-children, siblings top to bottom (spec §4.4)."""
    counter = 0

    def walk(layer, path, depth, parent):
        nonlocal counter
        index = counter
        counter += 1
        yield TreeEntry(layer, path, depth, parent, index)
        for i, child in enumerate(layer.children):
            yield from walk(child, path + (i,), depth + 1, index)

    yield from walk(root, (), 0, -1)


def preorder(root: Layer) -> list[TreeEntry]:
    return list(iter_preorder(root))


def get_layer(root: Layer, path) -> Layer:
    layer = root
    for i in path:
        if not (0 <= i < len(layer.children)):
            raise IndexError(f"no layer at path {tuple(path)}")
        layer = layer.children[i]
    return layer


def path_of_index(root: Layer, index: int) -> tuple:
    """Path of the layer with the given pre-order index."""
    for entry in iter_preorder(root):
        if entry.index == index:
            return entry.path
    raise IndexError(f"no layer with pre-order index {index}")


def flatten(root: Layer) -> list[tuple[Layer, int]]:
    """Pre-order list of (layer without children, depth) — the file/UI form."""
    out = []
    for entry in iter_preorder(root):
        shallow = copy.copy(entry.layer)
        shallow.children = []
        out.append((copy.deepcopy(shallow), entry.depth))
    return out


def unflatten(items) -> Layer:
    """Rebuild a tree from a pre-order list of (layer, depth).

    The first item must have depth 0 and be the only one at depth 0; each depth
    may exceed the previous one by at most 1. Raises ValueError naming the
    offending item otherwise: a :class:`~.errors.FieldError` whose ``field`` is
    ``layers`` or ``layers[i].depth``.
    """
    items = list(items)
    if not items:
        raise FieldError("layers", "the list is empty; a scene needs at least the base layer")
    stack: list[Layer] = []
    root = None
    for i, (layer, depth) in enumerate(items):
        layer = copy.deepcopy(layer)
        layer.children = []
        if i == 0:
            if depth != 0:
                raise FieldError("layers[0].depth", f"{depth!r} must be 0 (the base layer)")
            root = layer
            stack = [layer]
            continue
        if depth < 1:
            raise FieldError(f"layers[{i}].depth",
                             f"{depth!r} must be ≥ 1 (only the base layer has depth 0)")
        if depth > len(stack):
            raise FieldError(
                f"layers[{i}].depth", f"{depth!r} jumps more than one level below layers[{i - 1}] "
                f"(depth {len(stack) - 1})")
        del stack[depth:]
        stack[-1].children.append(layer)
        stack.append(layer)
    return root


# --------------------------------------------------------------------------
# Tree operations: pure, each returns a new tree and the new path of the
# layer it acted on.
# --------------------------------------------------------------------------

def _parent_and_index(root: Layer, path):
    path = tuple(path)
    if not path:
        raise ValueError("the base layer (path ()) cannot be moved, removed or given siblings")
    return get_layer(root, path[:-1]), path[-1]


def add_child(root: Layer, path, layer: Layer) -> tuple[Layer, tuple]:
    """Append ``layer`` as the last child of the layer at ``path``."""
    new = copy.deepcopy(root)
    parent = get_layer(new, path)
    parent.children.append(copy.deepcopy(layer))
    return new, tuple(path) + (len(parent.children) - 1,)


def add_sibling(root: Layer, path, layer: Layer) -> tuple[Layer, tuple]:
    """Insert ``layer`` right below the layer at ``path`` (so it wins over it)."""
    new = copy.deepcopy(root)
    parent, i = _parent_and_index(new, path)
    parent.children.insert(i + 1, copy.deepcopy(layer))
    return new, tuple(path[:-1]) + (i + 1,)


def remove(root: Layer, path, keep_children: bool = False) -> tuple[Layer, tuple]:
    """Remove the layer at ``path``; with ``keep_children`` its children take its place.

    Returns the new tree and the path of the layer that is now selected
    (the previous sibling, or the parent).
    """
    new = copy.deepcopy(root)
    parent, i = _parent_and_index(new, path)
    removed = parent.children.pop(i)
    if keep_children:
        parent.children[i:i] = removed.children
        if removed.children:
            return new, tuple(path)
    if i > 0:
        return new, tuple(path[:-1]) + (i - 1,)
    return new, tuple(path[:-1])


def move_up(root: Layer, path) -> tuple[Layer, tuple]:
    """Swap with the previous sibling (no-op at the top)."""
    new = copy.deepcopy(root)
    parent, i = _parent_and_index(new, path)
    if i == 0:
        return new, tuple(path)
    parent.children[i - 1], parent.children[i] = parent.children[i], parent.children[i - 1]
    return new, tuple(path[:-1]) + (i - 1,)


def move_down(root: Layer, path) -> tuple[Layer, tuple]:
    """Swap with the next sibling (no-op at the bottom)."""
    new = copy.deepcopy(root)
    parent, i = _parent_and_index(new, path)
    if i >= len(parent.children) - 1:
        return new, tuple(path)
    parent.children[i + 1], parent.children[i] = parent.children[i], parent.children[i + 1]
    return new, tuple(path[:-1]) + (i + 1,)


def indent(root: Layer, path) -> tuple[Layer, tuple]:
    """Make the layer the last child of its previous sibling (no-op without one)."""
    new = copy.deepcopy(root)
    parent, i = _parent_and_index(new, path)
    if i == 0:
        return new, tuple(path)
    layer = parent.children.pop(i)
    target = parent.children[i - 1]
    target.children.append(layer)
    return new, tuple(path[:-1]) + (i - 1, len(target.children) - 1)


def outdent(root: Layer, path) -> tuple[Layer, tuple]:
    """Make the layer the sibling right after its parent (no-op under the root)."""
    path = tuple(path)
    if len(path) < 2:
        return copy.deepcopy(root), path
    new = copy.deepcopy(root)
    parent, i = _parent_and_index(new, path)
    grand, pi = _parent_and_index(new, path[:-1])
    layer = parent.children.pop(i)
    grand.children.insert(pi + 1, layer)
    return new, path[:-2] + (pi + 1,)

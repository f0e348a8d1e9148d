"""Operators on the layer tree: add child/sibling, remove, move up/down, indent/outdent.

Each goes props → model tree (``convert.props_to_root``) → the model's pure tree
operation (``terrain_model.layers``) → props, so the semantics are exactly the
model's. ``poll`` refuses what the model would refuse or treat as a no-op, and
says why with ``poll_message_set`` (shown in the button's tooltip).
"""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, StringProperty

from ..terrain_model import layers as tree
from ..terrain_model.layers import Layer
from . import convert
from .convert import UI_ATTR


# --------------------------------------------------------------------------
# Flat-list facts (for poll, which must be cheap)
# --------------------------------------------------------------------------


def _previous_sibling(items, index):
    d = items[index].depth
    for i in range(index - 1, -1, -1):
        if items[i].depth == d:
            return i
        if items[i].depth < d:
            return None
    return None


def _next_sibling(items, index):
    d = items[index].depth
    for i in range(index + 1, len(items)):
        if items[i].depth == d:
            return i
        if items[i].depth < d:
            return None
    return None


def has_children(items, index) -> bool:
    return index + 1 < len(items) and items[index + 1].depth > items[index].depth


def _selection_problem(context):
    """A reason no tree operator can run, or None; also the settings and index."""
    scene = getattr(context, "scene", None)
    props = getattr(scene, "rtc", None) if scene is not None else None
    if props is None:
        return "No scene", None, -1
    if not len(props.layers):
        return "The scene has no layers yet: press New Scene or load a scene file", props, -1
    i = props.active_layer_index
    if not 0 <= i < len(props.layers):
        return "No layer selected", props, i
    return None, props, i


def unique_name(props, base="Layer") -> str:
    names = {item.name for item in props.layers}
    if base not in names:
        return base
    k = 1
    while f"{base} {k}" in names:
        k += 1
    return f"{base} {k}"


def new_layer(props, name="") -> Layer:
    """A fresh layer with a noise seed no other layer uses (so its noise differs)."""
    seed = max((item.noise_seed for item in props.layers), default=-1) + 1
    layer = Layer(name=name.strip() or unique_name(props), noise_seed=min(seed, 2**31 - 1))
    setattr(layer, UI_ATTR, {"expanded": True})
    return layer


def _expand_along(root, path):
    """Expand the root and every layer on ``path`` (so the layer below is visible)."""
    layer = root
    chain = [root]
    for i in path:
        layer = layer.children[i]
        chain.append(layer)
    for layer in chain:
        ui = getattr(layer, UI_ATTR, None)
        if ui is None:
            ui = {}
            setattr(layer, UI_ATTR, ui)
        ui["expanded"] = True


class _TreeOperator:
    """Shared execute: run ``self.apply(root, path, props)`` on the model tree."""

    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def why_not(cls, props, index):  # pragma: no cover - overridden
        return None

    @classmethod
    def poll(cls, context):
        problem, props, index = _selection_problem(context)
        if problem is None:
            problem = cls.why_not(props, index)
        if problem:
            cls.poll_message_set(problem)
            return False
        return True

    def execute(self, context):
        props = context.scene.rtc
        try:
            root = convert.props_to_root(props)
            path = convert.path_of(props, props.active_layer_index)
            new_root, new_path = self.apply(root, path, props)
        except (ValueError, IndexError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        if new_path:
            _expand_along(new_root, new_path[:-1])
        convert.root_to_props(new_root, props)
        props.active_layer_index = convert.index_of_path(new_root, new_path)
        from . import preview_overlay

        preview_overlay.on_settings_changed(context)
        return {"FINISHED"}


class RTC_OT_add_child_layer(_TreeOperator, bpy.types.Operator):
    """Add a layer as the last child of the selected layer (it shows only where its parent does, and wins over it)"""

    bl_idname = "rtc.add_child_layer"
    bl_label = "Add Child Layer"

    name: StringProperty(name="Name", description="Name of the new layer (empty: automatic)",
                         default="", options={"SKIP_SAVE"})

    def apply(self, root, path, props):
        return tree.add_child(root, path, new_layer(props, self.name))


class RTC_OT_add_sibling_layer(_TreeOperator, bpy.types.Operator):
    """Add a layer right below the selected one (it wins over it)"""

    bl_idname = "rtc.add_sibling_layer"
    bl_label = "Add Sibling Layer"

    name: StringProperty(name="Name", description="Name of the new layer (empty: automatic)",
                         default="", options={"SKIP_SAVE"})

    @classmethod
    def why_not(cls, props, index):
        if index == 0:
            return "The base layer cannot have siblings: add a child instead"
        return None

    def apply(self, root, path, props):
        return tree.add_sibling(root, path, new_layer(props, self.name))


class RTC_OT_remove_layer(_TreeOperator, bpy.types.Operator):
    """Remove the selected layer (and its children, unless they are kept)"""

    bl_idname = "rtc.remove_layer"
    bl_label = "Remove Layer"

    keep_children: BoolProperty(name="Keep Children",
                                description="Put the layer's children in its place",
                                default=False)

    @classmethod
    def why_not(cls, props, index):
        if index == 0:
            return "The base layer cannot be removed"
        return None

    def apply(self, root, path, props):
        return tree.remove(root, path, keep_children=self.keep_children)


class RTC_OT_move_layer_up(_TreeOperator, bpy.types.Operator):
    """Move the selected layer above its previous sibling (it then loses to it)"""

    bl_idname = "rtc.move_layer_up"
    bl_label = "Move Layer Up"

    @classmethod
    def why_not(cls, props, index):
        if index == 0:
            return "The base layer cannot be moved"
        if _previous_sibling(props.layers, index) is None:
            return "The layer is already the first of its siblings"
        return None

    def apply(self, root, path, props):
        return tree.move_up(root, path)


class RTC_OT_move_layer_down(_TreeOperator, bpy.types.Operator):
    """Move the selected layer below its next sibling (it then wins over it)"""

    bl_idname = "rtc.move_layer_down"
    bl_label = "Move Layer Down"

    @classmethod
    def why_not(cls, props, index):
        if index == 0:
            return "The base layer cannot be moved"
        if _next_sibling(props.layers, index) is None:
            return "The layer is already the last of its siblings"
        return None

    def apply(self, root, path, props):
        return tree.move_down(root, path)


class RTC_OT_indent_layer(_TreeOperator, bpy.types.Operator):
    """Make the selected layer the last child of the sibling above it"""

    bl_idname = "rtc.indent_layer"
    bl_label = "Indent Layer"

    @classmethod
    def why_not(cls, props, index):
        if index == 0:
            return "The base layer cannot be indented"
        if _previous_sibling(props.layers, index) is None:
            return "Indenting needs a sibling above the layer to become its parent"
        return None

    def apply(self, root, path, props):
        return tree.indent(root, path)


class RTC_OT_outdent_layer(_TreeOperator, bpy.types.Operator):
    """Make the selected layer the sibling right after its parent"""

    bl_idname = "rtc.outdent_layer"
    bl_label = "Outdent Layer"

    @classmethod
    def why_not(cls, props, index):
        if index == 0:
            return "The base layer cannot be outdented"
        if props.layers[index].depth <= 1:
            return "The layer is already a child of the base layer (only the base is at the top)"
        return None

    def apply(self, root, path, props):
        return tree.outdent(root, path)


classes = (
    RTC_OT_add_child_layer,
    RTC_OT_add_sibling_layer,
    RTC_OT_remove_layer,
    RTC_OT_move_layer_up,
    RTC_OT_move_layer_down,
    RTC_OT_indent_layer,
    RTC_OT_outdent_layer,
)

__all__ = ["classes", "has_children", "new_layer", "unique_name"]

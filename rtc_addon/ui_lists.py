"""The layer tree as a UIList (after Blender's collection manager).

``scene.rtc.layers`` is a flat pre-order list with a ``depth`` per item;
:class:`RTC_UL_layers` indents each row by its depth, draws a disclosure
triangle on layers that have children (``expanded``) and hides, in
``filter_items``, every descendant of a collapsed layer. Names are renamed
inline (double-click), the checkbox enables/disables a layer. A name filter,
when typed, shows every matching layer regardless of collapse.
"""

from __future__ import annotations

import bpy


def has_children(items, index: int) -> bool:
    return index + 1 < len(items) and items[index + 1].depth > items[index].depth


def visible_flags(items, flag: int) -> list[int]:
    """``flag`` for each item not inside a collapsed layer's subtree, else 0."""
    out = [flag] * len(items)
    hide_below = None          # depth of the collapsed ancestor we are inside of
    for i, item in enumerate(items):
        d = item.depth
        if hide_below is not None:
            if d > hide_below:
                out[i] = 0
                continue
            hide_below = None
        if not item.expanded and has_children(items, i):
            hide_below = d
    return out


def enabled_in_tree(items, index: int) -> bool:
    """The item and all its ancestors are enabled (a disabled layer hides its subtree)."""
    d = items[index].depth
    if not items[index].enabled:
        return False
    for i in range(index - 1, -1, -1):
        if items[i].depth < d:
            if not items[i].enabled:
                return False
            d = items[i].depth
    return True


class RTC_UL_layers(bpy.types.UIList):
    """The RTC layer tree: indented by depth, collapsible, renamable, switchable"""

    bl_idname = "RTC_UL_layers"

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname,
                  index=0, flt_flag=0):
        items = data.layers
        if self.layout_type in {"DEFAULT", "COMPACT"}:
            row = layout.row(align=True)
            row.active = enabled_in_tree(items, index)
            for _ in range(item.depth):
                row.label(text="", icon="BLANK1")
            if has_children(items, index):
                row.prop(item, "expanded", text="", emboss=False,
                         icon="DISCLOSURE_TRI_DOWN" if item.expanded else "DISCLOSURE_TRI_RIGHT")
            else:
                row.label(text="", icon="BLANK1")
            row.prop(item, "name", text="", emboss=False,
                     icon="WORLD" if index == 0 else "TEXTURE")
            row.prop(item, "enabled", text="")
        else:  # GRID
            layout.alignment = "CENTER"
            layout.label(text="", icon="TEXTURE")

    def filter_items(self, context, data, propname):
        items = getattr(data, propname)
        flag = self.bitflag_filter_item
        if self.filter_name:
            flags = bpy.types.UI_UL_list.filter_items_by_name(
                self.filter_name, flag, items, "name", reverse=False)
        else:
            flags = visible_flags(items, flag)
        return flags, []


classes = (RTC_UL_layers,)

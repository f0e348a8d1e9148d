"""The ordered layer tree: traversal, flattening and the tree operations."""

import pytest

from rtc_terrain.terrain_model import layers as L
from rtc_terrain.terrain_model.errors import FieldError


def tree():
    root = L.Layer(name="Base")
    a = L.Layer(name="A")
    b = L.Layer(name="B")
    a.children = [L.Layer(name="A1"), L.Layer(name="A2")]
    root.children = [a, b]
    return root


def names(root):
    return [(e.layer.name, e.depth) for e in L.iter_preorder(root)]


def test_preorder_parent_before_children_siblings_top_to_bottom():
    entries = L.preorder(tree())
    assert [e.layer.name for e in entries] == ["Base", "A", "A1", "A2", "B"]
    assert [e.parent for e in entries] == [-1, 0, 1, 1, 0]
    assert entries[3].path == (0, 1)


def test_flatten_unflatten_round_trip():
    root = tree()
    assert L.unflatten(L.flatten(root)) == root


@pytest.mark.parametrize("items,needle", [
    ([], "empty"),
    ([(L.Layer(), 1)], "layers[0].depth"),
    ([(L.Layer(), 0), (L.Layer(), 0)], "layers[1].depth"),
    ([(L.Layer(), 0), (L.Layer(), 2)], "jumps more than one level"),
])
def test_unflatten_rejects_bad_outlines(items, needle):
    with pytest.raises(ValueError, match=None) as err:
        L.unflatten(items)
    assert needle in str(err.value)


@pytest.mark.parametrize("items,field,reason", [
    ([], "layers", "the list is empty; a scene needs at least the base layer"),
    ([(L.Layer(), 1)], "layers[0].depth", "1 must be 0 (the base layer)"),
    ([(L.Layer(), 0), (L.Layer(), 0)], "layers[1].depth",
     "0 must be ≥ 1 (only the base layer has depth 0)"),
    ([(L.Layer(), 0), (L.Layer(), 1), (L.Layer(), 3)], "layers[2].depth",
     "3 jumps more than one level below layers[1] (depth 1)"),
])
def test_unflatten_errors_carry_field_and_reason(items, field, reason):
    with pytest.raises(FieldError) as err:
        L.unflatten(items)
    assert (err.value.field, err.value.reason) == (field, reason)
    assert str(err.value) == f"{field}: {reason}"


def test_add_child_and_sibling():
    root, path = L.add_child(tree(), (1,), L.Layer(name="B1"))
    assert path == (1, 0) and L.get_layer(root, path).name == "B1"
    root, path = L.add_sibling(root, (0, 0), L.Layer(name="A1b"))
    assert path == (0, 1)
    assert [n for n, _ in names(root)] == ["Base", "A", "A1", "A1b", "A2", "B", "B1"]


def test_operations_are_pure():
    original = tree()
    before = names(original)
    L.remove(original, (0,))
    L.move_down(original, (0,))
    L.indent(original, (1,))
    assert names(original) == before


def test_remove_with_and_without_children():
    root, sel = L.remove(tree(), (0,))
    assert [n for n, _ in names(root)] == ["Base", "B"] and sel == ()
    root, sel = L.remove(tree(), (0,), keep_children=True)
    assert names(root) == [("Base", 0), ("A1", 1), ("A2", 1), ("B", 1)] and sel == (0,)


def test_move_up_down_and_bounds():
    root, path = L.move_down(tree(), (0,))
    assert [n for n, _ in names(root)] == ["Base", "B", "A", "A1", "A2"] and path == (1,)
    root2, path2 = L.move_down(root, (1,))
    assert names(root2) == names(root) and path2 == (1,)
    root3, path3 = L.move_up(root, (1,))
    assert names(root3) == names(tree()) and path3 == (0,)


def test_indent_outdent():
    root, path = L.indent(tree(), (1,))      # B becomes last child of A
    assert path == (0, 2) and names(root)[-1] == ("B", 2)
    root, path = L.outdent(root, path)       # back to a sibling after A
    assert path == (1,) and names(root) == names(tree())
    same, p = L.indent(tree(), (0,))         # no previous sibling: no-op
    assert names(same) == names(tree()) and p == (0,)
    with pytest.raises(ValueError):
        L.remove(tree(), ())

"""Load the repository root as the package ``rtc_terrain`` so that relative
imports resolve exactly as they do when Blender installs the extension."""

from __future__ import annotations

import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
PACKAGE = "rtc_terrain"


def _load_root_package():
    """``rtc.load_package()``: the one loader of the repository root as ``rtc_terrain``."""
    sys.path.insert(0, str(ROOT))
    try:
        import rtc
    finally:
        sys.path.remove(str(ROOT))
    assert rtc.load_package() == PACKAGE
    return sys.modules[PACKAGE]


_load_root_package()

# test helpers (hard_cases.py, cycles_probe.py, rsl_parser.py) import by plain name
if str(ROOT / "tests") not in sys.path:
    sys.path.insert(0, str(ROOT / "tests"))


# ---------------------------------------------------------------------------
# fixtures shared by the package folders
# ---------------------------------------------------------------------------

import pytest  # noqa: E402


@pytest.fixture
def empty_blend():
    """Blender's factory settings with empty data (no cube, camera, light) for one test."""
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield


@pytest.fixture
def stray_temp_files():
    """``stray_temp_files(folder)``: temporary files or folders (``terrain_model.atomic``'s
    mark) left anywhere under ``folder``, as paths relative to it — [] after a clean write."""
    from rtc_terrain.terrain_model.atomic import TEMP_MARK

    def find(folder):
        folder = pathlib.Path(folder)
        return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if TEMP_MARK in p.name)
    return find

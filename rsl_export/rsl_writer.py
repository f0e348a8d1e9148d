"""Write the RSL shader modules of a scene (spec §4) into a folder.

The texts come from :mod:`.modules`; this module adds the RTC version for
the comment headers, the export's error type and the file writing.
"""

from __future__ import annotations

import os
import pathlib
import tomllib

from ..terrain_model.errors import PathError
from ..terrain_model.plan import ScenePlan
from .modules import MODULE_FILES, SHADER_NAME, layer_symbols, render_modules, shader_parameters

__all__ = ["ExportError", "rtc_version", "write_shader_modules", "MODULE_FILES", "SHADER_NAME",
           "render_modules", "shader_parameters", "layer_symbols"]

#: The extension root (holds ``blender_manifest.toml`` once the add-on is packaged).
PACKAGE_ROOT = pathlib.Path(__file__).resolve().parents[1]


class ExportError(PathError):
    """The RSL/RIB export cannot be written: ``path``, ``reason``, ``fix`` (in the words of
    the command line / Python API) and ``panel_fix`` (the same in the sidebar's words, where
    they differ: :meth:`panel_message`)."""

    def __init__(self, path, reason: str, fix: str | None = None, panel_fix: str | None = None):
        self.panel_fix = panel_fix
        super().__init__(path, reason, fix)

    def panel_message(self) -> str:
        """The message with the sidebar's fix (a checkbox, not a flag) where there is one."""
        return self._message(self.panel_fix or self.fix)


def rtc_version(root=None) -> str:
    """The add-on version from ``blender_manifest.toml`` at the extension root, else ``"dev"``."""
    manifest = pathlib.Path(root or PACKAGE_ROOT) / "blender_manifest.toml"
    try:
        with open(manifest, "rb") as fh:
            data = tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError):
        return "dev"
    version = data.get("version")
    return str(version) if isinstance(version, str) and version.strip() else "dev"


def write_shader_modules(folder, plan: ScenePlan, *, scene_name: str, version: str | None = None,
                         bake=None):
    """Write the six module files into ``folder`` (which must exist); return their paths.

    Files are written with ``\\n`` line ends, ASCII only. Existing files of the
    same names are replaced; atomicity is :func:`.export.export_scene`'s job.
    """
    folder = pathlib.Path(os.fspath(folder))
    texts = render_modules(plan, scene_name=scene_name,
                           version=rtc_version() if version is None else version, bake=bake)
    paths = []
    for name, text in texts.items():
        path = folder / name
        with open(path, "w", encoding="ascii", newline="\n") as fh:
            fh.write(text)
        paths.append(path)
    return paths

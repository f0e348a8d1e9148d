"""RTC Terrain on the command line.

    python rtc.py render SCENE.toml --out OUT.png [--samples N] [--res WxH]
                  [--save-blend FILE] [--overwrite]
    blender --background --python rtc.py -- render SCENE.toml --out OUT.png ...

(``python`` = an interpreter with the ``bpy`` module, e.g. /opt/rtc-venv/bin/python.)
See ``rtc_addon/batch.py`` for the commands and their guarantees.

The repository root is the extension's package. Unless Blender has already
loaded it as an installed extension (then that package is used), this script
loads the root as the package ``rtc_terrain`` exactly as ``tests/conftest.py``
does, so the relative imports inside resolve as they do in Blender.
"""

from __future__ import annotations

import importlib
import importlib.util
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent
PACKAGE = "rtc_terrain"


def _package_name() -> str:
    init = ROOT / "__init__.py"
    for name, mod in list(sys.modules.items()):      # e.g. bl_ext.user_default.rtc_terrain
        f = getattr(mod, "__file__", None)
        if f and getattr(mod, "__path__", None) is not None:
            try:
                if pathlib.Path(f).resolve() == init:
                    return name
            except OSError:
                continue
    spec = importlib.util.spec_from_file_location(PACKAGE, init,
                                                  submodule_search_locations=[str(ROOT)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[PACKAGE] = module
    spec.loader.exec_module(module)
    return PACKAGE


def _argv() -> list:
    """The command's own arguments.

    Inside Blender ``sys.argv`` is Blender's whole command line
    (``blender --background --python rtc.py -- render ...``): the arguments
    after ``--``. With the bpy module (``python rtc.py render ...``): those
    after the script.
    """
    argv = list(sys.argv)
    if "--" in argv:
        head = argv[:argv.index("--")]
        if any(a in ("--python", "-P") or a.startswith("--python=") for a in head):
            return argv[argv.index("--") + 1:]
    return argv[1:]


def run() -> int:
    batch = importlib.import_module(f"{_package_name()}.rtc_addon.batch")
    return batch.main(_argv())


if __name__ == "__main__":
    sys.exit(run())

"""RTC Terrain on the command line.

    python rtc.py render SCENE.toml --out OUT.png [--samples N] [--res WxH]
                  [--save-blend FILE] [--overwrite]
    python rtc.py export-rsl SCENE.toml --out DIR [--render] [--noise baked|procedural]
    python rtc.py preview SCENE.toml --out DIR
    python rtc.py export-maps SCENE.toml --out DIR [--overwrite]   (height, fields, weights)
    python rtc.py farm SCENE.toml ...        (with dask.distributed and the farm/ folder)
    blender --background --python rtc.py -- render SCENE.toml --out OUT.png ...

(``python`` = an interpreter with the ``bpy`` module, e.g. .venv/bin/python.)
The commands and their guarantees: ``cli/`` (``cli/main.py``).

The repository root is the extension's package. :func:`load_package` is the one
way to import it from outside (this script, the tests, the benchmarks, the
tools): unless Blender has already loaded it as an installed extension (then
that package is used), the root is loaded as the package ``rtc_terrain`` so
the relative imports inside resolve exactly as they do in Blender.
"""

from __future__ import annotations

import importlib
import importlib.util
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent
PACKAGE = "rtc_terrain"


def load_package() -> str:
    """Import the repository root as a package (once); returns the package's name."""
    init = ROOT / "__init__.py"
    if PACKAGE in sys.modules:
        return PACKAGE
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
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[PACKAGE]
        raise
    return PACKAGE


def commands(package: str) -> tuple:
    """The subcommands: the extension's (``cli.commands.COMMANDS``), then the farm's when the
    ``farm`` folder is present (it is not in the extension zip) and dask.distributed is
    installed."""
    listed = tuple(importlib.import_module(f"{package}.cli.commands").COMMANDS)
    if (ROOT / "farm" / "cli.py").is_file() and importlib.util.find_spec("distributed"):
        listed += tuple(importlib.import_module(f"{package}.farm.cli").FARM_COMMANDS)
    return listed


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


def run(argv=None) -> int:
    package = load_package()
    main = importlib.import_module(f"{package}.cli.main").main
    return main(_argv() if argv is None else argv, commands(package))


if __name__ == "__main__":
    sys.exit(run())

"""The shape of the code as contracts: import-linter's layers (.importlinter), and no private
name imported across packages. Each contract is also shown to break on a planted violation."""

from __future__ import annotations

import ast
import pathlib
import shutil
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
LINT = pathlib.Path(sys.executable).with_name("lint-imports")
PACKAGES = ("terrain_model", "node_groups", "rsl_export", "rtc_addon", "cli", "farm")


def lint(root: pathlib.Path) -> subprocess.CompletedProcess:
    if not LINT.exists():
        pytest.fail(f"{LINT} is missing: import-linter is in requirements.txt "
                    "(bash tools/setup.sh installs it)")
    return subprocess.run(["bash", str(ROOT / "tools" / "lint_imports.sh"), str(root)],
                          capture_output=True, text=True, timeout=300,
                          env={"LINT_IMPORTS": str(LINT), "PATH": "/usr/bin:/bin",
                               "COLUMNS": "250"})


def verdicts(stdout: str) -> dict:
    """{contract name: "KEPT" | "BROKEN"} from lint-imports' summary."""
    out = {}
    for ln in stdout.splitlines():
        ln = ln.strip()
        for word in ("KEPT", "BROKEN"):
            if ln.endswith(" " + word):
                out[ln[:-len(word)].strip()] = word
    return out


def test_the_layering_contract_is_kept():
    proc = lint(ROOT)
    assert proc.returncode == 0 and "0 broken" in proc.stdout, proc.stdout + proc.stderr
    got = verdicts(proc.stdout)
    assert len(got) == 4 and set(got.values()) == {"KEPT"}, proc.stdout


def _copy_sources(dst: pathlib.Path) -> pathlib.Path:
    for name in PACKAGES:
        shutil.copytree(ROOT / name, dst / name, ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("__init__.py", "rtc.py", ".importlinter"):
        shutil.copy(ROOT / name, dst / name)
    return dst


@pytest.mark.parametrize("module, line, broken", [
    ("terrain_model/colour.py", "def _bad():\n    from ..node_groups import material\n",
     "model <- compilers"),
    ("rsl_export/numbers.py", "def _bad():\n    from ..node_groups import material\n",
     "model <- compilers"),
    ("rsl_export/numbers.py", "def _bad():\n    import bpy\n", "never import Blender"),
    ("rtc_addon/ui_lists.py", "def _bad():\n    from ..cli import main\n",
     "does not depend on the command line"),
    ("terrain_model/heightmap.py", "def _bad():\n    from .terrain import plan_for\n",
     "no import circles"),
])
def test_a_planted_violation_breaks_its_contract(tmp_path, module, line, broken):
    root = _copy_sources(tmp_path / "repo")
    with open(root / module, "a", encoding="utf-8") as fh:
        fh.write("\n\n" + line)
    proc = lint(root)
    assert proc.returncode != 0, proc.stdout
    named = [v for name, v in verdicts(proc.stdout).items() if broken in name]
    assert named == ["BROKEN"], proc.stdout


def private_imports_across_packages(root: pathlib.Path) -> list:
    """``from ..pkg.mod import _name`` where pkg is another top-level package (AST, every
    import including those inside functions)."""
    found = []
    for pkg in PACKAGES:
        for f in sorted((root / pkg).rglob("*.py")):
            parts = f.relative_to(root).with_suffix("").parts
            base = parts[:-1] if f.name != "__init__.py" else parts[:-1]
            for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
                if not (isinstance(node, ast.ImportFrom) and node.level):
                    continue
                target = list(base[:len(base) - (node.level - 1)])
                if node.module:
                    target += node.module.split(".")
                if not target or target[0] == pkg:
                    continue
                found += [f"{'/'.join(parts)}.py: {'.'.join(target)}.{a.name}"
                          for a in node.names if a.name.startswith("_")]
    return found


def test_no_private_name_is_imported_across_packages(tmp_path):
    assert private_imports_across_packages(ROOT) == []
    root = _copy_sources(tmp_path / "repo")
    with open(root / "farm" / "runner.py", "a", encoding="utf-8") as fh:
        fh.write("\n\ndef _bad():\n    from ..cli.progress import _SAMPLE_RE\n")
    assert private_imports_across_packages(root) == ["farm/runner.py: cli.progress._SAMPLE_RE"]

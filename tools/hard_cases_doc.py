"""Write docs/hard-cases.md, the table of the hard-case matrix, from tests/hard_cases.py.

    .venv/bin/python tools/hard_cases_doc.py          # rewrite the file
    .venv/bin/python tools/hard_cases_doc.py --check  # exit 1 if it is out of date

Each row is a ``Case``: its name, its right answer (``Case.notes``) and which back
ends check it (tests/terrain_model/test_hard_cases_reference.py, _cycles.py, _rsl.py).
tests/terrain_model/test_hard_cases_reference.py fails when the file is out of date.
"""

from __future__ import annotations

import importlib.util
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "hard-cases.md"

HEADER = """\
# Hard cases

Numerically nasty inputs and the right answer each one checks, in all three back
ends: the numpy reference (`tests/terrain_model/test_hard_cases_reference.py`), Cycles
(`tests/node_groups/test_hard_cases_cycles.py`: a 16×12 px, 1-sample render through
`build_scene`, on the full mesh and on the adaptive one (coarse mesh + height-texture
displacement, docs/big-dems.md), every pass finite and in [0, 1e4); where the answer is crisp at the
map's centre, the unlit centre pixel equals the reference) and the RSL/RIB export
(`tests/rsl_export/test_hard_cases_rsl.py`: parses and checks, no `nan`/`inf`, float32-finite
constants, the patch mesh's size; the shader, evaluated on the grid, finite and
its masks equal to the reference's) — and the real renderer: Aqsis 1.8.4
(`tests/rsl_export/test_aqsis_render.py`: every shader compiled by `aqsl`, the scene rendered
at 32×20 by `aqsis` with no ERROR or WARNING line, the linear colour and every
layer's mask AOV finite; skipped, saying how to get Aqsis, when it is absent).
Rejected inputs must fail with the named error (checked through the reference
path: loading, validation, planning).

Generated from `tests/hard_cases.py` by `tools/hard_cases_doc.py`; do not edit by hand.

| case | right answer | checked by |
|---|---|---|
"""


def _hard_cases_module():
    try:
        import hard_cases
    except ImportError:
        spec = importlib.util.spec_from_file_location("_rtc_conftest",
                                                      ROOT / "tests" / "conftest.py")
        conftest = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(conftest)        # loads the package, puts tests/ on sys.path
        import hard_cases
    return hard_cases


def _load_cases():
    return _hard_cases_module().CASES


#: The clouds' section (tests/hard_cases.py ``CLOUD_CASES``, issue 18).
CLOUD_HEADER = """
## Clouds

The cloud layer's cases (`[effects.clouds]`, docs/effects.md "Clouds"), each in every back
end: the reference's coverage, opacity and transmittance finite, in [0, 1] and the answer
below (`tests/terrain_model/test_clouds.py`); Cycles: a 16×12 px, 1-sample render through
`build_scene` with the plane, every pass finite and the picture not black
(`tests/node_groups/test_clouds_cycles.py`); RSL/Aqsis: the export (with `rtc_sun.sl` and the
baked cloud textures) compiled by `aqsl` and rendered at 32×20 by `aqsis` with no ERROR or
WARNING line, the linear colour finite and not black (`tests/rsl_export/test_clouds_aqsis.py`).

| case | right answer | checked by |
|---|---|---|
"""


def _backends(case) -> str:
    if case.error is not None:
        msg = f" (“{case.message}”)" if case.message else ""
        return f"rejected: `{case.error.__name__}`{msg}"
    out = ["reference"]
    if case.cycles:
        extra = []
        if case.centre is not None:
            extra.append("centre colour")
        if case.lit_black:
            extra.append("all black")
        out.append("Cycles" + (f" ({', '.join(extra)})" if extra else ""))
    out.append("RSL")
    out.append("Aqsis")
    return ", ".join(out)


def _rows(cases) -> list:
    rows = []
    for c in cases:
        notes = " ".join(c.notes.split()).replace("|", "\\|") or "—"
        rows.append(f"| {c.name} | {notes} | {_backends(c)} |")
    return rows


def render(cases=None, cloud_cases=None) -> str:
    cases = _load_cases() if cases is None else cases
    cloud_cases = _hard_cases_module().CLOUD_CASES if cloud_cases is None else cloud_cases
    text = HEADER + "\n".join(_rows(cases)) + "\n"
    if cloud_cases:
        text += CLOUD_HEADER + "\n".join(_rows(cloud_cases)) + "\n"
    return text


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = render()
    if "--check" in argv:
        current = DOC.read_text(encoding="utf-8") if DOC.exists() else ""
        if current != text:
            print(f"{DOC} is out of date: run tools/hard_cases_doc.py", file=sys.stderr)
            return 1
        return 0
    DOC.parent.mkdir(exist_ok=True)
    DOC.write_text(text, encoding="utf-8")
    print(DOC)
    return 0


if __name__ == "__main__":
    sys.exit(main())

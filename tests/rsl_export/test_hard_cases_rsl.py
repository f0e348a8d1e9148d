"""The hard-case matrix (tests/hard_cases.py) through the RSL/RIB export.

For every case that the model accepts, ``export_scene(scene, tmp, heightmap=…, noise="procedural")``
must write modules and a RIB that

* parse and check (``rsl_parser``: aqsl's grammar and rules; the RIB's
  requests, blocks and argument counts);
* hold no ``nan``/``inf`` (any spelling) anywhere in ``.h``/``.sl``/``.rib``,
  and only numbers that are finite in float32 — in ``setting.h`` (every
  constant the shader uses) and in the RIB;
* give the ``PatchMesh`` one control point per heightmap sample plus the
  phantom ring: (cols + 2) × (rows + 2) points, 3 floats each, all finite;

and the checked shader, run by ``rsl_parser.Evaluator`` on the heightmap's
grid (the reference's noise in place of RSL ``noise()``), must give finite,
non-negative colours, and each layer's mask function the reference's masks.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import rsl_parser as rp
from hard_cases import CASES, point_fields

from rtc_terrain.rsl_export import EXPORT_FILES, export_scene
from rtc_terrain.rsl_export.modules import (AOV_LINEAR, AOV_MASK_PREFIX, CONSTANT_SHADING,
                                            field_texture_files, layer_symbols)
from rtc_terrain.terrain_model.layers import FIELD_QUANTITIES
from rtc_terrain.terrain_model import reference
from rtc_terrain.terrain_model.noise import noise3
from rtc_terrain.terrain_model.terrain import fields_for, plan_for

F32 = np.float32
ACCEPTED = [c for c in CASES if c.error is None]
#: Any spelling of a non-finite literal a writer might leak (Python's repr, C's printf, numpy).
NON_FINITE = re.compile(r"(?<![A-Za-z0-9_])[-+]?(nan|inf|infinity)(?![A-Za-z0-9_])", re.IGNORECASE)
#: Mask functions vs the reference (both float32, same operations).
MASK_TOL = 1e-6
#: The shader's output parameters (AOVs), which the RIB does not pass.
AOV_PREFIXES = (AOV_MASK_PREFIX, AOV_LINEAR)


def _numbers(text: str) -> list[str]:
    """Every numeric literal of an RSL/header text (comments stripped)."""
    out = []
    for ln, line in enumerate(rp.strip_comments(text, "<text>").split("\n"), 1):
        stripped = line.strip()
        if stripped.startswith("#"):
            if not stripped.startswith("#define"):
                continue
            line = stripped[len("#define"):]
        out += [t.text for t in rp.lex_line(line, "<text>", ln) if t.kind == "number"]
    return out


def _assert_float32_finite(literals, where):
    values = np.array([float(v) for v in literals], dtype=np.float64)
    assert np.all(np.isfinite(values)), where
    with np.errstate(over="ignore"):
        assert np.all(np.isfinite(values.astype(F32))), f"{where}: a literal overflows float32"


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    root = tmp_path_factory.mktemp("hard_rsl")
    cache = {}

    def get(case):
        if case.name not in cache:
            scene, heightmap, _, _ = case.make()
            out = root / re.sub(r"[^A-Za-z0-9]+", "_", case.name)
            files = export_scene(scene, out, heightmap=heightmap, noise="procedural")
            cache[case.name] = (scene, heightmap, out, files)
        return cache[case.name]
    return get


@pytest.mark.parametrize("case", ACCEPTED, ids=lambda c: c.name)
def test_hard_case_exports_clean_rsl_and_rib(case, exports):
    scene, hm, out, files = exports(case)
    fields = [field_texture_files(q)[0] for q in plan_for(scene, hm).fields]
    assert [f.name for f in files] == list(EXPORT_FILES[:-1]) + fields + [EXPORT_FILES[-1]]
    for name in fields:      # the analysis fields: float32 TIFFs of finite samples
        import tifffile
        assert np.all(np.isfinite(tifffile.imread(out / name)))
    files = [f for f in files if f.suffix != ".tif"]
    for f in files:
        text = f.read_text(encoding="ascii")
        m = NON_FINITE.search(text)
        assert m is None, f"{f.name}: non-finite literal {m.group()!r} near " \
                          f"{text[max(0, m.start() - 60):m.end() + 20]!r}"
    for f in files:
        if f.suffix in (".h", ".sl"):
            _assert_float32_finite(_numbers(f.read_text(encoding="ascii")), f.name)
    setting = _numbers((out / "setting.h").read_text(encoding="ascii"))
    assert setting, "setting.h holds the scene's constants"

    checked = rp.check_shader_file(out / "terrain_shader.sl")
    assert "terrain_shader" == checked.shader.name

    doc = rp.parse_rib_file(out / "terrain.rib")
    pic = doc.picture()
    # the picture's terrain: tiles of one (cols + 2) x (rows + 2) control grid, less what the
    # camera cannot see (cut by whole patches), or single patches near the eye plane
    if pic.find("PatchMesh"):
        grid = pic.control_grid()
        assert grid.shape[0] <= hm.rows + 2 and grid.shape[1] <= hm.cols + 2
        seen = ~np.isnan(grid[..., 0])
        assert np.all(np.isfinite(grid[seen].astype(F32)))
    for r in pic.find("Patch"):
        assert np.asarray(r.param("P")).size == 16 * 3
    for mesh in doc.find("PatchMesh"):
        _, nu, _, nv, _ = mesh.args
        p = np.asarray(mesh.param("P"), dtype=np.float64)
        assert p.size == nu * nv * 3
        assert np.all(np.isfinite(p)) and np.all(np.isfinite(p.astype(F32)))
    for r in doc.requests:
        for v in list(r.args) + list(r.params.values()):
            if isinstance(v, (float, np.ndarray)):
                assert np.all(np.isfinite(np.asarray(v, np.float64).astype(F32))), r.name
    # the shader's parameters (Surface call) match its declarations
    surface = pic.one("Surface")
    # (constant_shading is passed only under constant interpolation)
    inputs = [n for n in checked.parameters
              if not n.startswith(AOV_PREFIXES) and n != CONSTANT_SHADING]
    assert len(surface.params) == len(inputs)


@pytest.mark.parametrize("case", ACCEPTED, ids=lambda c: c.name)
def test_hard_case_rsl_evaluates_like_the_reference(case, exports):
    scene, hm, out, _ = exports(case)
    _, _, pts, nrm = case.make()
    if pts is None:
        pts, nrm = reference.grid_points_normals(hm.heights, *hm.cell_xy_m)
    plan = plan_for(scene, hm)
    grid_fields = fields_for(plan, hm) or {}
    ev = rp.Evaluator(rp.check_shader_file(out / "terrain_shader.sl"), noise=noise3,
                      ambient=(0.2, 0.2, 0.2), distant=[((0.3, -0.4, 0.866), (2.0, 2.0, 2.0))],
                      textures={field_texture_files(q)[1]: v for q, v in grid_fields.items()})
    if pts.ndim == 3:   # a grid: the whole shader (calculatenormal differentiates along it)
        with np.errstate(all="raise"):     # no division by zero, overflow or invalid operation
            ci, oi = ev.shade(pts, nrm)
        assert np.all(np.isfinite(ci)) and ci.min() >= 0, case.name
        np.testing.assert_array_equal(oi, 1.0)
    fields = point_fields(plan, hm, pts)
    res = reference.evaluate(plan, pts, nrm, fields=fields)
    slope = reference.slope_degrees(nrm)
    for lp, sym in zip(plan.layers, layer_symbols(plan)):
        if not lp.mask_terms:
            continue
        quantities = {t.quantity for t in lp.mask_terms}
        args = ([pts] if lp.crossover is not None else []) \
            + ([pts[..., 2]] if "height" in quantities else []) \
            + ([slope] if "slope" in quantities else []) \
            + [fields[q] for q in FIELD_QUANTITIES if q in quantities] \
            + ([nrm] if "aspect" in quantities else [])
        with np.errstate(all="raise"):
            m = ev.call(f"rtc_mask_{sym.ident}", *args)
        np.testing.assert_allclose(m, res.masks[lp.index], atol=MASK_TOL,
                                   err_msg=f"{case.name}: mask of {lp.name}")

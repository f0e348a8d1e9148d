"""The layers' normal and point from the B-spline surface, not the mesh: what it fixes and costs.

    .venv/bin/python benchmarks/bench_surface_normal.py                   # every preset, ~20 min
    .venv/bin/python benchmarks/bench_surface_normal.py --presets default antarctica

Where a layer has a slope or aspect limit, the Cycles material reads the normal of the
terrain's B-spline surface (``plan.surface_grid``: its control points as an image,
*Cubic*, differentiated; ``material.surface_normal``) instead of the subdivided mesh's
interpolated vertex normal, at the surface's point along the ray rather than the facet's
hit point (``material.surface_point``). Per preset at 320×200, the scene's camera:

1. **Masks.** Every layer's effective mask (Shader AOV ``rtc_eff_<i>``, 64 spp, seed 0) at
   the scene's ``subdivision_render`` with the mesh normal, with the surface normal at the
   facet's hit point and with the shipped material (surface normal at the surface's point),
   against the shipped material at two subdivision levels more (16× the triangles): IoU of
   mask > 0.5 over terrain pixels.
2. **Time.** ``_render.Session`` (CPU seconds of the render alone, persistent data, an untimed
   warm-up after each material switch): the three materials, 16 spp, no AOVs, rendered in
   turn ``--repeats`` times, the fastest kept.

Writes ``docs/benchmarks/surface_normal.md`` and ``.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys
import tempfile

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import _render as R  # noqa: E402
from _common import ROOT, machine  # noqa: E402

from bench_aqsis import cycles_render, iou  # noqa: E402

from rtc_terrain.node_groups.material import build_terrain_material  # noqa: E402
from rtc_terrain.terrain_model.scene_io import load_scene  # noqa: E402

DOCS = ROOT / "docs" / "benchmarks"
RES = (320, 200)
MASK_SPP = 64
TIME_SPP = 16
REFERENCE_LEVELS = 2


def mesh_normal_builder(plan, **kw):
    """The shipped material with the mesh's interpolated normal (no ``surface_grid``)."""
    return build_terrain_material(dataclasses.replace(plan, surface_grid=None), **kw)


def facet_point_builder(plan, **kw):
    """The shipped material with the surface normal at the facet's hit point."""
    return build_terrain_material(plan, on_surface=False, **kw)


BUILDERS = {"mesh": mesh_normal_builder, "facet": facet_point_builder,
            "surface": build_terrain_material}


def _spec(base, level=None, samples=MASK_SPP):
    """``base`` at RES, ``samples`` spp, no denoising, at subdivision ``level`` (None: its own)."""
    image = dataclasses.replace(base.image, width=RES[0], height=RES[1], samples=samples,
                                denoise=False)
    terrain = base.terrain if level is None else dataclasses.replace(base.terrain,
                                                                     subdivision_render=level)
    return dataclasses.replace(base, image=image, terrain=terrain)


def masks(spec, work: pathlib.Path, variant: str):
    """{layer index: effective mask (H, W)} from Cycles' AOVs (seed 0) with the
    :data:`BUILDERS` ``variant``, and the plan."""
    _, out, _, _, plan = cycles_render(spec, spec.image.samples, work, material=BUILDERS[variant])
    return out, plan


def study(name, work, repeats):
    base = load_scene(R.preset_path(name))
    level = base.terrain.subdivision_render
    mesh, plan = masks(_spec(base), work, "mesh")
    if plan.surface_grid is None:                   # no layer reads the normal: nothing to see
        return {"preset": name, "reads_normal": False}
    ref, _ = masks(_spec(base, level + REFERENCE_LEVELS), work, "surface")
    got = {"mesh_normal": mesh, "surface_normal": masks(_spec(base), work, "facet")[0],
           "surface_point": masks(_spec(base), work, "surface")[0]}
    terrain = ref[0] > 0.5
    layers = {}
    for lp in plan.layers[1:]:
        if lp.index in ref and lp.mask_terms:
            values = {k: iou(m[lp.index], ref[lp.index], terrain)[0] for k, m in got.items()}
            if values["mesh_normal"] is not None:
                layers[lp.name] = values
    session = R.Session(name, RES, spec=_spec(base, samples=TIME_SPP), samples=TIME_SPP)
    session.add_material("mesh", builder=mesh_normal_builder)
    session.add_material("facet", builder=facet_point_builder)
    times = {"surface": [], "facet": [], "mesh": []}
    for _ in range(repeats):
        for key, mat in (("surface", "shipped"), ("facet", "facet"), ("mesh", "mesh")):
            session.use(mat)
            times[key].append(session.render(key)[1])
    row = {"preset": name, "reads_normal": True, "subdivision_render": level,
           "reference_subdivision": level + REFERENCE_LEVELS, "layers": layers,
           "surface_s": min(times["surface"]), "facet_s": min(times["facet"]),
           "mesh_s": min(times["mesh"]), "times": times}
    row["time_ratio"] = row["surface_s"] / row["mesh_s"]
    row["facet_time_ratio"] = row["facet_s"] / row["mesh_s"]
    worst = {k: min(v[k] for v in layers.values()) if layers else None for k in got}
    print(f"{name}: worst IoU against subdivision {level + REFERENCE_LEVELS}: {worst}; "
          f"time ×{row['facet_time_ratio']:.3f} (facet), ×{row['time_ratio']:.3f} (surface "
          "point)", flush=True)
    return row


def write_report(rows, repeats):
    lines = ["# The layers' smooth normal and point: the B-spline surface's against the mesh's", "",
             f"Machine: {machine()}. Written by `benchmarks/bench_surface_normal.py` "
             f"({RES[0]}x{RES[1]} px, the scene's camera; rerun it to reproduce).", "",
             "Masks: each layer's effective mask (Cycles AOV, "
             f"{MASK_SPP} spp, seed 0) at the scene's subdivision, with the mesh's interpolated "
             "normal, with the B-spline surface's normal at the facet's hit point, and with the "
             "shipped material (the surface's normal, height, fields and crossover noise at the "
             "surface's point along the ray), against the shipped material at "
             f"{REFERENCE_LEVELS} subdivision levels more: IoU of mask > 0.5 over terrain "
             f"pixels. Time: CPU seconds of a {TIME_SPP}-spp render without AOVs, the fastest of "
             f"{repeats} interleaved, over the mesh normal's.", "",
             "| preset | subdivision (reference) | layers' IoU: mesh normal → surface normal "
             "→ surface point | time ratio: surface normal, surface point |",
             "|---|---|---|---|"]
    for r in rows:
        if not r["reads_normal"]:
            lines.append(f"| {r['preset']} | – | no slope or aspect limit | – |")
            continue
        parts = ", ".join(f"{k} {v['mesh_normal']:.3f} → {v['surface_normal']:.3f} → "
                          f"{v['surface_point']:.3f}"
                          for k, v in r["layers"].items()) or "none in view"
        lines.append(f"| {r['preset']} | {r['subdivision_render']} "
                     f"({r['reference_subdivision']}) | {parts} | "
                     f"{r['facet_time_ratio']:.3f}, {r['time_ratio']:.3f} |")
    DOCS.mkdir(parents=True, exist_ok=True)
    (DOCS / "surface_normal.md").write_text("\n".join(lines) + "\n")
    (DOCS / "surface_normal.json").write_text(json.dumps(
        {"machine": machine(), "resolution": RES, "rows": rows}, indent=1))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="*", default=list(R.PRESETS))
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="rtc-bench-normal-") as tmp:
        rows = [study(name, pathlib.Path(tmp), args.repeats) for name in args.presets]
    write_report(rows, args.repeats)
    print(f"wrote {DOCS / 'surface_normal.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

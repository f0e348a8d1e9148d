"""Validate ``terrain_model/quality.py``'s picks with real renders.

For each preset of the front and each target, ``quality.pick`` chooses the
settings, ``quality.apply_pick`` makes the scene (samples, adaptive sampling,
denoise, decimation, octave counts), and the scene is built and rendered at
the front's resolution with the benchmarks' session settings; the image is
compared with the samples study's reference render of the full-quality scene
(``benchmarks/out/renders/<preset>_reference.exr``, which ``bench_samples.py``
leaves behind). A pick is validated when the measured RMSE ≤ the target.

    .venv/bin/python benchmarks/bench_quality.py [--front docs/benchmarks/front.json]
        [--targets 0.02 0.01] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import _metrics as M  # noqa: E402
import _render as R  # noqa: E402
from _common import machine  # noqa: E402

from rtc_terrain.node_groups.build import load_scene_terrain  # noqa: E402
from rtc_terrain.terrain_model import quality as Q  # noqa: E402


def label(p) -> str:
    return (f"{p.samples} spp{' +adaptive' if p.adaptive else ''}{' +denoise' if p.denoise else ''}"
            f", octaves {p.octaves}, decimate {p.decimate}")


def validate(front, preset, target, workdir) -> dict | None:
    ref = pathlib.Path(workdir) / f"{preset}_reference.exr"
    if not ref.is_file():
        print(f"{preset}: no reference render at {ref} (run bench_samples.py first); skipped")
        return None
    stale = front["presets"][preset].get("preset_sha256") not in (None, R.preset_sha256(preset))
    if stale:
        print(f"{preset}: the preset changed since the front was measured (pick may be stale)")
    p = Q.pick(target, preset, front)
    spec = R.load_preset(preset)
    full, _ = load_scene_terrain(spec)
    scene = Q.apply_pick(spec, p, heightmap=full, width_px=front["resolution"][0])
    s = R.Session(preset, tuple(front["resolution"]), spec=scene, samples=p.samples,
                  workdir=workdir)
    s.set(samples=p.samples, adaptive=p.adaptive, denoise=p.denoise, seed=0)
    path, secs = s.render(f"quality_{target}")
    e = M.compare(M.display(path), M.display(ref))
    row = {"preset": preset, "target": target, "label": label(p), "pick": p.as_dict(),
           "predicted": p.error, "measured": e["rmse"], "max": e["max"], "seconds": secs,
           "predicted_seconds": p.seconds, "met": e["rmse"] <= target, "stale": stale}
    print(f"{preset} target {target}: {row['label']} → predicted {p.error:.4f}, measured "
          f"{e['rmse']:.4f} ({'met' if row['met'] else 'NOT met'}), {secs:.2f} s", flush=True)
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--front", type=pathlib.Path, default=Q.FRONT_PATH)
    ap.add_argument("--targets", type=float, nargs="+", default=[0.02, 0.01])
    ap.add_argument("--presets", nargs="+")
    ap.add_argument("--workdir", type=pathlib.Path, default=R.WORKDIR)
    ap.add_argument("--json", type=pathlib.Path)
    args = ap.parse_args(argv)
    front = Q.load_front(args.front)
    rows = []
    for preset in args.presets or list(front["presets"]):
        for target in args.targets:
            r = validate(front, preset, target, args.workdir)
            if r is not None:
                rows.append(r)
    out = {"study": "quality", "machine": machine(), "front": str(args.front), "rows": rows}
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

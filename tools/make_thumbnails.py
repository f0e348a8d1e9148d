"""Render the preset gallery's thumbnails: scenes/thumbnails/NAME.png for every scenes/NAME.toml.

    .venv/bin/python tools/make_thumbnails.py [--res 192x120] [--samples 16]

Each is ``rtc render`` of the preset at a small size (the sidebar shows them through
``bpy.utils.previews``); rerun after changing a preset. About 10 s a preset on 2 cores.
"""

from __future__ import annotations

import argparse
import pathlib
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--res", default="192x120")
    ap.add_argument("--samples", default="16")
    args = ap.parse_args(argv)
    out = ROOT / "scenes" / "thumbnails"
    out.mkdir(exist_ok=True)
    for scene in sorted((ROOT / "scenes").glob("*.toml")):
        t = time.monotonic()
        subprocess.run([sys.executable, str(ROOT / "rtc.py"), "render", str(scene), "--out",
                        str(out / f"{scene.stem}.png"), "--res", args.res, "--samples",
                        args.samples, "--overwrite"], check=True, stdout=subprocess.DEVNULL)
        print(f"{scene.stem}: {time.monotonic() - t:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The memory guard on the command line: a build that would not fit is one ``rtc: error:``
line naming the estimate, what is available and what to lower — before anything is built —
and never an abort (exit 134), whatever ``ulimit -v`` says."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
RTC = ROOT / "rtc.py"
pytestmark = pytest.mark.render


def big_scene(folder: pathlib.Path, n: int = 513, mesh: str = "full", level: int = 3) -> pathlib.Path:
    """An n×n 16-bit map (1 m cells, smooth hills) and a scene rendering it at 64×36."""
    y, x = np.mgrid[0:n, 0:n]
    z = 0.5 + 0.25 * np.sin(x / 23.0) * np.cos(y / 31.0) + 0.2 * np.sin((x + y) / 11.0)
    (folder / "big.r16").write_bytes((z * 65535).astype("<u2").tobytes())
    scene = folder / "big.toml"
    scene.write_text(f"""schema_version = 1
name = "memory test"
[terrain]
path = "big.r16"
cell_size_m = 1.0
elevation_range_m = [0.0, 80.0]
subdivision_viewport = 0
subdivision_render = {level}
mesh = "{mesh}"
[camera]
y_m = {-0.3 * n}
height_above_terrain_m = 30.0
pitch_deg = -12.0
[image]
width = 64
height = 36
samples = 1
denoise = false
[[layers]]
name = "Base"
""", encoding="utf-8")
    return scene


def rtc(*args, cwd, env_extra=None, ulimit_kb=None, timeout=300):
    env = dict(os.environ, RTC_CACHE=str(pathlib.Path(cwd) / "cache"), **(env_extra or {}))
    cmd = [sys.executable, str(RTC), *map(str, args)]
    if ulimit_kb is not None:
        cmd = ["bash", "-c", f'ulimit -v {ulimit_kb} && exec "$@"', "rtc", *cmd]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def one_error(proc) -> str:
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("rtc: error:")]
    assert proc.returncode == 1 and len(lines) == 1, (proc.returncode, proc.stderr[-3000:])
    assert "Traceback" not in proc.stderr
    return lines[0]


def test_a_full_mesh_that_would_not_fit_is_refused_in_one_line(tmp_path):
    scene = big_scene(tmp_path, mesh="full", level=3)
    out = tmp_path / "o.png"
    proc = rtc("render", scene, "--out", out, cwd=tmp_path,
               env_extra={"RTC_MEMORY_AVAILABLE_MB": "400"})
    line = one_error(proc)
    assert "terrain.mesh: the build would need about" in line and "(full mesh)" in line
    assert "400 MB available (MemAvailable)" in line
    assert "lower terrain.subdivision_render" in line and "subdivided render mesh" in line
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["big.r16", "big.toml"]


def test_auto_renders_the_same_scene_adaptively(tmp_path):
    """3 GB "available": the full mesh (about 4.8 GB) does not fit, the adaptive one (0.5 GB on
    Blender 5.0, 1.4 GB on 4.2's Experimental adaptive subdivision) does."""
    scene = big_scene(tmp_path, mesh="auto", level=3)
    out = tmp_path / "o.png"
    proc = rtc("render", scene, "--out", out, cwd=tmp_path,
               env_extra={"RTC_MEMORY_AVAILABLE_MB": "3000"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "rtc: warning: terrain.mesh: adaptive — the full mesh would need about" in proc.stdout
    assert out.is_file() and out.stat().st_size > 0


@pytest.mark.parametrize("limit_gb", [1.8, 2.2, 3.0])
def test_never_an_abort_under_ulimit_v(tmp_path, limit_gb):
    """A 513² map at 3 levels needs about 4.8 GB as a full mesh: under each address-space
    limit the command either renders (adaptively) or refuses in one line; never exit 134."""
    for mesh in ("full", "auto"):
        folder = tmp_path / mesh
        folder.mkdir()
        scene = big_scene(folder, mesh=mesh, level=3)
        proc = rtc("render", scene, "--out", folder / "o.png", cwd=folder,
                   ulimit_kb=int(limit_gb * 2**20))
        assert proc.returncode in (0, 1), (limit_gb, mesh, proc.returncode, proc.stderr[-3000:])
        if mesh == "full":
            assert "of address space left (ulimit -v)" in one_error(proc)
        elif proc.returncode == 1:
            # refused by the estimate, or (the estimate being a model) Blender's own
            # "Out of memory" during the render: one line either way, nothing written
            line = one_error(proc)
            assert ("of address space left (ulimit -v)" in line
                    or "the render failed: Out of memory" in line), line
            assert not (folder / "o.png").exists()
        else:
            assert (folder / "o.png").is_file()

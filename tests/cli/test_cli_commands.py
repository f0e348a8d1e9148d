"""The `export-rsl` and `preview` subcommands of rtc.py."""

import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]


def run(*args):
    return subprocess.run([sys.executable, str(ROOT / "rtc.py"), *args], capture_output=True,
                          text=True, timeout=300)


def test_export_rsl_writes_the_thesis_modules_and_refuses_a_full_folder(tmp_path):
    out = tmp_path / "rsl"
    r = run("export-rsl", str(ROOT / "scenes" / "ruapehu.toml"), "--out", str(out))
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in out.iterdir())
    noise = sorted(n for n in names if n.startswith("rtc_noise_"))   # baked noise textures
    assert noise and noise == sorted(f"rtc_noise_{k}.tif" for k in range(len(noise)))
    assert sorted(set(names) - set(noise)) == sorted(
        ["turbulence.h", "colour.h", "bump_mapping.h", "resolve_function.h", "setting.h",
         "terrain_shader.sl", "terrain.rib",
         "rtc_haze.sl",                     # Ruapehu has haze (effects)
         "rtc_sky.sl", "rtc_sky.tif"])      # the sky imager, Cycles' sky baked
    assert "aqsl rtc_haze.sl -o rtc_haze.slx" in r.stdout      # the hint compiles every shader
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    again = run("export-rsl", str(ROOT / "scenes" / "ruapehu.toml"), "--out", str(out))
    assert again.returncode != 0
    lines = again.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rtc: error:") and "not empty" in lines[0]
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_preview_writes_reference_and_one_coverage_per_layer(tmp_path):
    r = run("preview", str(ROOT / "scenes" / "ruapehu.toml"), "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["coverage_01_Rock.png", "coverage_02_Snow.png", "reference.png"]
    assert (tmp_path / "reference.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = run("preview", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "x"))
    assert bad.returncode != 0 and "cannot be read" in bad.stderr
    assert not (tmp_path / "x").exists()

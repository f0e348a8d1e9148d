"""``rtc.py export-maps`` end to end: the files, the progress lines, one error line on bad
input, existing files refused without --overwrite, an eroded scene's extra files."""

import json
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]

MAPS = ["aspect.exr", "curvature.exr", "exposure.exr", "flow.exr", "height.exr", "weights.json"]


def run(*args):
    return subprocess.run([sys.executable, str(ROOT / "rtc.py"), *args], capture_output=True,
                          text=True, timeout=300)


def listing(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def expected_files(scene_path):
    """The maps of a shipped scene (which may be eroded) and its layers' weight files."""
    from rtc_terrain.terrain_model.layers import flatten
    from rtc_terrain.terrain_model.scene_io import load_scene

    scene = load_scene(scene_path)
    extra = ["deposition.exr", "erosion.json"] if scene.terrain.erosion is not None else []
    layers = [f"weights/{layer.name}.png" for layer, _ in flatten(scene.root) if layer.enabled]
    return sorted(MAPS + extra), layers


def test_export_maps_writes_the_maps_and_refuses_to_overwrite_them(tmp_path):
    scene = ROOT / "scenes" / "default.toml"
    maps, layers = expected_files(scene)
    out = tmp_path / "maps"
    r = run("export-maps", str(scene), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert listing(out) == sorted(maps + layers)
    assert f"rtc: wrote {out / 'height.exr'}" in r.stdout
    assert "rtc: computed exposure (" in r.stdout
    assert f"rtc: exported {len(maps + layers)} files" in r.stdout
    meta = json.loads((out / "weights.json").read_text())
    assert meta["order"] == layers and meta["size"] == {"cols": 129, "rows": 129}
    assert (out / "height.exr").read_bytes()[:4] == b"\x76\x2f\x31\x01"
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    again = run("export-maps", str(scene), "--out", str(out))
    assert again.returncode == 1
    lines = again.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rtc: error:"), again.stderr
    assert "height.exr: already exists" in lines[0] and "--overwrite" in lines[0]
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    forced = run("export-maps", str(scene), "--out", str(out), "--overwrite")
    assert forced.returncode == 0, forced.stderr
    assert listing(out) == sorted(maps + layers)


def test_export_maps_bad_input_is_one_line_and_writes_nothing(tmp_path):
    bad = run("export-maps", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "x"))
    assert bad.returncode != 0 and bad.stderr.count("\n") == 1
    assert bad.stderr.startswith("rtc: error:") and "cannot be read" in bad.stderr
    assert not (tmp_path / "x").exists()
    (tmp_path / "file").write_text("x")
    r = run("export-maps", str(ROOT / "scenes" / "default.toml"), "--out", str(tmp_path / "file"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "not a folder" in r.stderr
    r = run("export-maps", str(ROOT / "scenes" / "default.toml"))
    assert r.returncode == 2 and "--out" in r.stderr


def test_export_maps_of_an_eroded_scene(tmp_path):
    scene = tmp_path / "eroded.toml"
    scene.write_text('''schema_version = 1
name = "eroded"

[terrain]
cell_size_m = 1.0

[terrain.generator]
kind = "perlin"
width = 33
height = 33
relief_m = 20.0

[terrain.erosion]
iterations = 10
thermal_iterations = 2
edges = "open"

[[layers]]
name = "Base"
depth = 0
''')
    out = tmp_path / "maps"
    r = run("export-maps", str(scene), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert listing(out) == sorted(MAPS + ["deposition.exr", "erosion.json", "weights/Base.png"])
    record = json.loads((out / "erosion.json").read_text())
    assert record["parameters"]["iterations"] == 10 and record["parameters"]["edges"] == "open"
    assert record["volume_before_m3"] > 0 and record["volume_out_m3"] >= 0

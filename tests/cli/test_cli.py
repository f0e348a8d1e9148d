"""The command line (rtc.py → cli/): renders, one-line errors, atomic outputs."""

from __future__ import annotations

import os
import pathlib
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from rtc_terrain.cli import args as cli_args  # noqa: E402
from rtc_terrain.cli.commands import COMMANDS, Command  # noqa: E402
from rtc_terrain.cli.main import main as cli_main  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
RTC = ROOT / "rtc.py"

SCENE = """\
schema_version = 1
name = "batch test"

[terrain]
cell_size_m = 2.0
subdivision_viewport = 0
subdivision_render = 1

[terrain.generator]
kind = "perlin"
width = 33
height = 33
seed = 4
relief_m = 12.0

[camera]
x_m = 0.0
y_m = -40.0
height_above_terrain_m = 15.0
heading_deg = 0.0
pitch_deg = -20.0
fov_deg = {fov}

[image]
width = {width}
height = {height}
samples = {samples}
denoise = false

[[layers]]
name = "Base"
colours = ["#4e4f31", "#543a37", "#373933", "#6d6a45"]
colour_noise = {{ frequency = 0.1, amplitude = 1.0, octaves = 3, persistence = 0.5 }}
"""


def write_scene(folder: pathlib.Path, name="scene.toml", *, fov=60.0, width=64, height=48,
                samples=4, extra="") -> pathlib.Path:
    p = folder / name
    p.write_text(SCENE.format(fov=fov, width=width, height=height, samples=samples) + extra,
                 encoding="utf-8")
    return p


def run_rtc(*args, cwd, timeout=300):
    return subprocess.run([sys.executable, str(RTC), *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


def error_lines(stderr: str) -> list:
    return [ln for ln in stderr.splitlines() if ln.startswith("rtc: error:")]


def assert_one_line_error(proc, *needles):
    assert proc.returncode != 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = error_lines(proc.stderr)
    assert len(lines) == 1, proc.stderr
    assert proc.stderr.strip() == lines[0], proc.stderr    # nothing else on stderr
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def no_temp_files(folder: pathlib.Path):
    return [p.name for p in folder.iterdir() if ".rtc-tmp" in p.name]


# ---------------------------------------------------------------------------
# in-process: argument errors (no bpy, no render)
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("argv,needle", [
    ([], "required"),
    (["render"], "required"),
    (["render", "x.toml"], "--out"),
    (["render", "x.toml", "--out", "o.png", "--res", "64by48"], "64by48"),
    (["render", "x.toml", "--out", "o.png", "--samples", "0"], "≥ 1"),
    (["render", "x.toml", "--out", "o.jpg"], "must end in .png"),
    (["render", "x.toml", "--out", "o.png", "--max-error", "0"], "'0' must be > 0"),
    (["render", "x.toml", "--out", "o.png", "--time-budget", "-3"], "'-3' must be > 0"),
    (["render", "x.toml", "--out", "o.png", "--samples", "4", "--max-error", "0.01"],
     "not allowed with argument --samples"),
    (["render", "x.toml", "--out", "o.png", "--engine", "workbench"],
     "--engine: invalid choice: 'workbench'"),
    (["export-rsl", "x.toml", "--out", "d", "--shading-rate", "0"], "'0' must be > 0"),
    (["export-rsl", "x.toml", "--out", "d", "--shading-interpolation", "linear"],
     "--shading-interpolation: invalid choice: 'linear'"),
    (["export-rsl", "x.toml", "--out", "d", "--noise-resolution", "0"], "≥ 1"),
    (["export-rsl", "x.toml", "--out", "d", "--pixel-samples", "0"], "≥ 1"),
    (["frobnicate"], "frobnicate"),
])
def test_usage_errors_are_one_line(argv, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli_main(argv) == cli_args.EXIT_USAGE
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rtc: error: ") and needle in err, err


def test_match_cycles_sets_the_export_quality_and_an_explicit_option_wins():
    from rtc_terrain.cli.commands import _quality_options
    from rtc_terrain.cli.main import build_parser
    from rtc_terrain.rsl_export.export import MATCHING_CYCLES

    def options(*extra):
        return _quality_options(build_parser().parse_args(["export-rsl", "x.toml", "--out", "d",
                                                           *extra]))

    assert options() == {"shading_rate": 1.0, "shading_interpolation": "smooth",
                         "noise_resolution": None, "pixel_samples": None,
                         "pixel_filter": "mitchell"}
    assert options("--match-cycles") == MATCHING_CYCLES
    assert MATCHING_CYCLES["shading_rate"] != 0.5
    assert options("--match-cycles", "--shading-rate", "0.5") == {**MATCHING_CYCLES,
                                                                  "shading_rate": 0.5}
    assert options("--noise-resolution", "1024")["noise_resolution"] == 1024
    assert options("--match-cycles", "--pixel-samples", "3")["pixel_samples"] == 3
    assert options("--match-cycles", "--pixel-filter", "mitchell")["pixel_filter"] == "mitchell"
    assert options("--pixel-filter", "cycles")["pixel_filter"] == "cycles"


def test_missing_scene_file_in_process(capsys, tmp_path):
    code = cli_main(["render", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o.png")])
    assert code == cli_args.EXIT_ERROR
    err = capsys.readouterr().err
    assert err.startswith("rtc: error: ") and "nope.toml" in err and err.count("\n") == 1
    assert not (tmp_path / "o.png").exists()


def test_commands_are_listed_explicitly(capsys):
    """A command is a Command in the list passed to main; nothing registers itself."""
    seen = {}
    extra = Command("list-test", lambda args: seen.setdefault("ok", args.x) and 0,
                    lambda p: p.add_argument("x"), help="test")
    assert cli_main(["list-test", "hello"], COMMANDS + (extra,)) == 0
    assert seen == {"ok": "hello"}
    assert cli_main(["list-test", "hello"]) == cli_args.EXIT_USAGE       # not in COMMANDS
    assert "invalid choice: 'list-test'" in capsys.readouterr().err
    with pytest.raises(ValueError, match="duplicate"):
        from rtc_terrain.cli.main import build_parser

        build_parser(COMMANDS + (COMMANDS[0],))


@pytest.mark.parametrize("parse, text, value", [
    (cli_args.resolution, "64x48", (64, 48)), (cli_args.resolution, " 640 X 480 ", (640, 480)),
    (cli_args.resolution, "2×3", (2, 3)), (cli_args.positive_int, "7", 7),
    (cli_args.non_negative_int, "0", 0), (cli_args.positive_float, "0.5", 0.5)])
def test_argument_types_accept(parse, text, value):
    assert parse(text) == value


@pytest.mark.parametrize("parse, text, needle", [
    (cli_args.resolution, "64by48", "is not WIDTHxHEIGHT"), (cli_args.resolution, "0x4", "0x4"),
    (cli_args.positive_int, "0", "must be ≥ 1"), (cli_args.positive_int, "1.5", "not an integer"),
    (cli_args.non_negative_int, "-1", "must be ≥ 0"), (cli_args.positive_float, "0", "> 0"),
    (cli_args.positive_float, "inf", "> 0"), (cli_args.positive_float, "x", "not a number")])
def test_argument_types_reject_naming_the_text(parse, text, needle):
    import argparse

    with pytest.raises(argparse.ArgumentTypeError) as ei:
        parse(text)
    assert needle in str(ei.value) and repr(text) in str(ei.value)


# ---------------------------------------------------------------------------
# subprocess: the real command
# ---------------------------------------------------------------------------

@pytest.mark.render
def test_render_to_a_target_error_and_a_time_budget(tmp_path):
    """--max-error / --time-budget: a probe first, one line with the choice and the
    prediction, one with the measured time; an impossible budget is one error line."""
    scene = write_scene(tmp_path, width=48, height=30)
    proc = run_rtc("render", scene, "--out", tmp_path / "e.png", "--max-error", "0.03",
                   cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("rtc: quality:")]
    assert len(lines) == 2, proc.stdout
    m = re.search(r"probe [\d.]+ s .*; (\d+) samples, adaptive sampling off, denoiser off, full "
                  r"octaves; predicted ([\d.]+) s, error ([\d.]+)$", lines[0])
    assert m and float(m[3]) <= 0.03 and "denoised" not in lines[0], lines[0]
    assert re.fullmatch(r"rtc: quality: rendered in [\d.]+ s \(predicted [\d.]+ s\)", lines[1])
    assert (tmp_path / "e.png").is_file() and no_temp_files(tmp_path) == []
    # image.denoise on: the probe measures the denoiser too, and the choice may take it
    den = write_scene(tmp_path, "den.toml", width=48, height=30)
    den.write_text(den.read_text().replace("denoise = false", "denoise = true", 1))
    proc = run_rtc("render", den, "--out", tmp_path / "d.png", "--max-error", "0.03",
                   cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("rtc: quality:"))
    m = re.search(r"; denoised 2/8 samples: error [\d.]+/[\d.]+, \+[\d.]+ s\); (\d+) samples, "
                  r"adaptive sampling off, denoiser (off|on \(OpenImageDenoise, albedo \+ "
                  r"normal\)), full octaves; predicted [\d.]+ s, error ([\d.]+)$", line)
    assert m and float(m[3]) <= 0.03, line
    proc = run_rtc("render", scene, "--out", tmp_path / "b.png", "--time-budget", "0.001",
                   cwd=tmp_path)
    assert_one_line_error(proc, "--time-budget 0.001", "one sample already takes")
    assert not (tmp_path / "b.png").exists()


def _eevee_unavailable(proc) -> str | None:
    """Why EEVEE could not render here (no OpenGL/EGL context for the bpy module), or None."""
    text = proc.stdout + proc.stderr
    for mark in ("GPU", "OpenGL", "EGL", "GHOST", "context"):
        if proc.returncode != 0 and mark in text:
            return (f"EEVEE needs an OpenGL context, which this machine's bpy could not make "
                    f"({mark!r} in its output); run on a machine with a GPU or Mesa's EGL")
    return None


@pytest.mark.render
@pytest.mark.skipif(os.environ.get("RTC_TEST_EEVEE") != "1",
                    reason="EEVEE renders: without a GPU the bpy module runs EEVEE through "
                           "software OpenGL, minutes per render (shader compilation); set "
                           "RTC_TEST_EEVEE=1 to run them (on a GPU machine: seconds)")
def test_render_with_eevee_and_the_automatic_engine(tmp_path, monkeypatch):
    """--engine eevee renders the same node groups in EEVEE (the built line names it; a
    finite picture); --engine auto with a target measures EEVEE in the probe and says so."""
    oiio = pytest.importorskip("OpenImageIO")
    monkeypatch.setenv("RTC_EEVEE_PROBE", "1")          # probe EEVEE even without a GPU
    scene = write_scene(tmp_path, width=32, height=20, samples=2)
    proc = run_rtc("render", scene, "--out", tmp_path / "v.png", "--engine", "eevee",
                   cwd=tmp_path, timeout=900)
    why = _eevee_unavailable(proc)
    if why:
        pytest.skip(why)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.search(r"rtc: built .* 32×20 px, EEVEE, 2 samples", proc.stdout), proc.stdout
    img = oiio.ImageInput.open(str(tmp_path / "v.png"))
    try:
        pixels = img.read_image(oiio.FLOAT)
    finally:
        img.close()
    assert np.isfinite(pixels).all() and 0.02 < float(pixels[..., :3].mean()) < 0.98
    proc = run_rtc("render", scene, "--out", tmp_path / "a.png", "--engine", "auto",
                   "--max-error", "0.05", cwd=tmp_path, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("rtc: quality:"))
    m = re.search(r"; EEVEE 16 samples: ([\d.]+) s, error ([\d.]+)\); (EEVEE|\d+ samples)", line)
    assert m, line
    ev_s, ev_err = float(m[1]), float(m[2])
    predicted = float(re.search(r"predicted ([\d.]+) s, error", line)[1])
    if m[3] == "EEVEE":               # taken: it meets the target (with the margin), its time
        assert ev_err <= 0.05 / 1.1 + 5e-5 and predicted == ev_s, line
    else:                             # not taken: it misses the target or is not faster
        assert ev_err > 0.05 / 1.1 - 5e-5 or ev_s >= predicted - 0.05, line


@pytest.mark.render
def test_the_automatic_engine_without_a_gpu_stays_with_cycles(tmp_path, monkeypatch):
    """Where Cycles finds no GPU, --engine auto does not probe EEVEE (it would run through
    software OpenGL for many minutes): the quality line says why and Cycles renders;
    --engine eevee with a target is one error line naming the option."""
    from rtc_terrain.node_groups.engines import gpu_devices

    if gpu_devices():
        pytest.skip("a GPU is here: test_render_with_eevee_and_the_automatic_engine covers it "
                    "(RTC_TEST_EEVEE=1)")
    monkeypatch.delenv("RTC_EEVEE_PROBE", raising=False)
    scene = write_scene(tmp_path, width=32, height=20)
    proc = run_rtc("render", scene, "--out", tmp_path / "a.png", "--engine", "auto",
                   "--max-error", "0.05", cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("rtc: quality:"))
    assert "; EEVEE not measured: no GPU here" in line and "adaptive sampling off" in line, line
    assert (tmp_path / "a.png").is_file()
    proc = run_rtc("render", scene, "--out", tmp_path / "e.png", "--engine", "eevee",
                   "--max-error", "0.05", cwd=tmp_path)
    assert_one_line_error(proc, "--max-error 0.05: EEVEE could not be probed here (no GPU here")
    assert not (tmp_path / "e.png").exists()


@pytest.mark.render
def test_render_with_a_named_quality(tmp_path):
    """--quality draft is the target error 0.04, as is [image] quality = "draft" (the
    quality line names it); a scene with both quality and max_error is one error line."""
    scene = write_scene(tmp_path, width=48, height=30)
    proc = run_rtc("render", scene, "--out", tmp_path / "d.png", "--quality", "draft",
                   cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("rtc: quality:")]
    m = re.search(r"predicted [\d.]+ s, error ([\d.]+)$", lines[0])
    assert m and float(m[1]) <= 0.04, lines
    text = scene.read_text().replace("[image]", "[image]\nquality = \"draft\"\nmax_error = 0.02", 1)
    (tmp_path / "both.toml").write_text(text)
    proc = run_rtc("render", tmp_path / "both.toml", "--out", tmp_path / "x.png", cwd=tmp_path)
    assert_one_line_error(proc, "image.quality", "choose one")


@pytest.mark.render
def test_render_with_the_near_far_octave_split(tmp_path):
    """--octaves near_far: the quality line names the split the model chose for this camera
    and width (the vista study scene: a split pays), and the render finishes."""
    import dataclasses

    from rtc_terrain.terrain_model import quality, terrain
    from rtc_terrain.terrain_model.scene_io import load_scene

    src = ROOT / "benchmarks" / "scenes" / "vista.toml"
    spec = load_scene(src)
    spec = dataclasses.replace(spec, image=dataclasses.replace(spec.image, width=160, height=100,
                                                               octaves="near_far"))
    plan = terrain.plan_for(spec, terrain.load_terrain(spec))
    assert plan.far is not None
    proc = run_rtc("render", src, "--out", tmp_path / "v.png", "--res", "160x100", "--samples",
                   "1", "--octaves", "near_far", cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert f"rtc: quality: {quality.octave_split_text(plan)}" in proc.stdout.splitlines()
    assert (tmp_path / "v.png").is_file()


@pytest.mark.render
def test_render_tiny_scene(tmp_path):
    oiio = pytest.importorskip("OpenImageIO")
    scene = write_scene(tmp_path)
    out = tmp_path / "out.png"
    blend = tmp_path / "scene.blend"
    proc = run_rtc("render", scene, "--out", out, "--save-blend", blend, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    assert out.is_file() and blend.is_file()
    assert no_temp_files(tmp_path) == []
    progress = [ln for ln in proc.stdout.splitlines() if ln.startswith("rtc: rendering:")]
    assert progress, proc.stdout
    assert re.fullmatch(r"rtc: rendering: 4/4 samples \(100%\), elapsed \d+:\d\d, ETA 0:00",
                        progress[-1]), progress
    assert all(re.search(r"\d+/4 samples .* elapsed \d+:\d\d, ETA ", ln) for ln in progress)
    img = oiio.ImageInput.open(str(out))
    try:
        spec = img.spec()
        assert (spec.width, spec.height, spec.nchannels) == (64, 48, 3)
        assert spec.format == oiio.UINT8
        pixels = img.read_image(oiio.UINT8)
    finally:
        img.close()
    assert pixels.std() > 1.0           # not a blank image: sky and lit terrain
    # an existing output is refused and left untouched
    before = out.read_bytes()
    mtime = out.stat().st_mtime_ns
    proc2 = run_rtc("render", scene, "--out", out, "--samples", "1", cwd=tmp_path)
    assert_one_line_error(proc2, "already exists", "--overwrite")
    assert out.read_bytes() == before and out.stat().st_mtime_ns == mtime
    # ... and replaced with --overwrite, with the --res override
    proc3 = run_rtc("render", scene, "--out", out, "--samples", "1", "--res", "32x24",
                    "--overwrite", cwd=tmp_path)
    assert proc3.returncode == 0, proc3.stderr
    img = oiio.ImageInput.open(str(out))
    assert (img.spec().width, img.spec().height) == (32, 24)
    img.close()
    assert no_temp_files(tmp_path) == []


@pytest.mark.parametrize("case,needles", [
    ("missing_scene", ["nope.toml"]),
    ("invalid_field", ["camera.fov_deg", "200"]),
    ("unknown_field", ["camera.zoom"]),
    ("missing_heightmap", ["missing.r16", "not found"]),
    ("bad_generator", ["no_such_parameter"]),
    ("not_toml", ["not valid TOML"]),
])
def test_bad_scene_is_one_line_and_writes_nothing(tmp_path, case, needles):
    out = tmp_path / "out.png"
    if case == "missing_scene":
        scene = tmp_path / "nope.toml"
    elif case == "invalid_field":
        scene = write_scene(tmp_path, fov=200.0)
    elif case == "unknown_field":
        scene = write_scene(tmp_path)
        scene.write_text(scene.read_text().replace("fov_deg = 60.0", "fov_deg = 60.0\nzoom = 2"))
    elif case == "missing_heightmap":
        scene = write_scene(tmp_path)
        scene.write_text(scene.read_text().replace("cell_size_m = 2.0",
                                                   'cell_size_m = 2.0\npath = "missing.r16"'))
    elif case == "bad_generator":
        scene = write_scene(tmp_path)
        scene.write_text(scene.read_text().replace("relief_m = 12.0",
                                                   "relief_m = 12.0\nparams = { no_such_parameter = 1 }"))
    else:
        scene = tmp_path / "broken.toml"
        scene.write_text("schema_version = [1\n")
    proc = run_rtc("render", scene, "--out", out, "--save-blend", tmp_path / "s.blend", cwd=tmp_path)
    assert_one_line_error(proc, *needles)
    assert not out.exists() and not (tmp_path / "s.blend").exists()
    assert no_temp_files(tmp_path) == []


def test_bad_arguments_subprocess(tmp_path):
    scene = write_scene(tmp_path)
    proc = run_rtc("render", scene, "--out", tmp_path / "o.png", "--res", "wide", cwd=tmp_path)
    assert_one_line_error(proc, "--res", "wide")
    assert proc.returncode == 2
    proc = run_rtc("render", scene, "--out", tmp_path / "no_such_dir" / "o.png", cwd=tmp_path)
    assert_one_line_error(proc, "does not exist")


@pytest.mark.parametrize("case", ["invalid_field", "missing_heightmap"])
def test_failure_never_touches_existing_outputs(tmp_path, case):
    """Even with --overwrite, a run that fails (while loading the scene, or inside the build
    after bpy has started) leaves the existing PNG and .blend byte for byte and unmodified."""
    if case == "invalid_field":
        scene = write_scene(tmp_path, fov=200.0)
        needles = ["camera.fov_deg"]
    else:
        scene = write_scene(tmp_path)
        scene.write_text(scene.read_text().replace("cell_size_m = 2.0",
                                                   'cell_size_m = 2.0\npath = "missing.r16"'))
        needles = ["missing.r16"]
    out, blend = tmp_path / "out.png", tmp_path / "s.blend"
    out.write_bytes(b"an earlier render")
    blend.write_bytes(b"an earlier blend")
    before = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in (out, blend)}
    listing = sorted(os.listdir(tmp_path))
    proc = run_rtc("render", scene, "--out", out, "--save-blend", blend, "--overwrite",
                   cwd=tmp_path)
    assert_one_line_error(proc, *needles)
    assert {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in (out, blend)} == before
    assert sorted(os.listdir(tmp_path)) == listing          # no temp files, nothing new


@pytest.mark.render
@pytest.mark.parametrize("existing", [False, True], ids=["new output", "existing output"])
def test_interrupted_render_leaves_nothing(tmp_path, existing):
    """SIGINT after the first progress line: exit at once with one line, no PNG (or the
    earlier PNG untouched, even with --overwrite) and no temporary file."""
    scene = write_scene(tmp_path, width=96, height=72, samples=200000)
    out = tmp_path / "out.png"
    extra = []
    if existing:
        out.write_bytes(b"an earlier render")
        before = (out.read_bytes(), out.stat().st_mtime_ns)
        extra = ["--overwrite"]
    listing = sorted(os.listdir(tmp_path))
    proc = subprocess.Popen([sys.executable, str(RTC), "render", str(scene), "--out", str(out),
                             *extra],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        for line in proc.stdout:                      # wait until Cycles is sampling
            if line.startswith("rtc: rendering:"):
                break
            assert time.monotonic() < deadline
        time.sleep(0.5)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=30)
        waited = time.monotonic() - t0
        err = proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert code == cli_args.EXIT_INTERRUPTED, err
    assert waited < 10                                 # at once, not after 200000 samples
    assert len(error_lines(err)) == 1 and "interrupted" in err and "Traceback" not in err
    if existing:
        assert (out.read_bytes(), out.stat().st_mtime_ns) == before
    else:
        assert not out.exists()
    assert no_temp_files(tmp_path) == []
    assert sorted(os.listdir(tmp_path)) == listing          # nothing half-written anywhere


def test_rtc_py_bootstrap_outside_the_repo(tmp_path):
    """rtc.py finds its package from any working directory (no install, no sys.path)."""
    proc = run_rtc("render", "--help", cwd=tmp_path)
    assert proc.returncode == 0 and "SCENE.toml" in proc.stdout, proc.stderr
    env = dict(os.environ)
    assert "rtc_terrain" not in env.get("PYTHONPATH", "")


def test_rtc_py_blender_style_argv(monkeypatch, capsys):
    """Inside Blender the command's arguments follow ``--``; the loaded package is reused."""
    import runpy

    monkeypatch.setattr(sys, "argv", ["/opt/blender/blender", "--background", "--python", str(RTC),
                                      "--", "render", "--help"])
    with pytest.raises(SystemExit) as exc:
        runpy.run_path(str(RTC), run_name="__main__")
    assert exc.value.code == 0
    assert "SCENE.toml" in capsys.readouterr().out
    monkeypatch.setattr(sys, "argv", ["/opt/blender/blender", "--background", "--python", str(RTC),
                                      "--", "render"])
    with pytest.raises(SystemExit) as exc:
        runpy.run_path(str(RTC), run_name="__main__")
    assert exc.value.code == cli_args.EXIT_USAGE
    assert capsys.readouterr().err.startswith("rtc: error: ")


@pytest.mark.render
def test_render_heightmap_file_relative_to_the_scene(tmp_path):
    import numpy as np

    oiio = pytest.importorskip("OpenImageIO")
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    r, c = np.meshgrid(np.arange(17), np.arange(17), indexing="ij")
    (4000 + 300 * r + 100 * c).astype("<u2").tofile(scenes / "hm.r16")
    scene = write_scene(scenes, width=32, height=24, samples=1)
    text = scene.read_text().replace("[terrain.generator]", "[unused.generator]")
    text = text.replace("cell_size_m = 2.0", 'cell_size_m = 2.0\npath = "hm.r16"')
    text = text.split("[unused.generator]")[0] + "[camera]" + text.split("[camera]")[1]
    scene.write_text(text)
    out = tmp_path / "o.png"
    proc = run_rtc("render", pathlib.Path("scenes") / "scene.toml", "--out", "o.png", cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "terrain 17×17 at 2 m" in proc.stdout
    img = oiio.ImageInput.open(str(out))
    assert (img.spec().width, img.spec().height) == (32, 24)
    img.close()

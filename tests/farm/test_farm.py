"""The render farm on a real LocalCluster of 2 worker processes (tiny renders: 48×32, 2 samples).

* a 4-frame animation along a camera path (frame 1 equals ``rtc render`` of the
  scene with the camera at the first key; a re-run renders nothing);
* a 2×2 tiled still, stitched, equal to a single render of the same size
  (same seed, same samples, denoising off) — max and RMS difference measured;
* a 2×2 sweep with its contact sheet;
* a worker killed with SIGKILL mid-task: the job still completes, every frame
  equal to the undisturbed run's, the orphaned render abandoned;
* the ``rtc farm`` command itself (``--scheduler`` and a local ``--workers``).
"""

from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from rtc_terrain.farm import jobs, runner, tasks
from rtc_terrain.farm.camera_path import camera_path_from_dict

distributed = pytest.importorskip("distributed")
oiio = pytest.importorskip("OpenImageIO")
psutil = pytest.importorskip("psutil")

pytestmark = pytest.mark.render

ROOT = pathlib.Path(__file__).resolve().parents[2]
RTC = ROOT / "rtc.py"

SCENE = """\
schema_version = 1
name = "farm test"

[terrain]
cell_size_m = 4.0
subdivision_viewport = 0
subdivision_render = 0

[terrain.generator]
kind = "perlin"
width = 17
height = 17
seed = 4
relief_m = 12.0

[camera]
x_m = {x}
y_m = {y}
height_above_terrain_m = 15.0
heading_deg = {heading}
pitch_deg = -20.0
fov_deg = 60.0

[sun]
elevation_deg = 35.0

[image]
width = 48
height = 32
samples = 2
seed = 3
denoise = false

[[layers]]
name = "Base"
colours = ["#4e4f31", "#543a37", "#373933", "#6d6a45"]
colour_noise = {{ frequency = 0.1, amplitude = 1.0, octaves = 3, persistence = 0.5 }}

[[layers]]
name = "Snow"
colours = ["#ffffff", "#f0f0f0", "#e0e0e0", "#fafafa"]
[layers.conditions]
use_min_height = true
min_height = 8.0
"""

PATH_TOML = """\
interpolation = "spline"
[[keys]]
frame = 1
x_m = -10.0
y_m = -40.0
heading_deg = 10.0
[[keys]]
frame = 4
x_m = 10.0
y_m = -30.0
heading_deg = -15.0
height_above_terrain_m = 22.0
"""


def pixels(path):
    buf = oiio.ImageBuf(str(path))
    assert not buf.has_error, buf.geterror()
    return buf.get_pixels(oiio.FLOAT), buf.spec()


def no_temp_files(folder):
    return [str(p) for p in pathlib.Path(folder).rglob("*") if ".rtc-tmp" in p.name]


def log_entries(out_dir):
    p = pathlib.Path(out_dir) / "farm-log.jsonl"
    return [json.loads(ln) for ln in p.read_text().splitlines()] if p.exists() else []


@pytest.fixture(scope="module")
def cluster():
    import logging

    cl = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0", silence_logs=logging.CRITICAL)
    client = distributed.Client(cl)
    client.wait_for_workers(2, timeout=60)
    yield cl, client
    client.close()
    cl.close()


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("farm")
    (d / "scene.toml").write_text(SCENE.format(x=0.0, y=-40.0, heading=0.0))
    (d / "path.toml").write_text(PATH_TOML)
    return d


def frames_job(work, out):
    base = jobs.load_base(work / "scene.toml")
    path = camera_path_from_dict(__import__("tomllib").loads(PATH_TOML),
                                 jobs.effective_scene(base, ()).camera)
    return jobs.plan_frames(base, out, [1, 2, 3, 4], path)


@pytest.fixture(scope="module")
def animation(cluster, work):
    _, client = cluster
    job = frames_job(work, work / "anim")
    lines = []
    summary = runner.run_job(job, client, render_threads=1, echo=lines.append)
    return job, summary, lines


def test_animation_four_frames(animation, cluster, work):
    job, summary, lines = animation
    assert summary.ok, summary
    assert (summary.rendered, summary.skipped, summary.failed) == (4, 0, [])
    imgs = []
    for t in job.tasks:
        px, spec = pixels(t.out)
        assert (spec.width, spec.height, spec.nchannels, spec.format) == (48, 32, 3, oiio.UINT8)
        assert tasks.is_complete(t.out, t.key)
        imgs.append(px)
    for a, b in zip(imgs, imgs[1:]):
        assert np.abs(a - b).mean() > 1e-3           # the camera moves between frames
    assert any(ln.startswith("rtc: farm: 4/4 tasks (4 rendered, 0 skipped, 0 failed)")
               for ln in lines), lines
    assert all(e["status"] == "rendered" for e in log_entries(job.out_dir))
    assert no_temp_files(job.out_dir) == []
    # the manifest lists the tasks
    manifest = json.loads((pathlib.Path(job.out_dir) / "job.json").read_text())
    assert [t["name"] for t in manifest["tasks"]] == [t.name for t in job.tasks]

    # a re-run submits nothing
    _, client = cluster
    again = runner.run_job(frames_job(work, work / "anim"), client, echo=lambda s: None)
    assert (again.rendered, again.skipped) == (0, 4)


def test_frame_one_equals_rtc_render_at_the_first_key(animation, work):
    job, _, _ = animation
    scene = work / "key1.toml"
    scene.write_text(SCENE.format(x=-10.0, y=-40.0, heading=10.0))
    out = work / "key1.png"
    proc = subprocess.run([sys.executable, str(RTC), "render", str(scene), "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    a, _ = pixels(out)
    b, _ = pixels(job.tasks[0].out)
    assert np.array_equal(a, b)


def test_tiled_still_equals_single_render(cluster, work, capsys):
    _, client = cluster
    base = jobs.load_base(work / "scene.toml")
    tiled = jobs.plan_tiles(base, work / "tiled", 2, 2, fmt="exr")
    single = jobs.plan_tiles(base, work / "single", 1, 1, fmt="exr")
    s1 = runner.run_job(tiled, client, render_threads=1, echo=lambda s: None)
    s2 = runner.run_job(single, client, render_threads=1, echo=lambda s: None)
    assert s1.ok and s2.ok and s1.final_status == "written", (s1, s2)
    for t in tiled.tasks:
        _, spec = pixels(t.out)
        x0, y0, x1, y1 = t.border
        assert (spec.width, spec.height) == (x1 - x0, y1 - y0)
    a, spec = pixels(tiled.final)
    b, _ = pixels(single.final)
    assert (spec.width, spec.height, spec.format) == (48, 32, oiio.FLOAT)
    diff = a.astype(np.float64) - b.astype(np.float64)
    max_abs, rms = float(np.abs(diff).max()), float(np.sqrt(np.mean(diff ** 2)))
    with capsys.disabled():
        print(f"\n  tiled 2x2 vs single 48x32 EXR: max |diff| {max_abs:.3g}, RMS {rms:.3g} "
              f"(image mean {b.mean():.3f})")
    # Cycles samples each pixel from the seed and its position: a border render is the
    # same computation, so the stitched still is the single render (float rounding only)
    assert max_abs <= 1e-6 and rms <= 1e-7
    assert b.std() > 0.01                               # not a blank image
    # the stitched still is complete: a re-run stitches nothing
    s3 = runner.run_job(jobs.plan_tiles(base, work / "tiled", 2, 2, fmt="exr"), client,
                        echo=lambda s: None)
    assert s3.final_status == "complete already" and s3.rendered == 0


def test_sweep_two_by_two_with_contact_sheet(cluster, work):
    _, client = cluster
    base = jobs.load_base(work / "scene.toml")
    job = jobs.plan_sweep(base, work / "sweep", [("image.seed", [1, 2]),
                                                 ("sun.elevation_deg", [15, 70])])
    s = runner.run_job(job, client, render_threads=1, echo=lambda s: None)
    assert s.ok and (s.rendered, s.final_status) == (4, "written"), s
    px = [pixels(t.out)[0] for t in job.tasks]
    # sun elevation changes the lighting much more than the seed changes the noise
    seed_diff = np.abs(px[0] - px[2]).mean()
    sun_diff = np.abs(px[0] - px[1]).mean()
    assert 0 < seed_diff < sun_diff
    manifest = json.loads((work / "sweep" / "sweep.json").read_text())
    assert [r["values"] for r in manifest["renders"]] == [
        {"image.seed": 1, "sun.elevation_deg": 15}, {"image.seed": 1, "sun.elevation_deg": 70},
        {"image.seed": 2, "sun.elevation_deg": 15}, {"image.seed": 2, "sun.elevation_deg": 70}]
    sheet, spec = pixels(job.final)
    done = tasks.read_done(job.final)
    cw, ch = done["cell"]
    assert (done["cols"], done["rows"]) == (2, 2)
    assert (spec.width, spec.height) == (2 * cw, 2 * ch)
    # each cell holds its render (centred at the top) and a label below
    for i, img in enumerate(px):
        r, c = divmod(i, 2)
        x = c * cw + (cw - 48) // 2
        y = r * ch + 6
        assert np.abs(sheet[y:y + 32, x:x + 48] - img).max() <= 1 / 255 + 1e-6
        assert (sheet[y + 38:(r + 1) * ch, c * cw:(c + 1) * cw] > 0.8).any()


def test_worker_killed_mid_job_loses_only_its_task(animation, cluster, work):
    cl, client = cluster
    ref_job, _, _ = animation
    job = frames_job(work, work / "anim_killed")
    killed = {}

    def killer(client_, futures):
        def run():
            pids = set(client_.run(os.getpid).values())
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not killed:
                for pid in pids:
                    try:
                        kids = [k for k in psutil.Process(pid).children()
                                if "farm-render" in " ".join(k.cmdline())]
                    except psutil.Error:
                        continue
                    if kids:
                        time.sleep(0.5)                 # mid-task: starting Blender
                        killed.update(worker=pid, render=kids[0].pid)
                        os.kill(pid, signal.SIGKILL)
                        return
                time.sleep(0.02)

        threading.Thread(target=run, daemon=True).start()

    summary = runner.run_job(job, client, render_threads=1, echo=lambda s: None,
                             on_submitted=killer)
    assert killed, "no render process was seen"
    assert summary.ok and (summary.rendered, summary.failed) == (4, []), summary
    for t, ref in zip(job.tasks, ref_job.tasks):
        assert tasks.is_complete(t.out, t.key)
        assert np.array_equal(pixels(t.out)[0], pixels(ref.out)[0]), t.name
    # the dead worker's render noticed and gave up (no orphan finishing behind Dask's back)
    deadline = time.monotonic() + 15
    while psutil.pid_exists(killed["render"]) and time.monotonic() < deadline:
        try:
            if psutil.Process(killed["render"]).status() == psutil.STATUS_ZOMBIE:
                break
        except psutil.Error:
            break
        time.sleep(0.1)
    assert not psutil.pid_exists(killed["render"]) or \
        psutil.Process(killed["render"]).status() == psutil.STATUS_ZOMBIE
    entries = log_entries(job.out_dir)
    rendered = [e["task"] for e in entries if e["status"] == "rendered"]
    assert sorted(rendered) == [t.name for t in job.tasks]     # each frame rendered once
    assert [e for e in entries if e["status"] == "abandoned"]
    assert no_temp_files(job.out_dir) == []
    client.wait_for_workers(2, timeout=60)                      # the nanny restarted it


def test_cli_scheduler_rerun_and_local_workers(cluster, work):
    cl, _ = cluster
    out = work / "cli"
    cmd = [sys.executable, str(RTC), "farm", str(work / "scene.toml"), "--frames", "1-2",
           "--camera-path", str(work / "path.toml"), "--out", str(out),
           "--scheduler", cl.scheduler_address, "--render-threads", "1"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[-1].startswith("rtc: farm: summary: 2 tasks in ") and \
        lines[-1].endswith(": 2 rendered, 0 skipped, 0 failed"), lines
    assert any(ln.startswith("rtc: farm: 2/2 tasks") and ln.endswith("ETA 0:00") for ln in lines)
    assert sorted(p.name for p in (out / "frames").iterdir() if not p.name.startswith(".")) == [
        "frame_0001.png", "frame_0002.png"]
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert again.stdout.splitlines()[-1].endswith(": 0 rendered, 2 skipped, 0 failed")
    assert "submitting" not in again.stdout                     # nothing left: no cluster used
    # a local cluster of its own, a 16-bit tiled still
    tiles = [sys.executable, str(RTC), "farm", str(work / "scene.toml"), "--tiles", "2x1",
             "--res", "24x16", "--out", str(work / "cli_tiles"), "--workers", "1"]
    proc = subprocess.run(tiles, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "starting a local cluster: 1 worker process" in proc.stdout
    _, spec = pixels(work / "cli_tiles" / "still.png")
    assert (spec.width, spec.height, spec.format) == (24, 16, oiio.UINT16)


def test_cli_reports_failed_tasks_in_one_line(cluster, work):
    cl, _ = cluster
    scene = work / "broken.toml"
    scene.write_text(SCENE.format(x=0.0, y=-40.0, heading=0.0))
    out = work / "broken"
    # plan against the good scene, then break the file: every task refuses to run
    base = jobs.load_base(scene)
    job = jobs.plan_tiles(base, out, 1, 1, fmt="png8")
    scene.write_text(SCENE.format(x=5.0, y=-40.0, heading=0.0))
    _, client = cluster
    summary = runner.run_job(job, client, retries=0, echo=lambda s: None)
    assert summary.rendered == 0 and len(summary.failed) == 1
    name, reason = summary.failed[0]
    assert name == "tile_r0_c0" and "changed after the job was planned" in reason, reason
    assert summary.final_status.startswith("not stitched")
    assert not (out / "still.png").exists() and no_temp_files(out) == []


def test_cli_failure_is_one_line_on_stderr(cluster, work):
    cl, _ = cluster
    out = work / "cli_fail"
    proc = subprocess.run([sys.executable, str(RTC), "farm", str(work / "scene.toml"),
                           "--sweep", "image.seed=1,2", "--out", str(out), "--scheduler",
                           cl.scheduler_address, "--python", "/bin/false", "--retries", "0"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith(
        "rtc: error: farm: 2 of 2 tasks failed (first: sweep_00"), proc.stderr
    assert "exited with status 1" in proc.stderr
    assert proc.stdout.splitlines()[-1].endswith(
        ": 0 rendered, 0 skipped, 2 failed; contact_sheet.png: not made (every render failed)")

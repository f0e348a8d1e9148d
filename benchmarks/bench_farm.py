"""Render farm: speed-up with 1 vs 2 Dask workers, and the overhead per task.

A small scene (17² terrain, default 96×64 px, 8 samples), every render
forced (nothing skipped). Two parts:

1. **Overhead per task, paired.** For each frame (default 8, twice over)
   the same render is run three ways back to back: in this process with
   bpy imported once (``render_task.render_payload``), as a plain
   ``python rtc.py farm-render PAYLOAD`` subprocess, and as a Dask task on a
   warm 1-worker LocalCluster (``client.submit(subprocess.run, …)``, what
   ``runner.run_job`` submits). The medians of the paired differences are
   Dask's overhead per task (scheduling, transfers, the worker's thread)
   and the cost of isolating each render in its own process (Python and
   Blender start-up, scene build). Pairing cancels most of the load that
   other work on a shared machine adds.
2. **Speed-up.** The whole job of N frames: a plain subprocess loop, then
   ``runner.run_job`` on a warm LocalCluster of 1 worker (Cycles on all
   cores) and of 2 workers (one render thread each), round-robin over the
   three, median of ``--repeats`` (default 3). Cluster start-up is timed
   separately.

Printed: the medians and ratios. On a 2-core machine shared with other work
the whole-job numbers are noisy (the load average is printed); the paired
per-task numbers are the steadier ones.

Run: .venv/bin/python benchmarks/bench_farm.py [--frames 8] [--repeats 3] [--res 96x64]
"""

from __future__ import annotations

import argparse
import logging
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _common import load_package, machine  # noqa: E402

load_package()

from rtc_terrain.farm import jobs, runner, tasks  # noqa: E402
from rtc_terrain.farm.camera_path import camera_path_from_dict  # noqa: E402

SCENE = """\
schema_version = 1
name = "farm benchmark"

[terrain]
cell_size_m = 4.0
subdivision_viewport = 0
subdivision_render = 1

[terrain.generator]
kind = "perlin"
width = 17
height = 17
seed = 4
relief_m = 12.0

[camera]
x_m = 0.0
y_m = -40.0
height_above_terrain_m = 15.0
pitch_deg = -20.0

[image]
width = {w}
height = {h}
samples = {samples}
denoise = false

[[layers]]
name = "Base"
colours = ["#4e4f31", "#543a37", "#373933", "#6d6a45"]
colour_noise = {{ frequency = 0.1, amplitude = 1.0, octaves = 3, persistence = 0.5 }}
"""


def _plan(folder: pathlib.Path, frames: int, out: str):
    base = jobs.load_base(folder / "scene.toml")
    path = camera_path_from_dict({"keys": [
        {"frame": 1, "x_m": -10.0, "y_m": -40.0, "heading_deg": 10.0},
        {"frame": frames, "x_m": 10.0, "y_m": -30.0, "heading_deg": -10.0}]},
        jobs.effective_scene(base, ()).camera)
    return jobs.plan_frames(base, folder / out, list(range(1, frames + 1)), path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--res", default="96x64")
    ap.add_argument("--samples", type=int, default=8)
    args = ap.parse_args(argv)
    logging.getLogger("distributed").setLevel(logging.CRITICAL)   # no INFO lines at close
    w, h = (int(v) for v in args.res.lower().split("x"))
    cores = os.cpu_count() or 1
    n = args.frames
    print(f"machine: {machine()}")
    print(f"job: {n} frames, {w}×{h} px, {args.samples} samples, 17² terrain")

    from distributed import Client, LocalCluster

    from rtc_terrain.farm.render_task import render_payload

    def quiet_inproc(payload):
        saved = os.dup(1)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        try:
            render_payload(payload)
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)
            os.close(devnull)

    def command(job, t, threads):
        return tasks.command(runner.task_payload(job, t, threads=threads, force=True),
                             sys.executable, runner.default_rtc())

    def start(workers):
        t = time.perf_counter()
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.CRITICAL)
        client = Client(cluster)
        client.wait_for_workers(workers)
        return cluster, client, time.perf_counter() - t

    with tempfile.TemporaryDirectory(prefix="rtc-bench-farm-") as tmp:
        folder = pathlib.Path(tmp)
        (folder / "scene.toml").write_text(SCENE.format(w=w, h=h, samples=args.samples))
        clusters = {k: start(k) for k in (1, 2)}

        # ---- 1. paired per-task overhead ------------------------------------------
        job = _plan(folder, n, "paired")
        quiet_inproc(runner.task_payload(job, job.tasks[0], force=True))   # bpy import: untimed
        _, client1, _ = clusters[1]
        client1.submit(subprocess.run, command(job, job.tasks[0], cores), check=True,
                       capture_output=True, pure=False).result()          # warm the worker
        inproc, direct, dask1 = [], [], []
        for t in job.tasks * 2:
            t0 = time.perf_counter()
            quiet_inproc(runner.task_payload(job, t, threads=cores, force=True))
            inproc.append(time.perf_counter() - t0)
            cmd = command(job, t, cores)
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            direct.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            client1.submit(subprocess.run, cmd, check=True, capture_output=True,
                           pure=False).result()
            dask1.append(time.perf_counter() - t0)
        med = statistics.median
        print(f"\n1. one render, three ways ({len(inproc)} paired runs, medians)")
        print(f"   in-process (bpy loaded once)  {med(inproc):6.2f} s")
        print(f"   subprocess rtc.py farm-render {med(direct):6.2f} s")
        print(f"   Dask task (1 warm worker)     {med(dask1):6.2f} s")
        iso = med([b - a for a, b in zip(inproc, direct)])
        ovh = med([b - a for a, b in zip(direct, dask1)])
        print(f"   process isolation per task (subprocess − in-process): {iso:+.2f} s "
              f"({med(direct) / med(inproc):.1f}× the in-process render)")
        print(f"   Dask overhead per task (Dask − subprocess):           {ovh * 1e3:+.0f} ms "
              f"({ovh / med(direct) * 100:+.1f} %)")

        # ---- 2. whole job: speed-up ------------------------------------------------
        results = {"subprocess loop": [], "Dask, 1 worker": [], "Dask, 2 workers": []}

        def loop(job):
            for t in job.tasks:
                subprocess.run(command(job, t, 0), check=True, capture_output=True)

        def farm(workers):
            def run(job):
                s = runner.run_job(job, clusters[workers][1], force=True,
                                   render_threads=max(1, cores // workers), echo=lambda line: None)
                assert s.rendered == n and not s.failed, s
            return run

        configs = [("subprocess loop", loop), ("Dask, 1 worker", farm(1)),
                   ("Dask, 2 workers", farm(2))]
        print(f"\n2. the whole job of {n} frames, round-robin, median of {args.repeats}")
        for r in range(args.repeats):
            for k, (name, fn) in enumerate(configs):
                job = _plan(folder, n, f"job{k}")
                t0 = time.perf_counter()
                fn(job)
                results[name].append(time.perf_counter() - t0)
            print(f"   repeat {r + 1}: " + ", ".join(f"{k} {v[-1]:.1f} s"
                                                   for k, v in results.items()), flush=True)
        logging.disable(logging.CRITICAL)        # LocalCluster.close logs at INFO
        for _, client, _ in clusters.values():
            client.close()
        for cluster, _, _ in clusters.values():
            cluster.close()
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")

    m = {k: med(v) for k, v in results.items()}
    for k, v in m.items():
        threads = {"Dask, 1 worker": f" ({cores} render threads)",
                   "Dask, 2 workers": f" ({max(1, cores // 2)} render thread each)"}.get(k, "")
        print(f"   {k + threads:42s} {v:6.2f} s  ({v / n:.2f} s/frame)")
    print(f"   LocalCluster start-up (not included): 1 worker {clusters[1][2]:.2f} s, "
          f"2 workers {clusters[2][2]:.2f} s")
    d1, d2, lp = m["Dask, 1 worker"], m["Dask, 2 workers"], m["subprocess loop"]
    print(f"   speed-up 2 workers vs 1 worker:        {d1 / d2:.2f}×")
    print(f"   speed-up 2 workers vs subprocess loop: {lp / d2:.2f}×")
    print(f"   Dask, 1 worker vs subprocess loop:     {d1 / lp:.2f}× "
          f"({(d1 - lp) / n * 1e3:+.0f} ms per task)")
    print(f"   load average at the end: {load:.1f} on {cores} cores")


if __name__ == "__main__":
    main()

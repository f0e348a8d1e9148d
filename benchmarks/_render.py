"""In-process Cycles render sessions for the benchmarks (bpy).

A :class:`Session` builds one preset once (``build_scene`` at a reduced
resolution), then renders it again and again with changed samples, adaptive
sampling, denoising, seed or material, to 32-bit float EXR, and times **only**
``bpy.ops.render.render(write_still=True)``.

Settings every session applies (recorded in each study's JSON as ``settings``):

* timings are CPU seconds of the process (:data:`CLOCK`; all render threads),
  with the wall clock recorded beside them;
* Cycles **persistent data** on, so the scene (mesh, BVH) is synchronised once
  and later renders pay only for sampling and shading;
* after anything that makes Cycles synchronise again (a material switch, a
  mesh change) one untimed 1-sample render first (:meth:`Session.render`
  does it), so a timed render never includes the re-sync or the shader
  compilation;
* ``emission_sampling`` of every terrain material (``--emission-sampling``,
  default ``NONE``): the shipped material's per-layer ambient Emission makes
  Cycles treat every triangle as a mesh light (``AUTO``), and building that
  light tree over a 257²-sample terrain at subdivision 2 (1 M triangles) takes
  ~15–30 s of every re-sync on this machine against ~1–3 s with ``NONE``; the
  ambient term is a local emission, not a light. ``bench_samples.py`` measures
  the difference (``emission_sampling`` section of its JSON);
* optionally a cap on the render subdivision level (``subdivision_cap``), for
  the studies that switch materials many times (octaves, layering): shading
  cost per sample does not depend on it, re-sync time does.

Everything else is the preset as ``build_scene`` sets it up (view transform
Standard, one diffuse bounce, Blackman-Harris filter, seed 0, effects, …).
Extra materials (:meth:`Session.add_material`) get what ``build_scene`` gives
the terrain material: the ambient of the lighting (none under a physical sky)
and the depth-blend haze when the scene has it.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _common import ROOT, load_package  # noqa: E402

load_package()

import bpy  # noqa: E402

from rtc_terrain.node_groups.build import build_scene  # noqa: E402
from rtc_terrain.node_groups.material import build_terrain_material  # noqa: E402
from rtc_terrain.terrain_model import scene_io  # noqa: E402
from rtc_terrain.terrain_model.terrain import lighting_for, plan_for  # noqa: E402

SCENES = ROOT / "scenes"
#: The thesis's presets first (spec §7 order), then any other ``scenes/*.toml``.
_ORDER = ("ruapehu", "desert", "mountains", "antarctica", "mountains_ii", "default")
PRESETS = tuple([n for n in _ORDER if (SCENES / f"{n}.toml").is_file()]
                + sorted(p.stem for p in SCENES.glob("*.toml") if p.stem not in _ORDER))
#: Adaptive sampling "on": Blender's default noise threshold, min samples automatic.
ADAPTIVE_THRESHOLD = 0.01
#: The clock the studies report: "cpu" = CPU seconds of this process (every render
#: thread), which other users' load on a shared machine inflates far less than the
#: wall clock; "wall" = perf_counter. Both are recorded (``Session.last``).
CLOCK = os.environ.get("RTC_BENCH_CLOCK", "cpu")
#: Where sessions write their EXRs (``run_all.py`` sets it per run).
WORKDIR = pathlib.Path(os.environ.get("RTC_BENCH_WORKDIR", ROOT / "benchmarks" / "out" / "renders"))


def preset_path(name: str) -> pathlib.Path:
    return SCENES / f"{name}.toml"


def load_preset(name: str):
    return scene_io.load_scene(preset_path(name))


def preset_sha256(name: str) -> str:
    """Hash of the preset file (the presets change as the project grows: the JSON says which)."""
    return hashlib.sha256(preset_path(name).read_bytes()).hexdigest()


@contextlib.contextmanager
def quiet():
    """Silence Blender's C-level stdout (the 'Fra:… | Saved: …' lines) for a block."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(devnull)
        os.close(saved)


class Session:
    """One built preset, rendered repeatedly (see the module docstring)."""

    def __init__(self, preset: str, resolution=(64, 40), *, spec=None, samples: int = 16,
                 emission_sampling: str = "NONE", subdivision_cap: int | None = None,
                 material_builder=None, workdir=None, clock: str = CLOCK):
        if clock not in ("cpu", "wall"):
            raise ValueError(f"clock {clock!r}")
        self.clock = clock
        self.last = {"wall": 0.0, "cpu": 0.0}
        self.preset = preset
        self.resolution = tuple(int(v) for v in resolution)
        self.emission_sampling = emission_sampling
        self.workdir = pathlib.Path(workdir or WORKDIR)
        self.workdir.mkdir(parents=True, exist_ok=True)
        with quiet():
            bpy.ops.wm.read_factory_settings(use_empty=True)
        self.spec = spec if spec is not None else load_preset(preset)
        if subdivision_cap is not None:
            t = self.spec.terrain
            t.subdivision_render = min(t.subdivision_render, int(subdivision_cap))
        c0, t0 = time.process_time(), time.perf_counter()
        self.result = build_scene(self.spec, samples=samples, resolution=self.resolution,
                                  material_builder=material_builder)
        self.build_wall = time.perf_counter() - t0
        self.build_cpu = time.process_time() - c0
        self.build_s = self.build_cpu if self.clock == "cpu" else self.build_wall
        self.scene = bpy.context.scene
        self.terrain = self.result.terrain
        self.heightmap = self.result.heightmap
        # as build_scene does: no ambient emission where a physical sky lights the terrain
        self.effects = getattr(self.result, "effects", None)
        if self.effects is not None and getattr(self.effects, "world_lights", False):
            self.ambient_rgb = (0.0, 0.0, 0.0)
        else:
            self.ambient_rgb = tuple(float(v) for v in lighting_for(self.spec).ambient)
        self.preset_sha256 = preset_sha256(preset) if preset_path(preset).is_file() else None
        self.materials = {"shipped": self.result.material}
        self._fix_material(self.result.material)
        self.current = self.result.material
        r = self.scene.render
        r.use_persistent_data = True
        fmt = r.image_settings
        fmt.file_format = "OPEN_EXR"
        fmt.color_depth = "32"
        fmt.color_mode = "RGB"
        fmt.exr_codec = "ZIP"
        self.dirty = True
        self.set(samples=samples, adaptive=False, denoise=False, seed=0)

    # -- settings ---------------------------------------------------------
    def _fix_material(self, mat):
        mat.cycles.emission_sampling = self.emission_sampling

    def set(self, *, samples=None, adaptive=None, denoise=None, seed=None):
        c = self.scene.cycles
        if samples is not None:
            c.samples = int(samples)
        if adaptive is not None:
            c.use_adaptive_sampling = bool(adaptive)
            c.adaptive_threshold = ADAPTIVE_THRESHOLD
            c.adaptive_min_samples = 0
        if denoise is not None:
            c.use_denoising = bool(denoise)
            if denoise:
                c.denoiser = "OPENIMAGEDENOISE"
                c.denoising_input_passes = "RGB_ALBEDO_NORMAL"
                c.denoising_prefilter = "ACCURATE"
                c.denoising_quality = "HIGH"
                c.denoising_use_gpu = False
        if seed is not None:
            c.seed = int(seed)

    def config(self) -> dict:
        c = self.scene.cycles
        return {"samples": c.samples, "adaptive": c.use_adaptive_sampling,
                "denoise": c.use_denoising, "seed": c.seed}

    # -- materials --------------------------------------------------------
    def plan(self, **quality):
        return plan_for(self.spec, self.heightmap, **quality)

    def add_material(self, key: str, plan=None, builder=None, shading: str = "lit"):
        """Build a material (``builder``, default the shipped one) named after ``key``."""
        builder = builder or build_terrain_material
        plan = plan if plan is not None else self.result.plan
        mat = builder(plan, name=f"RTC Bench {self.preset} {key}", ambient_rgb=self.ambient_rgb,
                      shading=shading)
        mat.use_fake_user = True          # survives purges while not assigned
        haze = getattr(self.effects, "haze", None)
        if haze is not None and getattr(haze, "method", None) == "depth":
            from rtc_terrain.node_groups import effects as _effects   # as build_scene does

            _effects.add_haze_blend(mat, haze)
        self._fix_material(mat)
        self.materials[key] = mat
        return mat

    def use(self, key: str) -> None:
        """Assign material ``key`` to the terrain (the next render re-syncs, untimed)."""
        mat = self.materials[key]
        if self.terrain.material_slots[0].material is not mat:
            self.terrain.material_slots[0].material = mat
            self.current = mat
            self.dirty = True

    # -- rendering --------------------------------------------------------
    def _render(self, path) -> float:
        self.scene.render.filepath = str(path)
        c0, t0 = time.process_time(), time.perf_counter()
        with quiet():
            status = bpy.ops.render.render(write_still=True)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        if "FINISHED" not in status:
            raise RuntimeError(f"render did not finish: {status}")
        self.last = {"wall": wall, "cpu": cpu}
        return self.last[self.clock]

    def warm_up(self) -> float:
        """One untimed-for-results 1-sample render (sync, BVH, shader compile); its seconds."""
        c = self.scene.cycles
        keep = (c.samples, c.use_denoising, c.use_adaptive_sampling)
        c.samples, c.use_denoising, c.use_adaptive_sampling = 1, False, False
        try:
            return self._render(self.workdir / f"_warm_{self.preset}.exr")
        finally:
            c.samples, c.use_denoising, c.use_adaptive_sampling = keep
            self.dirty = False

    def render(self, name: str) -> tuple[pathlib.Path, float]:
        """Render to ``workdir/<preset>_<name>.exr``; (path, seconds of the render alone).

        Seconds on the session's clock; ``self.last`` holds both clocks.
        """
        if self.dirty:
            self.warm_up()
        path = self.workdir / f"{self.preset}_{name}.exr"
        return path, self._render(path)


def median(values):
    v = sorted(values)
    n = len(v)
    return v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])

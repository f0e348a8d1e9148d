"""The probe renders of a built scene (``terrain_model.quality_probe``): time and noise of
this scene at its resolution on this machine, then the render settings a target asks for.

Each probe render goes through ``render_file.render_to_file`` into a temporary folder
(8-bit sRGB PNG, read back through ``bpy.data.images``); the scene's Cycles settings are
put back afterwards.
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
import tempfile
import time
from dataclasses import dataclass

import numpy as np

from ..terrain_model.errors import RTCError
from ..terrain_model.quality_probe import (PROBE_SAMPLES, Calibration, calibrate, denoiser_fit,
                                           eevee_fit, rmse, setting_for_budget, setting_for_error)
from .engines import EEVEE_SAMPLES, eevee_identifier, gpu_devices, use_engine
from .render_file import read_pixels, render_to_file
from .scene_setup import denoiser_available, use_denoiser

__all__ = ["probe", "unbiased_settings", "apply_setting", "read_png", "QualityChoice",
           "choose_samples"]


def read_png(path) -> np.ndarray:
    """An 8-bit PNG's RGB as float32 (h, w, 3) in 0..1 (the stored sRGB values)."""
    return read_pixels(path)[..., :3]


def apply_setting(scene, samples: int, denoise: bool = False) -> None:
    """``samples`` with adaptive sampling off and the denoiser on or off (what the probe
    predicts)."""
    c = scene.cycles
    c.samples = int(samples)
    c.use_adaptive_sampling = False
    use_denoiser(c, denoise)


def unbiased_settings(scene, samples: int) -> None:
    """``samples`` with adaptive sampling and the denoiser off."""
    apply_setting(scene, samples, False)


def _probe_eevee(scene, folder, mean, cal, samples):
    """One EEVEE render at the scene's size after a quarter-size warm-up (which compiles
    the shaders): its fit against the plain N2 mean. The engine and size are restored."""
    r = scene.render
    saved = (r.engine, r.resolution_percentage)
    try:
        use_engine(scene, "eevee", EEVEE_SAMPLES)
        r.resolution_percentage = 25
        render_to_file(scene, pathlib.Path(folder) / "eevee_warm.png", overwrite=True,
                       file_format="PNG")
        r.resolution_percentage = 100
        out = pathlib.Path(folder) / "eevee.png"
        t0 = time.monotonic()
        render_to_file(scene, out, overwrite=True, file_format="PNG")
        secs = time.monotonic() - t0
        img = read_png(out)
    finally:
        r.engine, r.resolution_percentage = saved
    return eevee_fit(cal, EEVEE_SAMPLES, secs, rmse(img, mean), samples=samples)


def probe(scene, samples=PROBE_SAMPLES, seed: int | None = None, *,
          denoise: bool = False, eevee: bool = False) -> Calibration:
    """Render ``scene`` at N1 and N2 samples with two seeds each (and, with ``denoise`` and
    OpenImageDenoise in this build, denoised at N1 and N2 with two more seeds; with
    ``eevee``, once in EEVEE); the calibration. The scene's samples, seed, adaptive
    sampling, denoiser and engine are restored. An EEVEE that cannot render here leaves
    ``eevee`` None and says why in ``eevee_note``."""
    c = scene.cycles
    saved = (c.samples, c.seed, c.use_adaptive_sampling, c.use_denoising)
    base = c.seed if seed is None else int(seed)
    n1, n2 = samples
    plan = [(n2, base + 1, False), (n1, base + 2, False), (n1, base + 3, False),
            (n2, base + 4, False)]
    if denoise and denoiser_available(c):
        plan += [(n2, base + 5, True), (n1, base + 6, True)]
    t_start = time.monotonic()
    ev, note = None, None
    try:
        with tempfile.TemporaryDirectory(prefix="rtc-probe-") as folder:
            times, images = [], []
            # N2 first: it warms Cycles up (kernels, caches); the later renders are timed
            for k, (n, s, den) in enumerate(plan):
                apply_setting(scene, n, den)
                c.seed = s
                out = pathlib.Path(folder) / f"probe_{k}.png"
                t0 = time.monotonic()
                render_to_file(scene, out, overwrite=True, file_format="PNG")
                times.append(time.monotonic() - t0)
                images.append(read_png(out))
            mean = (images[0].astype(np.float64) + images[3]) / 2.0
            cal = calibrate(times[2], times[3], rmse(images[1], images[2]),
                            rmse(images[0], images[3]), samples=samples)
            if eevee:
                if eevee_identifier() is None:
                    note = "this Blender has no EEVEE"
                elif not (gpu_devices() or os.environ.get("RTC_EEVEE_PROBE") == "1"):
                    note = ("no GPU here (Cycles finds no OptiX/CUDA/HIP/Metal/oneAPI device), "
                            "so EEVEE would run through software OpenGL, many minutes a render; "
                            "not probed (RTC_EEVEE_PROBE=1 probes it anyway; --engine eevee "
                            "renders with it)")
                else:
                    try:
                        ev = _probe_eevee(scene, folder, mean, cal, samples)
                    except (RTCError, RuntimeError) as err:
                        note = f"EEVEE could not render here ({err})"
    finally:
        c.samples, c.seed, c.use_adaptive_sampling = saved[:3]
        c.use_denoising = saved[3]
    fit = None
    if len(plan) > 4:
        fit = denoiser_fit(cal, (times[5], times[4]),
                           (rmse(images[5], mean), rmse(images[4], mean)), samples=samples)
    return dataclasses.replace(cal, denoiser=fit, eevee=ev, eevee_note=note or "",
                               probe_s=time.monotonic() - t_start)


@dataclass(frozen=True)
class QualityChoice:
    """What a target chose: the engine, samples, denoiser, their predicted time and error."""

    calibration: Calibration
    samples: int
    seconds: float
    error: float
    octaves: str = "full"
    """The scene's ``image.octaves`` (the probe renders the material as built)."""
    denoise: bool = False
    engine: str = "cycles"

    def describe(self) -> str:
        cal = self.calibration
        octaves = ("full octaves" if self.octaves == "full" else
                   ("octaves capped at the pixel footprint" if self.octaves == "footprint" else
                    "octaves capped at the pixel footprint, fewer beyond the near/far split")
                   + " (means kept; the error is the capped picture's sampling noise)")
        den, ev = cal.denoiser, cal.eevee
        probed = ("" if den is None else
                  f"; denoised {den.samples[0]}/{den.samples[1]} samples: error "
                  f"{den.errors[0]:.4f}/{den.errors[1]:.4f}, +{den.cost_s:.2f} s")
        if ev is not None:
            probed += f"; EEVEE {ev.samples} samples: {ev.seconds:.1f} s, error {ev.error:.4f}"
        elif cal.eevee_note:
            probed += f"; EEVEE not measured: {cal.eevee_note}"
        if self.engine == "eevee":
            setting = f"EEVEE, {self.samples} samples"
        else:
            denoiser = ("denoiser on (OpenImageDenoise, albedo + normal)" if self.denoise
                        else "denoiser off")
            setting = f"{self.samples} samples, adaptive sampling off, {denoiser}"
        return (f"probe {cal.probe_s:.1f} s (set-up {cal.setup_s:.2f} s, "
                f"{cal.per_sample_s * 1e3:.1f} ms a sample, 1-sample error {cal.sigma1:.3f}; "
                f"noise ∝ N^-{cal.alpha:.2f}{probed}); {setting}, {octaves}; "
                f"predicted {self.seconds:.1f} s, error {self.error:.4f}")

    def short(self) -> str:
        """The choice in a few words (the sidebar's prediction)."""
        count = f"{self.samples} sample{'' if self.samples == 1 else 's'}"
        what = (f"EEVEE {count}" if self.engine == "eevee" else
                f"{count}{' + denoiser' if self.denoise else ''}")
        return f"{what}: predicted {self.seconds:.1f} s, error {self.error:.4f}"


def choose_samples(scene, max_error: float = 0.0, time_budget_s: float = 0.0, *,
                   error_option: str = "image.max_error",
                   budget_option: str = "image.time_budget_s",
                   denoise: bool | None = None, engine: str = "cycles") -> QualityChoice | None:
    """Probe ``scene`` and set the engine, samples and denoiser a target asks for (None,
    untouched, without one); raises ``QualityError`` naming the option in the caller's
    words when it cannot be met. ``denoise``: whether a denoised setting may be chosen
    (None: when the scene's own denoiser is on, i.e. ``image.denoise``); ``engine``
    (``image.engine``): "cycles", "eevee" (EEVEE only; the Cycles probe renders are its
    reference) or "auto" (whichever is predicted best)."""
    if not (max_error > 0 or time_budget_s > 0):
        return None
    if denoise is None:
        denoise = bool(scene.cycles.use_denoising)
    use_engine(scene, "cycles")
    cal = probe(scene, denoise=denoise and engine != "eevee", eevee=engine != "cycles")
    if engine == "eevee":
        cal = dataclasses.replace(cal, cycles=False)
    pick = (setting_for_error(cal, max_error, option=error_option) if max_error > 0
            else setting_for_budget(cal, time_budget_s, option=budget_option))
    if pick.engine == "eevee":
        use_engine(scene, "eevee", pick.samples)
    else:
        apply_setting(scene, pick.samples, pick.denoise)
    return QualityChoice(cal, pick.samples, pick.seconds, pick.error,
                         str(scene.get("rtc_octaves", "full")), pick.denoise, pick.engine)

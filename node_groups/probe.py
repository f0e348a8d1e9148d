"""The probe renders of a built scene (``terrain_model.quality_probe``): time and noise of
this scene at its resolution on this machine, then the render settings a target asks for.

Each probe render goes through ``render_file.render_to_file`` into a temporary folder
(8-bit sRGB PNG, read back through ``bpy.data.images``); the scene's Cycles settings are
put back afterwards.
"""

from __future__ import annotations

import pathlib
import tempfile
import time
from dataclasses import dataclass

import numpy as np

from ..terrain_model.quality_probe import (PROBE_SAMPLES, Calibration, calibrate, rmse,
                                           samples_for_budget, samples_for_error)
from .render_file import read_pixels, render_to_file

__all__ = ["probe", "unbiased_settings", "read_png", "QualityChoice", "choose_samples"]


def read_png(path) -> np.ndarray:
    """An 8-bit PNG's RGB as float32 (h, w, 3) in 0..1 (the stored sRGB values)."""
    return read_pixels(path)[..., :3]


def unbiased_settings(scene, samples: int) -> None:
    """``samples`` with adaptive sampling and the denoiser off (what the probe predicts)."""
    c = scene.cycles
    c.samples = int(samples)
    c.use_adaptive_sampling = False
    c.use_denoising = False


def probe(scene, samples=PROBE_SAMPLES, seed: int | None = None) -> Calibration:
    """Render ``scene`` at N1 and N2 samples with two seeds each; the calibration. The
    scene's samples, seed, adaptive sampling and denoiser are restored."""
    c = scene.cycles
    saved = (c.samples, c.seed, c.use_adaptive_sampling, c.use_denoising)
    base = c.seed if seed is None else int(seed)
    n1, n2 = samples
    t_start = time.monotonic()
    try:
        with tempfile.TemporaryDirectory(prefix="rtc-probe-") as folder:
            times, images = {}, {}
            # N2 first: it warms Cycles up (kernels, caches); the later renders are timed
            for k, (n, s) in enumerate(((n2, base + 1), (n1, base + 2), (n1, base + 3),
                                        (n2, base + 4))):
                unbiased_settings(scene, n)
                c.seed = s
                out = pathlib.Path(folder) / f"probe_{k}.png"
                t0 = time.monotonic()
                render_to_file(scene, out, overwrite=True, file_format="PNG")
                times[k] = time.monotonic() - t0
                images[k] = read_png(out)
    finally:
        c.samples, c.seed, c.use_adaptive_sampling, c.use_denoising = saved
    return calibrate(times[2], times[3], rmse(images[1], images[2]), rmse(images[0], images[3]),
                     samples=samples, probe_s=time.monotonic() - t_start)


@dataclass(frozen=True)
class QualityChoice:
    """What a target chose: the samples and their predicted time and error."""

    calibration: Calibration
    samples: int
    seconds: float
    error: float
    octaves: str = "full"
    """The scene's ``image.octaves`` (the probe renders the material as built)."""

    def describe(self) -> str:
        cal = self.calibration
        octaves = ("full octaves" if self.octaves == "full" else
                   "octaves capped at the pixel footprint (means kept; the error is the "
                   "capped picture's sampling noise)")
        return (f"probe {cal.probe_s:.1f} s (set-up {cal.setup_s:.2f} s, "
                f"{cal.per_sample_s * 1e3:.1f} ms a sample, 1-sample error {cal.sigma1:.3f}); "
                f"noise ∝ N^-{cal.alpha:.2f}; "
                f"{self.samples} samples, adaptive sampling off, denoiser off, {octaves}; "
                f"predicted {self.seconds:.1f} s, error {self.error:.4f}")


def choose_samples(scene, max_error: float = 0.0, time_budget_s: float = 0.0, *,
                   error_option: str = "image.max_error",
                   budget_option: str = "image.time_budget_s") -> QualityChoice | None:
    """Probe ``scene`` and set the samples a target asks for (None, untouched, without one);
    raises ``QualityError`` naming the option in the caller's words when it cannot be met."""
    if not (max_error > 0 or time_budget_s > 0):
        return None
    cal = probe(scene)
    n = (samples_for_error(cal, max_error, option=error_option) if max_error > 0
         else samples_for_budget(cal, time_budget_s, option=budget_option))
    unbiased_settings(scene, n)
    return QualityChoice(cal, n, cal.seconds(n), cal.error(n),
                         str(scene.get("rtc_octaves", "full")))

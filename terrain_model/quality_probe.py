"""Quality from a probe of the actual scene: samples for a target error or a time budget.

A probe renders the scene as it will be rendered (its resolution, camera and
layers; adaptive sampling and the denoiser off, full octaves) four times: ``N1``
and ``N2`` samples, each with two seeds. From it:

* time: ``t(N) = setup + N · per_sample`` through the two sample counts;
* noise: two independent renders at ``N`` differ by ``√2 · σ(N)`` (RMS over the
  8-bit sRGB pixels, its rounding taken out), so ``σ(N1)`` and ``σ(N2)`` follow,
  and with them the rate ``σ(N) = σ(N2) · (N2/N)^α``: ½ for independent samples,
  more for Cycles' stratified ones (measured: extrapolating 8 samples by 1/√N
  overestimates the error at 100 samples about twice); at ``N`` samples the
  error against a converged render is ``√(σ(N)² + q²)`` with ``q = 1/(255·√12)``
  the 8-bit rounding.

Errors are RMSE in sRGB display units 0..1 (an 8-bit level is 1/255). The
render is then unbiased (no denoiser, no octave caps, no adaptive stopping), so
the prediction is the probe's measurement extrapolated along ``1/√N``; what a
denoiser or an octave cap would save is not predicted here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import RTCError

__all__ = ["PROBE_SAMPLES", "QUANTISATION_RMSE", "MAX_SAMPLES", "ALPHA_RANGE", "ERROR_MARGIN",
           "QualityError",
           "Calibration",
           "calibrate", "rmse", "samples_for_error", "samples_for_budget"]

#: (N1, N2): the probe's sample counts.
PROBE_SAMPLES = (2, 8)
#: RMSE of rounding to 8 bits (uniform over one level): the floor of any 8-bit error.
QUANTISATION_RMSE = 1.0 / (255.0 * math.sqrt(12.0))
#: Most samples a target may ask for.
MAX_SAMPLES = 16384
#: A target error is met with this margin: the probe's noise estimate ran up to 1.2× low at
#: 1–5 samples and within 1.1× above that (docs/benchmarks/quality_probe.md).
ERROR_MARGIN = 1.1


class QualityError(RTCError):
    """A target that cannot be met (names the option, the value and what is possible)."""


#: The range the noise rate α is kept in (½: independent samples; 1: ideal stratification).
ALPHA_RANGE = (0.5, 1.0)


@dataclass(frozen=True)
class Calibration:
    """What the probe measured of this scene on this machine."""

    setup_s: float
    """Seconds a render costs before its first sample (scene sync, BVH, image write)."""
    per_sample_s: float
    """Seconds per sample at the scene's resolution (> 0)."""
    sigma_ref: float
    """Noise (RMSE against converged, rounding excluded; sRGB 0..1) at ``n_ref`` samples."""
    n_ref: int
    alpha: float
    """The noise falls as N^-α (in :data:`ALPHA_RANGE`)."""
    probe_s: float
    """Seconds the probe took."""

    @property
    def sigma1(self) -> float:
        """The noise of a one-sample render (as the fit extrapolates it)."""
        return self.noise(1)

    def noise(self, samples: int) -> float:
        return self.sigma_ref * (self.n_ref / max(int(samples), 1)) ** self.alpha

    def seconds(self, samples: int) -> float:
        """Predicted render seconds at ``samples``."""
        return self.setup_s + self.per_sample_s * int(samples)

    def error(self, samples: int) -> float:
        """Predicted RMSE (sRGB 0..1) against a converged render at ``samples``."""
        return math.sqrt(self.noise(samples) ** 2 + QUANTISATION_RMSE ** 2)


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    """RMS difference of two images (any shape, values 0..1), in float64."""
    d = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    return float(np.sqrt(np.mean(d * d)))


def _noise_of_pair(pair_rmse: float) -> float:
    """One render's noise from the RMSE between two of different seeds (rounding out)."""
    return math.sqrt(max(pair_rmse ** 2 / 2.0 - QUANTISATION_RMSE ** 2, 0.0))


def calibrate(t1_s: float, t2_s: float, pair1_rmse: float, pair2_rmse: float, *,
              samples=PROBE_SAMPLES, probe_s: float | None = None) -> Calibration:
    """The calibration from the probe: ``t1_s``/``t2_s`` seconds at N1/N2 samples and the
    RMSE between the two renders (different seeds) at N1 and at N2."""
    n1, n2 = samples
    per = max((t2_s - t1_s) / (n2 - n1), 1e-6)
    setup = max(t1_s - n1 * per, 0.0)
    s1, s2 = _noise_of_pair(pair1_rmse), _noise_of_pair(pair2_rmse)
    alpha = math.log(s1 / s2) / math.log(n2 / n1) if s1 > 0 and s2 > 0 else ALPHA_RANGE[0]
    alpha = min(max(alpha, ALPHA_RANGE[0]), ALPHA_RANGE[1])
    total = probe_s if probe_s is not None else 2 * (t1_s + t2_s)
    return Calibration(setup, per, s2, n2, alpha, total)


def samples_for_error(cal: Calibration, max_error: float, *, option: str = "--max-error") -> int:
    """The fewest samples whose predicted error is at most ``max_error`` / :data:`ERROR_MARGIN`."""
    floor = QUANTISATION_RMSE
    if not (max_error > floor * 1.0001):
        raise QualityError(f"{option} {max_error:g}: an 8-bit image cannot get closer than "
                           f"{floor:.5f} to a converged render (its rounding); ask for more")
    goal = max(max_error / ERROR_MARGIN, floor * 1.0001)
    allowed = math.sqrt(goal ** 2 - floor ** 2)          # the noise that may remain
    need = cal.n_ref * (cal.sigma_ref / allowed) ** (1.0 / cal.alpha) if cal.sigma_ref else 1
    n = max(1, math.ceil(need - 1e-9))
    while n > 1 and cal.error(n - 1) <= goal:            # rounding of the power
        n -= 1
    while cal.error(n) > goal and n <= MAX_SAMPLES:
        n += 1
    if n > MAX_SAMPLES:
        best = cal.error(MAX_SAMPLES)
        raise QualityError(f"{option} {max_error:g}: would need {n} samples "
                           f"({cal.seconds(n):.0f} s); at most {MAX_SAMPLES} samples reach "
                           f"{best:.4f}")
    return n


def samples_for_budget(cal: Calibration, budget_s: float, *, option: str = "--time-budget") -> int:
    """The most samples whose predicted render time fits ``budget_s`` seconds."""
    n = math.floor((budget_s - cal.setup_s) / cal.per_sample_s + 1e-9)
    if n < 1:
        raise QualityError(f"{option} {budget_s:g}: one sample already takes "
                           f"{cal.seconds(1):.2f} s here (set-up {cal.setup_s:.2f} s + "
                           f"{cal.per_sample_s:.3f} s a sample); give at least that")
    return min(n, MAX_SAMPLES)

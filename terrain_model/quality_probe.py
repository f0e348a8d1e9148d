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

Errors are RMSE in sRGB display units 0..1 (an 8-bit level is 1/255). Without
the denoiser the render is unbiased (no adaptive stopping), so the prediction is
the probe's measurement extrapolated along ``N^-α``.

The denoiser (OpenImageDenoise) is probed too when the scene allows it: two more
renders at N1 and N2 with other seeds, denoised; each one's error against a
converged render is its RMSE against the mean of the two plain N2 renders with
that mean's own noise taken out (:func:`denoiser_fit`). Between and below the two
points the error follows their log-log line; above N2 it is not predicted (the
denoiser's blur sets a floor), so a denoised setting has at most N2 samples.
EEVEE, when asked for (``image.engine = "auto"``), is probed by one render at the
scene's size after a small warm-up (shader compilation): its time and its error
against the same mean (a bias: EEVEE approximates Cycles' light transport).
A target then takes the cheapest (error) or the most accurate (budget) of the best
plain, the best denoised and the EEVEE setting (:func:`setting_for_error`,
:func:`setting_for_budget`). An octave cap's saving is not predicted: the probe
renders the material as built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import RTCError

__all__ = ["PROBE_SAMPLES", "QUANTISATION_RMSE", "MAX_SAMPLES", "ALPHA_RANGE", "ERROR_MARGIN",
           "TIME_MARGIN",
           "QualityError",
           "Calibration", "DenoiserFit", "EeveeFit", "Setting",
           "calibrate", "denoiser_fit", "eevee_fit", "rmse", "samples_for_error", "samples_for_budget",
           "setting_for_error", "setting_for_budget"]

#: (N1, N2): the probe's sample counts.
PROBE_SAMPLES = (2, 8)
#: RMSE of rounding to 8 bits (uniform over one level): the floor of any 8-bit error.
QUANTISATION_RMSE = 1.0 / (255.0 * math.sqrt(12.0))
#: Most samples a target may ask for.
MAX_SAMPLES = 16384
#: A target error is met with this margin: the probe's noise estimate ran up to 1.2× low at
#: 1–5 samples and within 1.1× above that (docs/benchmarks/quality_probe.md).
ERROR_MARGIN = 1.1
#: A time budget is planned to this fraction of it: the probe's time line (2 → 8 samples)
#: ran up to 1.3× low when extrapolated to 30–50 samples at 320×200
#: (docs/benchmarks/quality_targets.md).
TIME_MARGIN = 1.1


class QualityError(RTCError):
    """A target that cannot be met (names the option, the value and what is possible)."""


#: The range the noise rate α is kept in (½: independent samples; 1: ideal stratification).
ALPHA_RANGE = (0.5, 1.0)


@dataclass(frozen=True)
class DenoiserFit:
    """What the probe measured of the denoiser on this scene."""

    samples: tuple
    """(N1, N2): the denoised probe renders' samples."""
    errors: tuple
    """Their RMSE against a converged render (sRGB 0..1, their own rounding in)."""
    cost_s: float
    """Seconds the denoiser adds to a render (its passes and the filter; ≥ 0)."""

    @property
    def max_samples(self) -> int:
        return int(self.samples[1])

    def error(self, samples: int) -> float | None:
        """Predicted RMSE of a denoised render at ``samples`` (≥ 1); None above N2."""
        (n1, n2), (e1, e2) = self.samples, self.errors
        n = max(int(samples), 1)
        if n > n2:
            return None
        # the log-log line through both points; its slope kept in [0, 1] (more samples
        # never hurt, and never help faster than ideal stratification)
        slope = (math.log(e1 / e2) / math.log(n2 / n1)) if e1 > 0 and e2 > 0 else 0.0
        slope = min(max(slope, 0.0), 1.0)
        base = max(e1, e2) if slope == 0.0 else e2
        return float(base * (n2 / n) ** slope)


@dataclass(frozen=True)
class EeveeFit:
    """What the probe measured of EEVEE on this scene at its size."""

    samples: int
    """EEVEE's render samples (temporal anti-aliasing) in the probe and the render."""
    seconds: float
    """Wall seconds of one render (shaders already compiled)."""
    error: float
    """RMSE against a converged Cycles render (sRGB 0..1; its bias and rounding)."""


@dataclass(frozen=True)
class Setting:
    """A render setting a target chose, with its predicted time and error."""

    samples: int
    denoise: bool
    seconds: float
    error: float
    engine: str = "cycles"
    """"cycles" or "eevee" (then ``samples`` are EEVEE's and ``denoise`` is False)."""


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
    denoiser: DenoiserFit | None = None
    """The denoiser's fit (None: not probed — not allowed or not available)."""
    eevee: EeveeFit | None = None
    """EEVEE's measurement (None: not probed)."""
    eevee_note: str = ""
    """Why EEVEE was asked for but not measured (empty otherwise)."""
    cycles: bool = True
    """Whether Cycles settings may be chosen (False: ``image.engine = "eevee"``)."""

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


def _against_converged(cal: Calibration, rmse_to_mean: float, samples=PROBE_SAMPLES) -> float:
    """An image's RMSE against converged, from its RMSE against the mean of the two plain
    N2 probe renders (other seeds): that mean's own error ``(σ(N2)² + q²)/2`` taken out in
    quadrature (never below the image's own rounding)."""
    mean_noise2 = (cal.noise(samples[1]) ** 2 + QUANTISATION_RMSE ** 2) / 2.0
    return math.sqrt(max(rmse_to_mean ** 2 - mean_noise2, QUANTISATION_RMSE ** 2))


def denoiser_fit(cal: Calibration, seconds, rmse_to_mean, *, samples=PROBE_SAMPLES) -> DenoiserFit:
    """The denoiser's fit from denoised renders at ``samples`` (N1, N2): their wall
    ``seconds`` and their RMSE against the mean of the two plain N2 probe renders."""
    errors = tuple(_against_converged(cal, r, samples) for r in rmse_to_mean)
    cost = max(sum(t - cal.seconds(n) for t, n in zip(seconds, samples)) / len(samples), 0.0)
    return DenoiserFit(tuple(int(n) for n in samples), errors, cost)


def eevee_fit(cal: Calibration, eevee_samples: int, seconds: float, rmse_to_mean: float, *,
              samples=PROBE_SAMPLES) -> EeveeFit:
    """EEVEE's fit from one timed render and its RMSE against the plain N2 mean."""
    return EeveeFit(int(eevee_samples), float(seconds),
                    _against_converged(cal, rmse_to_mean, samples))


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


def _fit(cal: Calibration, budget_s: float, extra_s: float = 0.0) -> int:
    """The most samples whose predicted time (plus ``extra_s``) fits ``budget_s`` /
    :data:`TIME_MARGIN`; one sample when only the whole budget holds it; 0 when none fits."""
    n = math.floor((budget_s / TIME_MARGIN - cal.setup_s - extra_s) / cal.per_sample_s + 1e-9)
    if n < 1 and cal.seconds(1) + extra_s <= budget_s:
        n = 1
    return max(n, 0)


def samples_for_budget(cal: Calibration, budget_s: float, *, option: str = "--time-budget") -> int:
    """The most samples whose predicted render time fits ``budget_s`` seconds (with the
    :data:`TIME_MARGIN`)."""
    n = _fit(cal, budget_s)
    if n < 1:
        raise QualityError(f"{option} {budget_s:g}: one sample already takes "
                           f"{cal.seconds(1):.2f} s here (set-up {cal.setup_s:.2f} s + "
                           f"{cal.per_sample_s:.3f} s a sample); give at least that")
    return min(n, MAX_SAMPLES)


def _eevee_refusal(cal: Calibration, option: str, value: float, kind: str) -> QualityError:
    ev = cal.eevee
    if ev is None:
        why = f" ({cal.eevee_note})" if cal.eevee_note else ""
        return QualityError(f"{option} {value:g}: EEVEE could not be probed here{why}; use "
                            f"engine \"cycles\" or \"auto\"")
    if kind == "E":
        return QualityError(f"{option} {value:g}: EEVEE gets to {ev.error:.4f} of a converged "
                            f"Cycles render on this scene (its approximation, not noise); ask "
                            f"for at least {ev.error * ERROR_MARGIN:.4f}, or use engine "
                            f"\"cycles\" or \"auto\"")
    return QualityError(f"{option} {value:g}: one EEVEE render takes {ev.seconds:.1f} s here; "
                        f"give at least that, or use engine \"cycles\" or \"auto\"")


def _best(cal: Calibration, plain, denoised, eevee_ok, key, refuse) -> Setting:
    """The best by ``key`` of the plain setting (``plain()``: samples, or QualityError), the
    denoised one (``denoised(fit)``: samples or None) and EEVEE (when ``eevee_ok(fit)``);
    with none, the plain refusal or ``refuse()``."""
    candidates, refusal = [], None
    if cal.cycles:
        try:
            n = plain()
            candidates.append(Setting(n, False, cal.seconds(n), cal.error(n)))
        except QualityError as err:
            refusal = err
        den = cal.denoiser
        n = denoised(den) if den is not None else None
        if n:
            candidates.append(Setting(n, True, cal.seconds(n) + den.cost_s, den.error(n)))
    ev = cal.eevee
    if ev is not None and eevee_ok(ev):
        candidates.append(Setting(ev.samples, False, ev.seconds, ev.error, "eevee"))
    if not candidates:
        raise refusal or refuse()
    return min(candidates, key=key)


def setting_for_error(cal: Calibration, max_error: float, *,
                      option: str = "--max-error") -> Setting:
    """The cheapest predicted setting whose error is at most ``max_error`` /
    :data:`ERROR_MARGIN`: the fewest plain samples, the fewest denoised samples up to N2
    (when the denoiser was probed), or EEVEE (when probed), whichever is predicted
    fastest."""
    if not max_error > QUANTISATION_RMSE * 1.0001:
        samples_for_error(cal, max_error, option=option)     # raises: below 8-bit rounding
    goal = max_error / ERROR_MARGIN

    def denoised(den):
        return next((n for n in range(1, den.max_samples + 1) if den.error(n) <= goal), None)

    return _best(cal, lambda: samples_for_error(cal, max_error, option=option), denoised,
                 lambda ev: ev.error <= goal, lambda c: (c.seconds, c.error),
                 lambda: _eevee_refusal(cal, option, max_error, "E"))


def setting_for_budget(cal: Calibration, budget_s: float, *,
                       option: str = "--time-budget") -> Setting:
    """The setting with the lowest predicted error that fits ``budget_s`` seconds: the
    most plain samples, the most denoised samples up to N2, or EEVEE, whichever is
    predicted most accurate."""
    return _best(cal, lambda: samples_for_budget(cal, budget_s, option=option),
                 lambda den: min(_fit(cal, budget_s, den.cost_s), den.max_samples) or None,
                 lambda ev: ev.seconds <= budget_s, lambda c: (c.error, c.seconds),
                 lambda: _eevee_refusal(cal, option, budget_s, "S"))

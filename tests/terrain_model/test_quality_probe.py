"""The probe's arithmetic: time line, the noise rate, targets and their refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rtc_terrain.terrain_model.quality_probe import (ALPHA_RANGE, ERROR_MARGIN, QUANTISATION_RMSE,
                                                      Calibration,
                                                      QualityError, calibrate, rmse,
                                                      samples_for_budget, samples_for_error)


def _fake_renderer(sigma1, alpha, seed=3):
    """0.5 s set-up + 0.1 s a sample; per-pixel noise σ₁·N^-α, rounded to 8 bits."""
    rng = np.random.default_rng(seed)
    truth = rng.random((100, 160, 3)) * 0.8 + 0.1

    def render(n):
        noisy = truth + rng.normal(0, sigma1 * n ** -alpha, truth.shape)
        return np.round(np.clip(noisy, 0, 1) * 255) / 255

    return truth, render


@pytest.mark.parametrize("alpha", [0.5, 0.75])
def test_calibration_recovers_a_synthetic_renderer(alpha):
    truth, render = _fake_renderer(0.08, alpha)
    cal = calibrate(0.5 + 0.1 * 2, 0.5 + 0.1 * 8, rmse(render(2), render(2)),
                    rmse(render(8), render(8)))
    assert cal.setup_s == pytest.approx(0.5) and cal.per_sample_s == pytest.approx(0.1)
    assert cal.alpha == pytest.approx(alpha, abs=0.03)
    assert cal.sigma1 == pytest.approx(0.08, rel=0.06)
    n = samples_for_error(cal, 0.005)
    goal = 0.005 / ERROR_MARGIN
    assert cal.error(n) <= goal < cal.error(n - 1)
    measured = rmse(render(n), np.round(truth * 255) / 255)
    assert measured <= 0.005 * 1.05


def test_the_rate_stays_in_its_range():
    cal = calibrate(1.0, 1.6, 0.01, 0.01)                  # no decrease measured
    assert cal.alpha == ALPHA_RANGE[0]
    cal = calibrate(1.0, 1.6, 0.5, 0.01)                   # implausibly fast
    assert cal.alpha == ALPHA_RANGE[1]


def test_budget_picks_the_most_samples_that_fit():
    cal = Calibration(setup_s=0.5, per_sample_s=0.1, sigma_ref=0.1, n_ref=8, alpha=0.5,
                      probe_s=2.0)
    assert samples_for_budget(cal, 10.0) == 95
    assert cal.seconds(95) <= 10.0 < cal.seconds(96)


@pytest.mark.parametrize("call, words", [
    (lambda c: samples_for_error(c, QUANTISATION_RMSE), ["--max-error", "8-bit", "rounding"]),
    (lambda c: samples_for_error(c, 1e-3 + QUANTISATION_RMSE), ["--max-error", "samples", "at most"]),
    (lambda c: samples_for_budget(c, 0.55), ["--time-budget 0.55", "one sample already takes 0.60 s"]),
])
def test_impossible_targets_say_what_is_possible(call, words):
    cal = Calibration(setup_s=0.5, per_sample_s=0.1, sigma_ref=0.5 / math.sqrt(8), n_ref=8,
                      alpha=0.5, probe_s=2.0)
    with pytest.raises(QualityError) as err:
        call(cal)
    for w in words:
        assert w in str(err.value)


def test_a_noiseless_scene_needs_one_sample():
    cal = calibrate(1.0, 1.6, 0.0, 0.0)
    assert cal.sigma1 == 0.0 and samples_for_error(cal, 0.004) == 1

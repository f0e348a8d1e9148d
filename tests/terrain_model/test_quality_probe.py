"""The probe's arithmetic: time line, the noise rate, targets and their refusals."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rtc_terrain.terrain_model.quality_probe import (ALPHA_RANGE, ERROR_MARGIN, QUANTISATION_RMSE,
                                                      TIME_MARGIN,
                                                      Calibration, DenoiserFit, EeveeFit,
                                                      QualityError, calibrate, denoiser_fit,
                                                      eevee_fit, rmse,
                                                      samples_for_budget, samples_for_error,
                                                      setting_for_budget, setting_for_error)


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
    n = samples_for_budget(cal, 10.0)                # planned to 10 s / TIME_MARGIN
    assert n == 85 and cal.seconds(n) <= 10.0 / TIME_MARGIN < cal.seconds(n + 1)
    assert samples_for_budget(cal, 0.62) == 1           # only the whole budget holds one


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


# ---------------------------------------------------------------------------
# the denoiser's fit and the choice between plain and denoised settings
# ---------------------------------------------------------------------------

def _fake_denoiser(truth, rng, sigma1, floor):
    """A denoiser that keeps 30 % of the noise and adds a fixed blur error of RMS ``floor``."""
    blur = rng.normal(0, floor, truth.shape)

    def render(n):
        noisy = truth + blur + rng.normal(0, 0.3 * sigma1 * n ** -0.5, truth.shape)
        return np.round(np.clip(noisy, 0, 1) * 255) / 255

    return render


def test_the_denoiser_fit_measures_its_error_against_converged():
    rng = np.random.default_rng(5)
    truth, plain = _fake_renderer(0.08, 0.5, seed=5)
    denoised = _fake_denoiser(truth, rng, 0.08, 0.004)
    cal = calibrate(0.5 + 0.1 * 2, 0.5 + 0.1 * 8, rmse(plain(2), plain(2)),
                    rmse(plain(8), plain(8)))
    mean = (plain(8) + plain(8)) / 2.0
    d2, d8 = denoised(2), denoised(8)
    fit = denoiser_fit(cal, (0.7 + 0.4, 1.3 + 0.4), (rmse(d2, mean), rmse(d8, mean)))
    exact = np.round(truth * 255) / 255
    for got, img in zip(fit.errors, (d2, d8)):
        assert got == pytest.approx(rmse(img, exact), rel=0.08)
    assert fit.cost_s == pytest.approx(0.4)
    assert fit.error(8) == pytest.approx(fit.errors[1]) and fit.error(2) == pytest.approx(
        fit.errors[0])
    assert fit.errors[1] < fit.error(4) < fit.errors[0]          # on the line between
    assert fit.error(9) is None                                  # not predicted above N2


def _cal_with_denoiser(errors=(0.012, 0.008), cost=0.4):
    cal = Calibration(setup_s=0.5, per_sample_s=0.1, sigma_ref=0.08 / math.sqrt(8), n_ref=8,
                      alpha=0.5, probe_s=3.0)
    return dataclasses.replace(cal, denoiser=DenoiserFit((2, 8), errors, cost))


def test_a_target_error_takes_the_cheaper_of_plain_and_denoised():
    cal = _cal_with_denoiser()
    # E 0.02: the denoiser meets it at 1 sample (0.5 + 0.1 + 0.4 s) but 18 plain samples
    # cost 2.3 s; E 0.004: below the denoiser's reach (it is not predicted past 8 samples)
    pick = setting_for_error(cal, 0.02)
    assert pick.denoise and pick.samples == 1
    assert pick.seconds == pytest.approx(1.0) and pick.error <= 0.02 / ERROR_MARGIN
    plain = setting_for_error(cal, 0.004)
    assert not plain.denoise and plain.samples == samples_for_error(cal, 0.004)
    # a denoiser that costs more than the plain samples it saves is not taken
    dear = _cal_with_denoiser(cost=50.0)
    assert not setting_for_error(dear, 0.02).denoise
    # without a denoiser fit the plain choice is unchanged
    bare = dataclasses.replace(cal, denoiser=None)
    assert setting_for_error(bare, 0.02).samples == samples_for_error(bare, 0.02)


def test_a_time_budget_takes_the_more_accurate_of_plain_and_denoised():
    cal = _cal_with_denoiser()
    short = setting_for_budget(cal, 1.8)          # 11 plain samples (0.024) vs 7 denoised
    assert short.denoise and short.samples == 7 and short.seconds <= 1.8 / TIME_MARGIN
    long = setting_for_budget(cal, 60.0)          # 595 plain samples beat the denoiser
    assert not long.denoise and long.samples == samples_for_budget(cal, 60.0)
    with pytest.raises(QualityError, match="one sample already takes"):
        setting_for_budget(cal, 0.55)             # too short for either


def test_below_8_bit_rounding_nothing_helps():
    with pytest.raises(QualityError, match="8-bit"):
        setting_for_error(_cal_with_denoiser(), QUANTISATION_RMSE)


# ---------------------------------------------------------------------------
# EEVEE as the fast end of the front (image.engine = "auto" / "eevee")
# ---------------------------------------------------------------------------

def test_eevee_is_taken_where_it_is_predicted_cheaper_and_good_enough():
    cal = _cal_with_denoiser()
    fast = dataclasses.replace(cal, eevee=EeveeFit(16, 0.3, 0.015))    # a GPU's EEVEE
    pick = setting_for_error(fast, 0.02)
    assert pick.engine == "eevee" and pick.samples == 16 and pick.seconds == 0.3
    assert setting_for_error(fast, 0.01).engine == "cycles"      # its bias is above 0.01/1.1
    assert setting_for_budget(fast, 0.4).engine == "eevee"       # nothing else fits
    assert setting_for_budget(fast, 1.8).engine == "cycles"      # 8 denoised: 0.008 < 0.015
    slow = dataclasses.replace(cal, eevee=EeveeFit(16, 30.0, 0.015))  # software GL
    assert setting_for_error(slow, 0.02).engine == "cycles"
    assert setting_for_budget(slow, 60.0).engine == "cycles"


def test_eevee_only_refuses_what_eevee_cannot_do():
    cal = dataclasses.replace(_cal_with_denoiser(), eevee=EeveeFit(16, 2.0, 0.015), cycles=False)
    assert setting_for_error(cal, 0.02).engine == "eevee"
    with pytest.raises(QualityError, match=r"image.max_error 0.01: EEVEE gets to 0.0150 .* at "
                                           r"least 0.0165"):
        setting_for_error(cal, 0.01, option="image.max_error")
    with pytest.raises(QualityError, match=r"--time-budget 1: one EEVEE render takes 2.0 s"):
        setting_for_budget(cal, 1.0)
    bare = dataclasses.replace(cal, eevee=None, eevee_note="no GPU context")
    with pytest.raises(QualityError, match=r"could not be probed here \(no GPU context\)"):
        setting_for_error(bare, 0.02)


def test_eevee_fit_takes_the_reference_noise_out():
    cal = Calibration(setup_s=0.5, per_sample_s=0.1, sigma_ref=0.01, n_ref=8, alpha=0.5,
                      probe_s=2.0)
    mean_noise = math.sqrt((0.01 ** 2 + QUANTISATION_RMSE ** 2) / 2)
    fit = eevee_fit(cal, 16, 1.5, math.hypot(0.02, mean_noise))
    assert fit.error == pytest.approx(0.02) and fit.seconds == 1.5 and fit.samples == 16

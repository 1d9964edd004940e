"""Fitting the density correction of :mod:`leonid_core.drag.solar_correction` on training
objects, and the out-of-sample folds (pure numerics; the data come from backtest set-ups).

Statistical model. For one object, let ``y = ln(C_B,window / C_B,year)``: the C_B
estimated (NRLMSISE-00 alone) from the lookback window before the start over the C_B of
the prediction year (start .. truth). A drag-free-of-bias density model would make ``y``
noise around zero. With the correction ``ln f(t) = theta . phi(t)``
(:func:`~leonid_core.drag.solar_correction.design_terms`), each C_B is divided by the mean
factor over its interval, so to first order ``y_corr = y - (<phi>_window - <phi>_year) .
theta``: ``theta`` is the least-squares regression of ``y`` on ``dphi = <phi>_window -
<phi>_year`` without intercept (a constant density factor cancels between estimation and
propagation, so an intercept is not part of the density model). ``<.>`` are time means
(the C_B estimator is time-weighted). The first-order step is checked against the exact
corrected estimates in ``bench/accuracy/fit_correction.py``.

Folds: by object (k random folds, every object predicted by a fit without it) and by time
(train on objects that decayed before a split date, test on objects that decayed after it,
the issue's definition; :func:`time_folds` also reports the strict variant, test objects
that *started* after the date, which in the shared set leaves no training data).
"""

from __future__ import annotations

import numpy as np

from leonid_core.drag.response_correction import response_term
from leonid_core.drag.solar_correction import SolarDensityCorrection, design_terms

#: time step of the interval means of the design terms [days]
_STEP_DAYS = 0.25


def mean_terms(t0_mjd: float, t1_mjd: float, space_weather, limits: SolarDensityCorrection | None = None) -> np.ndarray:
    """Time mean of the design terms over ``[t0, t1]`` (UTC MJD) with the observed drivers."""
    n = max(2, int(np.ceil((t1_mjd - t0_mjd) / _STEP_DAYS)) + 1)
    t = np.linspace(t0_mjd, t1_mjd, n)
    return design_terms(t, space_weather.msis_inputs(t).f107a, limits).mean(axis=0)


def delta_terms(start_mjd: float, truth_mjd: float, lookback_days: float, space_weather) -> np.ndarray:
    """``<phi>_window - <phi>_year`` of one object (window: the lookback before the start)."""
    return (mean_terms(start_mjd - lookback_days, start_mjd, space_weather)
            - mean_terms(start_mjd, truth_mjd, space_weather))


def mean_response_term(t0_mjd: float, t1_mjd: float, sets, space_weather) -> float:
    """Time mean over ``[t0, t1]`` (UTC MJD) of the response correction's term ``-S(h, F81)``
    (:mod:`leonid_core.drag.response_correction`) along the mean SMA altitude of the element
    sets ``sets`` (columns ``epoch_mjd``, ``sma_alt_km``; linear between them), observed drivers.
    The response form's ``kappa`` is then the no-intercept least squares of ``y`` on the
    window-minus-year difference of this mean (:func:`fit_kappa`)."""
    n = max(2, int(np.ceil((t1_mjd - t0_mjd) / _STEP_DAYS)) + 1)
    t = np.linspace(t0_mjd, t1_mjd, n)
    h = np.interp(t, sets["epoch_mjd"].to_numpy(), sets["sma_alt_km"].to_numpy())
    return float(response_term(space_weather.msis_inputs(t).f107a, h).mean())


def fit_kappa(dterm, log_ratio) -> float:
    """Least-squares ``kappa`` (no intercept) of ``y = ln(C_B window / C_B year)`` on the
    window-minus-year mean response term (:func:`mean_response_term`); objects with a non-finite
    value are left out, at least 5 are needed."""
    x, y = np.asarray(dterm, float), np.asarray(log_ratio, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 5:
        raise ValueError(f"kappa fit needs at least 5 objects, got {int(ok.sum())}")
    return float(x[ok] @ y[ok] / (x[ok] @ x[ok]))


def fit_coefficients(dphi: np.ndarray, log_ratio: np.ndarray, terms=(0, 1, 2, 3, 4)) -> np.ndarray:
    """Least-squares coefficients (beta, a1, b1, a2, b2); terms not in ``terms`` are 0."""
    dphi = np.asarray(dphi, float)
    y = np.asarray(log_ratio, float)
    ok = np.isfinite(y) & np.all(np.isfinite(dphi), axis=1)
    cols = list(terms)
    if ok.sum() < len(cols) + 2:
        raise ValueError(f"fit needs at least {len(cols) + 2} objects, got {int(ok.sum())}")
    theta = np.zeros(5)
    theta[cols] = np.linalg.lstsq(dphi[np.ix_(ok, cols)], y[ok], rcond=None)[0]
    return theta


def object_folds(n: int, k: int = 5, seed: int = 11) -> np.ndarray:
    """Fold number (0..k-1) per object, random with a fixed seed, sizes differing by <= 1."""
    perm = np.random.default_rng(seed).permutation(n)
    fold = np.empty(n, int)
    fold[perm] = np.arange(n) % k
    return fold


def time_folds(truth_mjd, start_mjd, split_mjd) -> list[dict]:
    """For each split date: ``train`` = objects whose truth precedes it, ``test`` = objects
    whose truth is at or after it; ``test_strict`` = those whose START is at or after it."""
    truth = np.asarray(truth_mjd, float)
    start = np.asarray(start_mjd, float)
    out = []
    for d in np.atleast_1d(split_mjd):
        out.append({"split_mjd": float(d), "train": np.flatnonzero(truth < d), "test": np.flatnonzero(truth >= d),
                    "test_strict": np.flatnonzero(start >= d)})
    return out

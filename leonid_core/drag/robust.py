"""Robust statistics used by the C_B screening and filtering (one copy): the normal-consistent
median absolute deviation and centred NaN-aware running medians over sliding windows."""

from __future__ import annotations

import warnings

import numpy as np

#: 1.4826 * MAD estimates the standard deviation of normally distributed data
MAD_TO_SIGMA = 1.4826


def mad_sigma(x) -> float:
    """1.4826 * median(|x - median(x)|) of the finite values of ``x`` (NaN if there are none)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return np.nan
    return float(MAD_TO_SIGMA * np.median(np.abs(x - np.median(x))))


def _windows(x: np.ndarray, half: int) -> np.ndarray:
    pad = np.concatenate((np.full(half, np.nan), x, np.full(half, np.nan)))
    return np.lib.stride_tricks.sliding_window_view(pad, 2 * half + 1)


def running_mad_sigma(x: np.ndarray, half: int) -> np.ndarray:
    """Centred running 1.4826 * MAD (about each window's median), NaN-aware (window 2*half+1)."""
    n = x.size
    out = np.full(n, np.nan)
    if n == 0:
        return out
    win = _windows(x, half)
    med = np.nanmedian(win, axis=1, keepdims=True) if np.any(np.isfinite(x)) else np.zeros((n, 1))
    with np.errstate(all="ignore"):
        out = MAD_TO_SIGMA * np.nanmedian(np.abs(win - med), axis=1)
    return out


def running_median(x: np.ndarray, half: int, *, exclude_centre: bool = False) -> np.ndarray:
    """Centred NaN-aware running median (window 2*half+1; without the centre value if
    ``exclude_centre``). All-NaN windows give NaN."""
    if x.size == 0:
        return x.copy()
    win = _windows(x, half)
    if exclude_centre:
        win = win.copy()
        win[:, half] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(win, axis=1)

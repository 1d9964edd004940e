"""Screening of one object's element sets before C_B pairs are formed (rules in
:mod:`leonid_core.drag.estimation`'s docstring): greedy thinning of sets closer than
``min_interval_days``, then SMA-spike and plane-spike detection (cross-tags, bad fits).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from leonid_core.drag.config import CbPairConfig
from leonid_core.drag.mean_elements import plane_angle_deg, sma_chord_residual_km
from leonid_core.drag.robust import running_mad_sigma, running_median

# per-element-set screening reasons
SET_THINNED = "thinned_short_interval"
SET_SMA_SPIKE = "sma_spike"
SET_PLANE_SPIKE = "plane_spike"



def screen_element_sets(table: pd.DataFrame, config: CbPairConfig) -> np.ndarray:
    """Status per row of an epoch-sorted mean-element table ('' kept, else a reason).

    Applies, in order: greedy thinning of sets closer than ``min_interval_days`` to the
    previous kept set; then up to ``spike_passes`` passes of SMA-spike and plane-spike
    detection among the kept sets (see module doc).
    """
    n = len(table)
    status = np.full(n, "", dtype=object)
    t = table["epoch_mjd"].to_numpy()
    last = -np.inf
    for k in range(n):  # greedy thinning (sequential by nature; n <= ~1e4)
        if t[k] - last < config.min_interval_days:
            status[k] = SET_THINNED
        else:
            last = t[k]
    a = table["a_km"].to_numpy()
    inc = table["inc_deg"].to_numpy()
    raan = table["raan_deg"].to_numpy()
    nd = table["nodedot_deg_day"].to_numpy()
    for _ in range(config.spike_passes):
        idx = np.flatnonzero(status == "")
        if idx.size < 4:
            break
        res = sma_chord_residual_km(t[idx], a[idx])
        scale = running_mad_sigma(res, config.spike_window)
        thr = np.maximum(config.spike_z * np.nan_to_num(scale, nan=0.0), config.spike_floor_km)
        # a spike also displaces its neighbours' chord residuals (by about half): flag only
        # local maxima of |residual|/threshold; further passes catch remaining spikes
        q = np.abs(res) / thr
        qn = np.maximum(np.r_[0.0, q[:-1]], np.r_[q[1:], 0.0])
        # drag only lowers the SMA: a real spike makes one of the two adjacent steps a rise
        # beyond noise, while its two neighbours agree with each other (the step across
        # the set is not a rise). A monotone fall that merely curves (accelerating decay
        # at the end of life) is not a spike, and neither is a persistent raise (a
        # manoeuvre: cb_filter's business). Chords across gaps > max_interval_days say
        # nothing. End points have one neighbour: the adjacent step must be a rise.
        aa = a[idx]
        da = np.diff(aa)
        gap = np.diff(t[idx])
        rise_tol = np.maximum(3.0 * np.nan_to_num(scale, nan=0.0), config.spike_floor_km)
        rise = np.zeros(idx.size, bool)
        rise[1:] |= da > rise_tol[1:]
        rise[:-1] |= da > rise_tol[:-1]
        rate = running_median(da / np.where(gap > 0, gap, np.nan), config.spike_window)  # km/day
        rate_at = np.r_[rate[0], 0.5 * (rate[1:] + rate[:-1]), rate[-1]]
        bridged_ok = np.ones(idx.size, bool)
        tt = t[idx]
        bridged_ok[1:-1] = (aa[2:] - aa[:-2]) - np.nan_to_num(rate_at[1:-1]) * (tt[2:] - tt[:-2]) <= rise_tol[1:-1]
        long_gap = np.zeros(idx.size, bool)
        long_gap[1:] |= gap > config.max_interval_days
        long_gap[:-1] |= gap > config.max_interval_days
        sma_bad = (q > 1.0) & (q >= qn) & rise & bridged_ok & ~long_gap
        # plane: compare with previous and next kept set; spike if inconsistent with both
        prev = np.r_[idx[1], idx[:-1]]  # first point: compare with next twice
        nxt = np.r_[idx[1:], idx[-2]]
        ang_p = plane_angle_deg(inc[prev], raan[prev], nd[prev], t[idx] - t[prev], inc[idx], raan[idx])
        ang_n = plane_angle_deg(inc[nxt], raan[nxt], nd[nxt], t[idx] - t[nxt], inc[idx], raan[idx])
        plane_bad = np.minimum(ang_p, ang_n) > config.max_plane_change_deg
        # the two ends cannot be judged on the plane by "both neighbours": compare with the
        # second neighbour on the same side too
        if idx.size >= 3:
            for end, other2 in ((0, 2), (idx.size - 1, idx.size - 3)):
                j = idx[other2]
                a2 = plane_angle_deg(inc[j], raan[j], nd[j], t[idx[end]] - t[j], inc[idx[end]], raan[idx[end]])
                plane_bad[end] = plane_bad[end] and a2 > config.max_plane_change_deg
        if not (np.any(sma_bad) or np.any(plane_bad)):
            break
        status[idx[plane_bad]] = SET_PLANE_SPIKE
        status[idx[sma_bad & ~plane_bad]] = SET_SMA_SPIKE
    return status

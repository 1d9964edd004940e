"""From the noisy instantaneous C_B trace to one C_B [m^2/kg] with an uncertainty.

Input: an :class:`~leonid_core.drag.estimation.InstantaneousCb` (element sets screened for
cross-tags, one row per pair of consecutive kept sets). Everything here is computed
**only from pairs whose second epoch is <= the estimation date** ``at_mjd``, so an
estimate never sees later data (for strictly causal cross-tag screening too, build the
InstantaneousCb from element sets <= ``at_mjd``, as the CLI and the bench do).

Method (the physics behind each rule)
-------------------------------------
Write each pair's drag *exposure* ``E_k = dt_k <rho |v_rel| h_hat.(r x v_rel)>_k / 2``
[kg/s]; the instantaneous estimate is ``C_B,k = -dh_k / E_k`` where ``dh_k`` is the
change of mean angular momentum [m^2/s].

1. **Noise level.** TLE mean-SMA noise ``sigma_a`` is the robust scatter (1.4826 MAD) of
   each kept set's residual from the chord of its neighbours, divided by sqrt(1.5)
   (variance of a mid-chord residual is 1.5 sigma^2). ``sigma_h = h sigma_a / (2a)``.
2. **Manoeuvres** (and other non-drag energy input): drag can only lower the mean SMA.
   A pair whose SMA rises by more than ``manoeuvre_z * sqrt(2) * sigma_a`` (and
   ``manoeuvre_floor_km``) is a manoeuvre (``manoeuvre``); pairs overlapping
   +-``manoeuvre_guard_days`` of it are dropped too (``manoeuvre_guard``: burns come in
   sequences, and element sets fitted across a burn are corrupted).
3. **Non-physical values**: ``|C_B,k| > cb_max + nonphysical_z * s_meas,k`` (cb_max =
   1 m^2/kg: A/m of 0.45 m^2/kg at Cd 2.2, beyond any rigid debris or CubeSat without
   a drag sail; s_meas,k see 4.), i.e. beyond the physical range by more than the
   measurement noise can explain (``nonphysical``). Negative values within the noise
   are *kept*: they are the noise tail of weak-drag pairs, and dropping them would bias
   the estimate upward (their noise telescopes away in the estimate, rule 6).
4. **Spikes/outliers**: standardised residual from a running level (median of the
   ``level_half_window`` accepted neighbours on each side, the pair itself excluded),
   ``z_k = (C_B,k - m_k) / sqrt(s_meas,k^2 + (s_proc m_k)^2)`` with the measurement
   part ``s_meas,k = sqrt(2) sigma_h / E_k`` and the process part ``s_proc`` the robust
   scatter of ``log(C_B,k / m_k)`` over pairs where the measurement noise is small
   (SNR > 5; at least 10 such pairs, else 0.3). ``|z| > outlier_z`` -> ``outlier``
   (two passes).
5. **Level steps** (attitude/configuration change, end of drag compensation, permanent
   cross-tag): binary segmentation of the accepted pairs in the window with a
   Mann-Whitney rank test; a split counts if ``|z| >= step_z``, the segment medians
   differ by a factor ``>= step_min_ratio`` and each side has ``>= step_min_pairs``
   pairs. The estimate uses only the pairs after the most recent step.
6. **Estimate** (``estimator="time"``, default): the interval-length-weighted mean
   ``C_B = sum(dt_k C_B,k) / sum(dt_k)`` over the accepted pairs of the segment. Why
   time weights: with the propagator's density model, the time an object spends
   descending through an altitude band scales as 1/C_B, so the constant C_B that
   reproduces the *elapsed time* over the window's band of altitudes -- what a lifetime
   prediction needs -- is exactly this arithmetic mean (each pair weighted by its
   duration). The alternative ``estimator="exposure"``, ``-sum(dh_k) / sum(E_k)``,
   reproduces the total momentum loss over the window instead; it weights the dense
   (late, low) end of the window most, and its noise telescopes (consecutive pairs
   share element sets, so only the chain end points count:
   ``sqrt(2 n_chains) sigma_h``). On the 97 shared histories, propagating one year
   from the 300 km crossing minus 365 d with the final-year C_B, the time weighting
   gives a median |error| of 5.6 d against 15.3 d for the exposure weighting (which
   predicts late: the final months carry most exposure and have the higher C_B).
   Set-level spikes are removed by re-pairing (cb_estimation) rather than by dropping
   pairs, so the chain stays intact.
7. **Uncertainty**: moving-block bootstrap (block length ~ n^(1/3), ``n_boot`` resamples,
   fixed seed) of the estimator for n >= 5 pairs (captures process variability and
   measurement noise); for fewer pairs ``sqrt(s_meas^2 + (s_proc C_B)^2 / n)`` with the
   measurement part of the chosen estimator.
8. **Convergence**: at least ``min_pairs`` pairs; decay significant
   (``-sum dh / (sqrt(2 n_chains) sigma_h) >= min_decay_snr``); ``0 < C_B <= cb_max``;
   relative sigma ``<= max_rel_sigma``. Otherwise ``converged=False`` with the reason.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd

from leonid_core.drag.estimation import InstantaneousCb
from leonid_core.drag.mean_elements import sma_chord_residual_km
from leonid_core.drag.robust import mad_sigma, running_median

REASON_MANOEUVRE = "manoeuvre"
REASON_MANOEUVRE_GUARD = "manoeuvre_guard"
REASON_NONPHYSICAL = "nonphysical"
REASON_OUTLIER = "outlier"
REASON_BEFORE_STEP = "before_level_step"

NOT_CONVERGED_NO_PAIRS = "no_pairs"
NOT_CONVERGED_TOO_FEW = "too_few_pairs"
NOT_CONVERGED_DECAY = "decay_not_significant"
NOT_CONVERGED_NONPHYSICAL = "nonphysical_estimate"
NOT_CONVERGED_UNCERTAIN = "too_uncertain"


@dataclass(frozen=True)
class CbFilterConfig:
    """Thresholds of the filter (see module doc for the rules)."""

    manoeuvre_z: float = 5.0
    manoeuvre_floor_km: float = 0.05
    manoeuvre_guard_days: float = 3.0
    cb_max_m2_per_kg: float = 1.0
    nonphysical_z: float = 4.0
    outlier_z: float = 4.0
    level_half_window: int = 10
    outlier_passes: int = 2
    default_process_scatter: float = 0.3
    step_z: float = 5.0
    step_min_ratio: float = 1.5
    step_min_pairs: int = 8
    min_pairs: int = 1
    min_decay_snr: float = 3.0
    max_rel_sigma: float = 0.5
    #: "time" (default: interval-weighted mean of the instantaneous values, the constant
    #: C_B that reproduces the time spent crossing the window's altitude band) or
    #: "exposure" (-sum dh / sum E, the total momentum loss); see module doc rule 6
    estimator: str = "time"
    n_boot: int = 200
    seed: int = 0
    #: floor on the per-set SMA noise [km] (TLE mean motion is printed to 1e-8 rev/day)
    min_sigma_sma_km: float = 0.002


@dataclass
class CbEstimate:
    """A windowed C_B estimate (all C_B in m^2/kg, times UTC MJD).

    ``cb_m2_per_kg`` / ``cb_sigma_m2_per_kg``: estimate and 1-sigma (NaN if no pairs).
    ``n_pairs_used``; ``n_pairs_rejected``: {reason: count} for pairs ending in the window
    (estimation-stage and filter reasons, and ``before_level_step``).
    ``converged`` and ``reason`` ('' when converged). ``cb_bstar_m2_per_kg``: median BSTAR
    conversion of the element sets in the window; ``cb_instantaneous_median_m2_per_kg``:
    median of the unfiltered instantaneous values in the window.
    """

    cb_m2_per_kg: float
    cb_sigma_m2_per_kg: float
    n_pairs_used: int
    n_pairs_rejected: dict
    converged: bool
    reason: str
    at_mjd: float
    lookback_days: float | None
    window_start_mjd: float
    segment_start_mjd: float
    n_level_steps: int
    decay_snr: float
    sigma_sma_km: float
    process_scatter: float
    cb_bstar_m2_per_kg: float
    cb_instantaneous_median_m2_per_kg: float
    n_sets_in_window: int
    n_sets_screened: dict = field(default_factory=dict)
    object_id: str = ""

    def to_dict(self) -> dict:
        """The fields as JSON values (numpy scalars converted, NaN as None)."""
        from leonid_core.jsonable import to_jsonable

        return to_jsonable(asdict(self), f"C_B estimate {self.object_id}", non_finite="null")


# --------------------------------------------------------------------------- helpers


def sigma_sma_km(inst: InstantaneousCb, at_mjd: float = np.inf, config: CbFilterConfig = CbFilterConfig()) -> float:
    """Robust per-element-set mean-SMA noise [km] from kept sets with epoch <= at_mjd."""
    s = inst.sets
    m = (s["status"] == "") & (s["epoch_mjd"] <= at_mjd)
    t = s.loc[m, "epoch_mjd"].to_numpy()
    a = s.loc[m, "a_km"].to_numpy()
    if t.size < 3:
        return np.nan
    r = sma_chord_residual_km(t, a)[1:-1]  # interior points: two-sided chords
    if r.size == 0:
        return np.nan
    return max(mad_sigma(r) / np.sqrt(1.5), config.min_sigma_sma_km)


def _exposure(p: pd.DataFrame) -> np.ndarray:
    """E_k = dt [s] * <rho |v_rel| h_hat.(r x v_rel)> / 2 [kg/s]; C_B,k = -dh_k / E_k."""
    return p["dt_days"].to_numpy() * 86400.0 * p["torque_mean_kg_s2"].to_numpy() / 2.0


# --------------------------------------------------------------------------- flagging


def flag_pairs(
    inst: InstantaneousCb, at_mjd: float | None = None, config: CbFilterConfig = CbFilterConfig()
) -> pd.DataFrame:
    """Pairs with ``t2 <= at_mjd`` (all pairs if None) with filter columns added.

    Added columns: ``exposure_kg_s`` (E_k), ``sigma_meas_m2_per_kg``, ``level_m2_per_kg``
    (running level), ``z`` (standardised residual), ``filter_reason`` ('' accepted; else
    the estimation-stage ``reject_reason`` or a filter reason). ``attrs`` carries
    ``sigma_sma_km``, ``sigma_h_m2_s`` and ``process_scatter``.
    """
    at = np.inf if at_mjd is None else float(at_mjd)
    p = inst.pairs.loc[inst.pairs["t2_mjd"] <= at].copy().reset_index(drop=True)
    s_a = sigma_sma_km(inst, at, config)
    reason = p["reject_reason"].to_numpy().astype(object).copy()
    n = len(p)
    a_mean_km = 0.5 * (p["a1_km"].to_numpy() + p["a2_km"].to_numpy())
    early = inst.sets["epoch_mjd"].to_numpy() <= at
    h_mean = np.nanmedian(inst.sets["h_mean_m2_s"].to_numpy()[early]) if early.any() else np.nan
    sigma_h = h_mean * s_a / (2.0 * np.nanmedian(a_mean_km)) if n else np.nan
    E = _exposure(p)
    cb = p["cb_m2_per_kg"].to_numpy()
    with np.errstate(all="ignore"):
        s_meas = np.sqrt(2.0) * sigma_h / E
    p["exposure_kg_s"] = E
    p["sigma_meas_m2_per_kg"] = s_meas
    ok = reason == ""
    # 2. manoeuvres: SMA raises beyond noise
    if np.isfinite(s_a):
        thr = max(config.manoeuvre_z * np.sqrt(2.0) * s_a, config.manoeuvre_floor_km)
        man = ok & (p["da_km"].to_numpy() > thr)
        reason[man] = REASON_MANOEUVRE
        if np.any(man):
            t1, t2 = p["t1_mjd"].to_numpy(), p["t2_mjd"].to_numpy()
            g = config.manoeuvre_guard_days
            for k in np.flatnonzero(man):
                near = (t2 > t1[k] - g) & (t1 < t2[k] + g) & (reason == "")
                reason[near] = REASON_MANOEUVRE_GUARD
    # 3. non-physical
    ok = reason == ""
    lim = config.cb_max_m2_per_kg + config.nonphysical_z * np.nan_to_num(s_meas, nan=0.0)
    nonphys = ok & ((cb > lim) | (cb < -lim))
    reason[nonphys] = REASON_NONPHYSICAL
    # 4. outliers against a running level
    level = np.full(n, np.nan)
    z = np.full(n, np.nan)
    s_proc = config.default_process_scatter
    for _ in range(config.outlier_passes):
        ok = np.flatnonzero(reason == "")
        if ok.size < 5:
            break
        m = running_median(cb[ok], config.level_half_window, exclude_centre=True)
        snr = m / s_meas[ok]
        good = (snr > 5.0) & (cb[ok] > 0) & (m > 0)
        if np.sum(good) >= 10:
            s_proc = max(mad_sigma(np.log(cb[ok][good] / m[good])), 0.02)
        else:
            s_proc = config.default_process_scatter
        scale = np.sqrt(s_meas[ok] ** 2 + (s_proc * np.abs(m)) ** 2)
        zz = (cb[ok] - m) / scale
        level[ok] = m
        z[ok] = zz
        bad = np.abs(zz) > config.outlier_z
        if not np.any(bad):
            break
        reason[ok[bad]] = REASON_OUTLIER
    p["level_m2_per_kg"] = level
    p["z"] = z
    p["filter_reason"] = reason
    p.attrs.update(sigma_sma_km=float(s_a), sigma_h_m2_s=float(sigma_h), process_scatter=float(s_proc))
    return p


# --------------------------------------------------------------------------- steps


def detect_level_steps(cb: np.ndarray, config: CbFilterConfig = CbFilterConfig()) -> list[int]:
    """Indices i where a level step starts (segment boundary before element i), by binary
    segmentation with the Mann-Whitney rank statistic (robust to spikes and to the
    negative noise tail); see module doc rule 5. ``cb`` in time order."""
    cb = np.asarray(cb, float)
    steps: list[int] = []

    def split(lo: int, hi: int) -> None:
        x = cb[lo:hi]
        m = config.step_min_pairs
        if x.size < 2 * m:
            return
        ranks = pd.Series(x).rank().to_numpy()
        n = x.size
        ks = np.arange(m, n - m + 1)
        csum = np.cumsum(ranks)[ks - 1]
        u = csum - ks * (ks + 1) / 2.0
        mu = ks * (n - ks) / 2.0
        sd = np.sqrt(ks * (n - ks) * (n + 1) / 12.0)
        zs = (u - mu) / sd
        j = int(np.argmax(np.abs(zs)))
        k = int(ks[j])
        med1, med2 = np.median(x[:k]), np.median(x[k:])
        if abs(zs[j]) < config.step_z:
            return
        ratio = (max(med1, med2) / min(med1, med2)) if min(med1, med2) > 0 else np.inf
        if ratio < config.step_min_ratio:
            return
        steps.append(lo + k)
        split(lo, lo + k)
        split(lo + k, hi)

    split(0, cb.size)
    return sorted(steps)


# --------------------------------------------------------------------------- estimate


def _value(dh: np.ndarray, E: np.ndarray, dt: np.ndarray, kind: str) -> np.ndarray:
    """The estimator along the last axis: 'exposure' -sum(dh)/sum(E); 'time'
    sum(dt * (-dh/E)) / sum(dt)."""
    with np.errstate(all="ignore"):
        if kind == "time":
            return np.sum(dt * (-dh / E), axis=-1) / np.sum(dt, axis=-1)
        return -np.sum(dh, axis=-1) / np.sum(E, axis=-1)


def _n_chains(i1: np.ndarray, i2: np.ndarray) -> int:
    """Number of contiguous chains (pair k+1 starts where pair k ends)."""
    if i1.size == 0:
        return 0
    return int(1 + np.sum(i1[1:] != i2[:-1]))


def _block_bootstrap(dh, E, dt, config: CbFilterConfig) -> float:
    """Moving-block bootstrap sigma of the estimator (block length ~ n^(1/3))."""
    n = dh.size
    L = max(1, int(round(n ** (1.0 / 3.0))))
    nb = int(np.ceil(n / L))
    starts_all = np.arange(n - L + 1)
    rng = np.random.default_rng(config.seed)
    starts = rng.choice(starts_all, size=(config.n_boot, nb), replace=True)
    idx = (starts[:, :, None] + np.arange(L)[None, None, :]).reshape(config.n_boot, -1)[:, :n]
    est = _value(dh[idx], E[idx], dt[idx], config.estimator)
    return float(np.std(est[np.isfinite(est)], ddof=1))


def estimate_cb(
    inst: InstantaneousCb,
    at_mjd: float | None = None,
    lookback_days: float | None = None,
    config: CbFilterConfig = CbFilterConfig(),
) -> CbEstimate:
    """C_B estimate from the pairs ending in ``(at_mjd - lookback_days, at_mjd]``.

    ``at_mjd=None``: the last pair's end; ``lookback_days=None``: all data up to
    ``at_mjd``. Only pairs with ``t2 <= at_mjd`` are read (module doc). Never raises
    for lack of data: returns ``converged=False`` with the reason.
    """
    if at_mjd is None:
        at_mjd = float(inst.pairs["t2_mjd"].max()) if len(inst.pairs) else float(inst.sets["epoch_mjd"].max())
    at = float(at_mjd)
    if config.estimator not in ("exposure", "time"):
        raise ValueError(f"estimator must be 'exposure' or 'time', not {config.estimator!r}")
    if lookback_days is not None and not lookback_days > 0:
        raise ValueError(f"lookback_days must be > 0 or None, got {lookback_days!r}")
    start = -np.inf if lookback_days is None else at - float(lookback_days)
    p = flag_pairs(inst, at, config)
    s_a = p.attrs.get("sigma_sma_km", np.nan)
    sigma_h = p.attrs.get("sigma_h_m2_s", np.nan)
    s_proc = p.attrs.get("process_scatter", config.default_process_scatter)
    w = p.loc[p["t2_mjd"] > start].reset_index(drop=True)
    reason = w["filter_reason"].to_numpy().astype(object).copy()
    acc = np.flatnonzero(reason == "")
    steps = detect_level_steps(w["cb_m2_per_kg"].to_numpy()[acc], config) if acc.size else []
    seg_start = float(w["t1_mjd"].iat[acc[0]]) if acc.size else np.nan
    if steps:
        first = acc[steps[-1]]
        reason[acc[: steps[-1]]] = REASON_BEFORE_STEP
        acc = acc[steps[-1]:]
        seg_start = float(w["t1_mjd"].iat[first])
    rej = pd.Series(reason[reason != ""]).value_counts().to_dict()
    rej = {str(k): int(v) for k, v in rej.items()}

    sets = inst.sets
    in_win = (sets["epoch_mjd"] > start) & (sets["epoch_mjd"] <= at)
    screened = sets.loc[in_win & (sets["status"] != ""), "status"].value_counts().to_dict()
    cbb = sets.loc[in_win, "cb_bstar_m2_per_kg"].to_numpy()
    inst_cb = w.loc[w["reject_reason"] == "", "cb_m2_per_kg"].to_numpy()

    dh = w["dh_m2_s"].to_numpy()[acc]
    E = w["exposure_kg_s"].to_numpy()[acc]
    dt = w["dt_days"].to_numpy()[acc]
    n = int(acc.size)
    cb = float(_value(dh, E, dt, config.estimator)) if n else np.nan
    nch = _n_chains(w["i1"].to_numpy()[acc], w["i2"].to_numpy()[acc])
    if not n:
        s_meas = np.nan
    elif config.estimator == "time":  # no telescoping credit: per-pair noise, time-weighted
        s_meas = float(np.sqrt(np.sum((dt * np.sqrt(2.0) * sigma_h / E) ** 2)) / np.sum(dt))
    else:
        s_meas = float(np.sqrt(2.0 * nch) * sigma_h / np.sum(E))
    if n >= 5:
        sigma = _block_bootstrap(dh, E, dt, config)
    elif n:
        sigma = float(np.sqrt(s_meas**2 + (s_proc * cb) ** 2 / n))
    else:
        sigma = np.nan
    snr = float(-np.sum(dh) / (np.sqrt(2.0 * nch) * sigma_h)) if n and sigma_h > 0 else np.nan

    if n == 0:
        conv, why = False, NOT_CONVERGED_NO_PAIRS
    elif n < config.min_pairs:
        conv, why = False, NOT_CONVERGED_TOO_FEW
    elif not (np.isfinite(snr) and snr >= config.min_decay_snr):
        conv, why = False, NOT_CONVERGED_DECAY
    elif not (0.0 < cb <= config.cb_max_m2_per_kg):
        conv, why = False, NOT_CONVERGED_NONPHYSICAL
    elif not (sigma <= config.max_rel_sigma * cb):
        conv, why = False, NOT_CONVERGED_UNCERTAIN
    else:
        conv, why = True, ""
    return CbEstimate(
        cb_m2_per_kg=float(cb),
        cb_sigma_m2_per_kg=float(sigma),
        n_pairs_used=n,
        n_pairs_rejected=rej,
        converged=conv,
        reason=why,
        at_mjd=at,
        lookback_days=None if lookback_days is None else float(lookback_days),
        window_start_mjd=float(start) if np.isfinite(start) else (float(w["t1_mjd"].min()) if len(w) else np.nan),
        segment_start_mjd=seg_start,
        n_level_steps=len(steps),
        decay_snr=snr,
        sigma_sma_km=float(s_a),
        process_scatter=float(s_proc),
        cb_bstar_m2_per_kg=float(np.median(cbb)) if cbb.size else np.nan,
        cb_instantaneous_median_m2_per_kg=float(np.median(inst_cb)) if inst_cb.size else np.nan,
        n_sets_in_window=int(in_win.sum()),
        n_sets_screened={str(k): int(v) for k, v in screened.items()},
        object_id=inst.object_id,
    )


def running_cb(flagged: pd.DataFrame, lookback_days: float, estimator: str = "time") -> np.ndarray:
    """Trailing-window C_B at each pair's end epoch [m^2/kg] (for display), with the
    estimator of rule 6 (no step truncation) over the accepted pairs with t2 in
    ``(t2_k - lookback, t2_k]``. NaN where the window has no accepted pair. Uses
    :func:`flag_pairs` output (``t2_mjd`` ascending)."""
    t2 = flagged["t2_mjd"].to_numpy()
    acc = (flagged["filter_reason"] == "").to_numpy()
    dh = np.where(acc, flagged["dh_m2_s"].to_numpy(), 0.0)
    E = np.where(acc, flagged["exposure_kg_s"].to_numpy(), 0.0)
    if estimator == "time":
        dt = np.where(acc, flagged["dt_days"].to_numpy(), 0.0)
        with np.errstate(all="ignore"):
            num, den = np.where(acc, -dt * dh / E, 0.0), dt
    elif estimator == "exposure":
        num, den = -dh, E
    else:
        raise ValueError(f"estimator must be 'exposure' or 'time', not {estimator!r}")
    cn = np.concatenate([[0.0], np.cumsum(np.nan_to_num(num))])
    cd = np.concatenate([[0.0], np.cumsum(np.nan_to_num(den))])
    lo = np.searchsorted(t2, t2 - lookback_days, side="right")
    hi = np.arange(t2.size) + 1
    d = cd[hi] - cd[lo]
    with np.errstate(all="ignore"):
        out = (cn[hi] - cn[lo]) / d
    out[~(d > 0)] = np.nan
    return out

"""Ground truth for the backtest: when an object's mean SMA altitude fell below 300 km for good.

Inputs are one object's TLE history as arrays, epochs ascending: ``epoch_mjd`` [UTC MJD]
and ``alt_km`` = mean semi-major-axis altitude ``a - R_EARTH_KM`` [km] (from the TLE mean
motion by Kepler's third law, as the ingest derives it).

Rule 1, ``method='interpolated'`` (the history reaches below the threshold):

* Persistence: a set of element sets above the threshold counts only if it is a run of at
  least ``persist`` (default 2) *consecutive* element sets above it; a shorter run that lies
  between element sets below the threshold is treated as a cross-tagged or noisy set and
  ignored (counted in ``n_ignored_above``). Isolated below-threshold sets followed later by a
  persistent above run are not crossings either (counted in ``n_ignored_below``).
  A run at the very start of the history always counts.
* The crossing is the last downward crossing: between the last element set of the last
  counted above run (index ``i_above``) and the next element set (``i_below = i_above + 1``,
  below the threshold), interpolated linearly in time between their altitudes.

Rule 2, ``method='decay_date_fallback'`` (the history stops above the threshold, or its
only below sets are ignored isolated points at the end): the re-entry (SATCAT decay) epoch
``t_d`` anchors the exponential-atmosphere decay law. For a near-circular orbit in an
atmosphere ``rho ~ exp(-h/H)``, ``dh/dt ~ -exp(-h/H)``, so ``exp(h/H)`` falls linearly in
time and reaches ~0 at re-entry: ``h(t) = H ln(t_d - t) + b``. The scale height H [km] and
b are fitted by least squares to the element sets of the last ``fit_window_days`` (at least
``min_fit_points`` sets), and the crossing is ``t_d - exp((threshold - b) / H)``, clamped to
``[last epoch, t_d]``. If the fit is not physical (fewer than 2 usable sets, or H outside
``[h_min, h_max]`` = [10, 200] km, i.e. the tail is not decaying like an atmosphere would
make it), H is fixed at ``DEFAULT_SCALE_HEIGHT_KM`` and b is set from the last element
set alone. The time between 300 km and re-entry is a few days, so the fallback moves the
truth by much less than the lead time; it was checked on the shared histories by cutting
off their below-300-km element sets (see tests/test_truth.py).

The re-entry epoch: a SATCAT DECAY date is a calendar day; :func:`decay_date_to_mjd` takes
its middle (12:00 UTC), i.e. within +-0.5 day of the event.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from leonid_core.constants import DEORBIT_ALTITUDE_KM
from leonid_core.timeutil import to_mjd
from leonid_core.backtest.scenarios import DEFAULT_LEAD_DAYS  # start = truth - one year [days]

#: Nominal thermospheric density scale height near 300-400 km [km] (used only when the
#: fallback's fit is not physical; CIRA/MSIS scale heights there are ~40-70 km)
DEFAULT_SCALE_HEIGHT_KM = 50.0
#: Physical range accepted for a fitted scale height [km]
SCALE_HEIGHT_RANGE_KM = (10.0, 200.0)
#: Default window of the last element sets used by the fallback fit [days]
DEFAULT_FIT_WINDOW_DAYS = 21.0
#: Default minimum number of element sets in the fallback fit
DEFAULT_MIN_FIT_POINTS = 3


@dataclass(frozen=True)
class TruthResult:
    """The ground-truth deorbit epoch of one object.

    ``truth_mjd`` [UTC MJD]; ``method`` 'interpolated' | 'decay_date_fallback';
    ``i_above``/``i_below`` indices of the bracketing element sets (interpolated; for the
    fallback ``i_above`` is the last element set used and ``i_below`` is -1);
    ``n_ignored_above``/``n_ignored_below`` element sets ignored by the persistence rule;
    for the fallback: ``scale_height_km`` (fitted or default), ``n_fit_points``,
    ``scale_height_fitted`` (False when the default was used) and ``clamped`` (True when the
    estimate was clamped to [last epoch, decay epoch]); ``decay_mjd`` as given.
    """

    truth_mjd: float
    method: str
    i_above: int
    i_below: int
    n_ignored_above: int = 0
    n_ignored_below: int = 0
    scale_height_km: float = float("nan")
    n_fit_points: int = 0
    scale_height_fitted: bool = False
    clamped: bool = False
    decay_mjd: float = float("nan")


def decay_date_to_mjd(decay_date) -> float:
    """SATCAT DECAY date (ISO date string, date or datetime64) -> MJD at 12:00 UTC of that day."""
    mjd = to_mjd(decay_date)
    return float(np.floor(mjd)) + 0.5


def _validate(epoch_mjd, alt_km, label: str) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(epoch_mjd, dtype=float).reshape(-1)
    h = np.asarray(alt_km, dtype=float).reshape(-1)
    if t.shape != h.shape:
        raise ValueError(f"{label}: epoch_mjd ({t.size}) and alt_km ({h.size}) differ in length")
    if t.size == 0:
        raise ValueError(f"{label}: empty TLE history")
    bad = ~(np.isfinite(t) & np.isfinite(h))
    if bad.any():
        raise ValueError(f"{label}: non-finite epoch or altitude at element set {int(np.argmax(bad))}")
    if np.any(np.diff(t) < 0):
        i = int(np.argmax(np.diff(t) < 0))
        raise ValueError(f"{label}: epochs not ascending at element set {i + 1} ({t[i + 1]:.6f} < {t[i]:.6f})")
    return t, h


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index pairs (stop exclusive) of the True runs of a boolean array."""
    m = np.concatenate(([False], mask, [False])).astype(np.int8)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def find_truth(
    epoch_mjd,
    alt_km,
    decay_mjd: float | None = None,
    *,
    threshold_km: float = DEORBIT_ALTITUDE_KM,
    persist: int = 2,
    fit_window_days: float = DEFAULT_FIT_WINDOW_DAYS,
    min_fit_points: int = DEFAULT_MIN_FIT_POINTS,
    label: str = "object",
) -> TruthResult:
    """Epoch the mean SMA altitude fell below ``threshold_km`` for good (module doc, rules 1-2).

    ``decay_mjd`` (re-entry epoch, e.g. :func:`decay_date_to_mjd`) is required only when the
    history stops above the threshold; ``label`` (e.g. "NORAD 45857") names the object in
    errors. Raises ValueError if the history never was above the threshold (no crossing can
    be located), or if the fallback is needed without a usable decay epoch.
    """
    if int(persist) != persist or persist < 1:
        raise ValueError(f"persist must be a positive integer, got {persist!r}")
    t, h = _validate(epoch_mjd, alt_km, label)
    above = h >= threshold_km
    runs = _runs(above)
    if not runs:
        raise ValueError(f"{label}: every element set is below {threshold_km} km; no crossing to locate")
    counted = [(a, b) for (a, b) in runs if b - a >= persist or a == 0]
    if not counted:  # only short runs, none at the start: the longest run is the best we have
        counted = [max(runs, key=lambda r: r[1] - r[0])]
    last_start, last_stop = counted[-1]
    n_ign_above = int(sum(b - a for (a, b) in runs if a >= last_stop))
    below_after = np.flatnonzero(~above[last_stop:]).size
    # below sets before the last counted run are not crossings (object came back up)
    n_ign_below = int(np.flatnonzero(~above[:last_start]).size)

    if below_after > 0:
        ia, ib = last_stop - 1, last_stop
        h0, h1 = h[ia], h[ib]
        frac = (h0 - threshold_km) / (h0 - h1)  # h0 >= thr > h1, so 0 <= frac < 1
        truth = t[ia] + frac * (t[ib] - t[ia])
        return TruthResult(
            truth_mjd=float(truth),
            method="interpolated",
            i_above=int(ia),
            i_below=int(ib),
            n_ignored_above=n_ign_above,
            n_ignored_below=n_ign_below,
            decay_mjd=float("nan") if decay_mjd is None else float(decay_mjd),
        )

    # ---- fallback: the history stops above the threshold
    if decay_mjd is None or not np.isfinite(decay_mjd):
        raise ValueError(
            f"{label}: TLE history stops above {threshold_km} km (last {h[last_stop - 1]:.1f} km at MJD "
            f"{t[last_stop - 1]:.3f}); the decay-date fallback needs the re-entry epoch (decay_mjd)"
        )
    td = float(decay_mjd)
    i_last = last_stop - 1  # last counted element set (above the threshold)
    t_last, h_last = t[i_last], h[i_last]
    if not td > t_last:
        raise ValueError(
            f"{label}: decay epoch {td:.3f} is not after the last element set above {threshold_km} km "
            f"(MJD {t_last:.3f}, {h_last:.1f} km): the history and the decay date are inconsistent"
        )
    sel = np.arange(i_last + 1)
    sel = sel[above[: i_last + 1]]  # only element sets above the threshold
    in_win = sel[t[sel] >= t_last - fit_window_days]
    if in_win.size < min_fit_points:
        in_win = sel[-min_fit_points:]
    x = np.log(td - t[in_win])
    y = h[in_win]
    H = np.nan
    fitted = False
    if in_win.size >= 2 and np.ptp(x) > 0:
        H_fit, b_fit = np.polyfit(x, y, 1)
        if SCALE_HEIGHT_RANGE_KM[0] <= H_fit <= SCALE_HEIGHT_RANGE_KM[1]:
            H, b, fitted = float(H_fit), float(b_fit), True
    if not fitted:
        H = DEFAULT_SCALE_HEIGHT_KM
        b = h_last - H * np.log(td - t_last)
    est = td - np.exp((threshold_km - b) / H)
    clamped = not (t_last <= est <= td)
    est = float(np.clip(est, t_last, td))
    return TruthResult(
        truth_mjd=est,
        method="decay_date_fallback",
        i_above=int(i_last),
        i_below=-1,
        n_ignored_above=n_ign_above,
        n_ignored_below=n_ign_below,
        scale_height_km=float(H),
        n_fit_points=int(in_win.size),
        scale_height_fitted=bool(fitted),
        clamped=bool(clamped),
        decay_mjd=td,
    )


def start_state_index(epoch_mjd, truth_mjd: float, lead_days: float = DEFAULT_LEAD_DAYS) -> tuple[int, float]:
    """Index of the element set nearest at-or-before ``truth_mjd - lead_days`` and its offset.

    Returns ``(index, offset_days)`` with ``offset_days = (truth - lead) - epoch[index] >= 0``
    [days] (how much earlier than the nominal one-year point the start state is). Epochs must
    be ascending. Raises ValueError if no element set is that early.
    """
    t = np.asarray(epoch_mjd, dtype=float).reshape(-1)
    if t.size == 0:
        raise ValueError("empty TLE history")
    if np.any(np.diff(t) < 0):
        raise ValueError("epochs not ascending")
    target = float(truth_mjd) - float(lead_days)
    i = int(np.searchsorted(t, target, side="right")) - 1
    if i < 0:
        raise ValueError(
            f"no element set at or before truth - {lead_days:g} days (MJD {target:.3f}); history starts at MJD {t[0]:.3f}"
        )
    return i, float(target - t[i])

"""Ballistic coefficient C_B = Cd A / m [m^2/kg] from TLE histories.

Two estimates live here (the noisy trace is cleaned and reduced to one number by
:mod:`leonid_core.drag.filtering`):

1. **BSTAR conversion** (:func:`bstar_to_cb_m2_per_kg`): SGP4's fitted drag term,
   ``C_B = 2 B* / (R rho0)`` with ``R = 6375.135`` and ``rho0 = 2.461e-5`` (B* in
   1/earth-radii). Units: SGP4's reference density is 2.461e-5 kg/m^2 *per km* of
   radius (= 2.461e-8 kg/m^3), so ``R rho0 = 0.156892 kg/m^2`` per earth radius (the
   usually quoted 0.15696615 kg/(m^2 ER) uses R = 6378.135 km) and C_B comes out in
   m^2/kg: B* = 1e-4 /ER -> 1.27e-3 m^2/kg. Reading rho0 as kg/m^3 with R in metres
   would make every C_B 1000x too small (1.3e-6 m^2/kg for that B*), far from the
   instantaneous values.

2. **Instantaneous C_B per pair of successive element sets**
   (:func:`instantaneous_cb`). The physics, and why it is done this way:

   * Drag is the only force that changes the *mean* orbital angular momentum
     ``h = |r x v|`` secularly (J2 is conservative and has no secular effect on a or e).
     Its rate, exactly, is ``d|h|/dt = h_hat . (r x a_drag) = -1/2 C_B rho |v_rel|
     h_hat . (r x v_rel)`` with ``v_rel = v - omega_E x r`` (co-rotating atmosphere).
   * ``|h|`` is measured from each element set's own **mean elements**,
     ``h = sqrt(mu a (1 - e^2))`` with ``a`` SGP4's un-Kozai'd (Brouwer) mean
     semi-major axis, each at its own epoch. The drag change over ``[t1, t2]`` is
     ``h2(t2) - h1(t1)``. Osculating ``|r x v|`` from SGP4 states is *not* used by
     default: J2 short-period terms make it oscillate by ~1e-3 relative, several times
     the drag change between element sets a few days apart (the option
     ``momentum="osculating"`` exists to demonstrate this). Comparing TLE2 at t2 with
     TLE1 *propagated* to t2 would instead measure only the error of SGP4's own
     BSTAR drag model, not the drag.
   * The orbit flown between the epochs is sampled with SGP4 from the first element
     set **with its drag terms zeroed** (pure SGP4 gravity geometry: J2/J4 secular and
     short-period motion) and the *observed* mean-SMA decay is imposed on it: every
     sampled orbit is moved radially by the linear interpolation of the two mean SMAs
     (velocities rescaled accordingly). This avoids SGP4 drag blow-ups and the
     BSTAR-model error (BSTAR is often off by a factor 3-30) in the altitude at which
     the density is evaluated: the sampled radius is shifted by
     ``(a2 - a1)(t - t1)/(t2 - t1)`` and the speed scaled by ``sqrt(a1 / (a1 + shift))``.
     The SGP4 path includes the J2 short-period radius (its orbit mean lies ~4.6 km
     above the Brouwer mean a in LEO: ~7 % in density at 400 km), which is where the
     object flies; ``CbPairConfig.path="mean_kepler"`` samples the bare mean ellipse
     instead, for consistency studies with propagators that omit that term.
   * Sampling: whole orbits, ``samples_per_orbit`` (24: 1/24 orbit ~ 225 s at 90 min,
     enough for the day/night and perigee structure; trapezoid sums of a smooth periodic
     function converge fast: against 48 per orbit, the cold 30-object historical backtest
     moved by a median 0.013 d per prediction at 1.41x less CPU, bench/cost_per_object.py)
     per orbit, ``samples_per_orbit_near_circular`` (12) when the first set's mean
     eccentricity is below ``near_circular_ecc`` (0.003; a smooth integrand without a perigee
     peak: the C_B estimates stay within the floor 24 samples have against 48,
     bench/cb_sampling_convergence.py); every orbit in the interval up to
     ``max_orbits_per_pair`` (24), beyond that 24 whole orbits evenly spread over the
     interval (stratified sampling: caps the cost at 576 samples per pair while still
     sampling every ~7 h of a weekly gap, finer than the daily F10.7 and comparable to
     the 3-hour ap). NRLMSISE-00 with the actual space weather at every sample; all
     samples of a chunk of pairs go to pymsis in ONE call (SGP4 is one C-level
     ``sgp4_array`` call per pair over all its samples).
   * Estimates per pair (both are returned)::

       C_B       = -2 (h2 - h1) / (dt * <rho |v_rel| h_hat.(r x v_rel)>)     (exact drag torque)
       f_drag    = (h2 - h1) / (a_mean dt)                                   [m/s^2]
       C_B_wp    = -2 f_drag / (<rho> <v_rel^2>)                             (whitepaper form)

     The two agree for near-circular orbits; the first is the exact orbit average of
     the drag torque and stays unbiased when rho and v are correlated (eccentric
     orbits). ``cb_m2_per_kg`` is the first.

Interval and identity rules (every rejection is counted):

* **Short intervals**: element sets closer than ``min_interval_days`` (0.5 d) to the
  previously kept set are thinned (greedy, in epoch order; identical epochs included):
  over < 0.5 d the drag change is comparable to TLE noise and the sets are not
  independent fits. Counted as ``thinned_short_interval``.
* **Long intervals**: a pair longer than ``max_interval_days`` (21 d) is rejected
  (``interval_too_long``): the linear SMA interpolation used for the sampled path is
  no longer valid at low altitude (decay accelerates), and gaps that long are tracking
  outages (the shared histories have routine gaps up to ~10 d and outages of months).
* **Not the same object** (cross-tags, bad fits), on element sets: a set whose mean SMA
  departs from the chord through its two neighbours (one-sided extrapolation at the
  ends) by more than ``spike_z`` local robust sigmas and ``spike_floor_km``, and more
  than its neighbours do (a spike displaces their chords too), *and* one of whose
  two adjacent SMA steps is a rise beyond noise while its two neighbours agree (the
  step across the set matches the local decay rate, a running median), is
  ``sma_spike`` (repeated for up to ``spike_passes`` passes). Drag only lowers the
  SMA: a monotone fall that curves (accelerating decay at the end of life) is not a
  spike, and a persistent raise is a manoeuvre, left to cb_filter; chords across gaps
  > ``max_interval_days`` are not judged. A set whose orbital plane (mean i, RAAN
  with SGP4's secular node rate) disagrees with BOTH neighbours by more than
  ``max_plane_change_deg`` is ``plane_spike``. Such sets are removed and the pair is formed across them. A
  persistent plane change between consecutive kept sets rejects that pair
  (``plane_jump``: the tag switched objects or a plane change was flown).
  Persistent SMA *raises* (manoeuvres) are detected in :mod:`cb_filter`, which knows
  the noise level.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from leonid_core.constants import OMEGA_EARTH_RAD_S, R_EARTH_KM, SECONDS_PER_DAY
from leonid_core.drag.config import CbPairConfig
from leonid_core.drag.mean_elements import (
    JD_MJD0,
    mean_element_table,
    mean_kepler_states,
    osculating_h_m2_s,
    plane_angle_deg,
    read_satrecs,
    sma_chord_residual_km,
    zero_drag_satrec,
)
from leonid_core.drag.screening import SET_PLANE_SPIKE, SET_SMA_SPIKE, SET_THINNED, screen_element_sets
from leonid_core.dynamics.atmosphere import density_kg_m3
from leonid_core.dynamics.geodesy import inertial_to_geodetic
from leonid_core.spaceweather.source import SpaceWeatherSource

# per-pair rejection reasons produced here
REASON_INTERVAL_TOO_LONG = "interval_too_long"
REASON_PLANE_JUMP = "plane_jump"
REASON_SGP4_ERROR = "sgp4_error"
#: the pair's interval needs a day the space-weather file lacks (missing or quarantined row):
#: the pair is rejected, the object's other pairs are used
REASON_SPACE_WEATHER_GAP = "space_weather_gap"
#: margin after t2 covered by the gap check [days]: a pair shorter than one orbit samples one
#: whole orbit from t1 (at most ~0.07 d in LEO)
_GAP_MARGIN_DAYS = 0.1

@dataclass
class InstantaneousCb:
    """Result of :func:`instantaneous_cb`.

    ``sets``: one row per input element set (input order kept as column ``input_index``,
    rows sorted by epoch): ``epoch_mjd, a_km`` (SGP4 un-Kozai'd mean SMA, WGS-72),
    ``sma_alt_km`` (a - 6378.137 km), ``e, inc_deg, raan_deg, bstar_per_earth_radii,
    cb_bstar_m2_per_kg, h_mean_m2_s, sma_residual_km`` (vs neighbour chord),
    ``status`` ('' kept, else the screening reason) and the TLE ``line1, line2``.

    ``pairs``: one row per pair of consecutive kept sets: ``i1, i2`` (row positions in
    ``sets``), ``t1_mjd, t2_mjd, dt_days, mid_mjd, a1_km, a2_km, da_km,
    sma_alt_mid_km, dh_m2_s, rho_mean_kg_m3, v_rel2_mean_m2_s2, torque_mean_kg_s2``
    (<rho |v_rel| h_hat.(r x v_rel)>), ``f_drag_m_s2, cb_m2_per_kg,
    cb_whitepaper_m2_per_kg, cb_bstar_m2_per_kg`` (mean of the two sets),
    ``f107_mean_sfu, ap_mean, plane_change_deg, n_samples, reject_reason``
    ('' = computed; NaN physics columns otherwise).

    ``counts``: rejection/thinning counts by reason, plus ``n_sets``, ``n_pairs``.
    """

    sets: pd.DataFrame
    pairs: pd.DataFrame
    counts: dict = field(default_factory=dict)
    object_id: str = ""



# --------------------------------------------------------------------------- pair physics


def _sample_offsets_days(dt_days: np.ndarray, period_days: np.ndarray, config: CbPairConfig, cap=None,
                         ecc: np.ndarray | None = None):
    """Per pair: sample time offsets from t1 [days].

    Whole orbits of length P with ``samples_per_orbit`` mid-point samples each
    (``samples_per_orbit_near_circular`` where the pair's eccentricity ``ecc`` is below
    ``near_circular_ecc``; ``ecc`` None: ``samples_per_orbit`` everywhere); orbit starts evenly
    spread over [0, dt - P]; number of orbits = clip(floor(dt/P), 1, cap) (``cap``: per pair,
    default ``config.max_orbits_per_pair``).
    With floor(dt/P) <= cap the orbits tile the interval (up to < 1 orbit of overlap).
    """
    cap = config.max_orbits_per_pair if cap is None else cap
    n_orb = np.clip(np.floor(dt_days / period_days), 1, cap).astype(int)
    m = np.full(len(dt_days), config.samples_per_orbit, dtype=int)
    if ecc is not None:
        m[np.asarray(ecc, float) < config.near_circular_ecc] = config.samples_per_orbit_near_circular
    fracs = {k: (np.arange(k) + 0.5) / k for k in np.unique(m)}
    offsets = []
    for dt, p, nb, k in zip(dt_days, period_days, n_orb, m):
        starts = np.linspace(0.0, max(dt - p, 0.0), nb) if nb > 1 else np.array([max(dt - p, 0.0) / 2.0])
        offsets.append((starts[:, None] + fracs[k][None, :] * p).ravel())
    return offsets


def instantaneous_cb(
    line1,
    line2,
    space_weather: SpaceWeatherSource,
    *,
    epoch_mjd=None,
    config: CbPairConfig = CbPairConfig(),
    density_model=density_kg_m3,
    object_id: str = "",
    pair_cache: dict | None = None,
    coarse_before_mjd: float | None = None,
) -> InstantaneousCb:
    """Instantaneous C_B for every pair of successive (screened) element sets.

    Parameters
    ----------
    line1, line2 : sequences of str
        TLE lines of ONE object (any order; sorted by epoch here).
    space_weather : SpaceWeatherSource
        Drivers for NRLMSISE-00 at every path sample (coverage errors propagate). A source
        with gaps (``unusable_between``, e.g. a history with a quarantined day) rejects the
        pairs whose interval needs a missing day (``space_weather_gap``) instead of failing.
    epoch_mjd : array, optional
        Epochs [UTC MJD] as parsed elsewhere; checked against the lines (1 ms).
    config : CbPairConfig
    density_model : callable ``(mjd, lat_deg, lon_deg, alt_km, drivers) -> kg/m^3``
    object_id : str
        Used in error messages and carried on the result.
    pair_cache : dict, optional
        Pair physics already computed, keyed by the two element sets' TLE lines; filled
        with this call's pairs. Share one dict ONLY between calls with the same
        ``space_weather``, ``config`` and ``density_model`` (e.g. the history up to a
        start and the same history up to a later date): a pair's physics depends on
        nothing but its two element sets and those, so a cached pair is bit-identical to
        a recomputed one (tested) and each pair is sampled once.
    coarse_before_mjd : float, optional
        Pairs ending at or before this epoch [UTC MJD] are sampled on at most
        ``config.coarse_orbits_per_pair`` orbits instead of ``max_orbits_per_pair`` (the
        backtest set-up: pairs long before the start only enter the estimate through the
        noise and process-scatter levels, :mod:`leonid_core.drag.filtering`).

    Returns
    -------
    InstantaneousCb (see its docstring for the tables and units).
    """
    line1 = list(line1)
    line2 = list(line2)
    if len(line1) != len(line2):
        raise ValueError(f"{object_id}: {len(line1)} line-1 but {len(line2)} line-2 records")
    if config.path not in ("sgp4", "mean_kepler"):
        raise ValueError(f"path must be 'sgp4' or 'mean_kepler', not {config.path!r}")
    if config.momentum not in ("mean", "osculating"):
        raise ValueError(f"momentum must be 'mean' or 'osculating', not {config.momentum!r}")
    sats = read_satrecs(line1, line2, object_id)
    table = mean_element_table(sats)
    table.insert(0, "input_index", np.arange(len(table)))
    table["line1"] = [str(x) for x in line1]  # the sets themselves: pairs can be recomputed
    table["line2"] = [str(x) for x in line2]  # (recompute_pairs) without the history file
    if epoch_mjd is not None:
        ep = np.asarray(epoch_mjd, float)
        if ep.shape != (len(table),):
            raise ValueError(f"{object_id}: epoch_mjd has shape {ep.shape}, expected ({len(table)},)")
        bad = np.flatnonzero(np.abs(ep - table["epoch_mjd"].to_numpy()) > 1.0e-3 / SECONDS_PER_DAY)
        if bad.size:
            k = bad[0]
            raise ValueError(
                f"{object_id}: element set {k}: epoch_mjd {ep[k]:.8f} disagrees with its lines "
                f"({table['epoch_mjd'].iat[k]:.8f})"
            )
    order = np.argsort(table["epoch_mjd"].to_numpy(), kind="stable")
    table = table.iloc[order].reset_index(drop=True)
    sats = [sats[k] for k in order]
    status = screen_element_sets(table, config)
    table["sma_residual_km"] = np.nan
    kept = np.flatnonzero(status == "")
    if kept.size >= 3:
        table.loc[kept, "sma_residual_km"] = sma_chord_residual_km(
            table["epoch_mjd"].to_numpy()[kept], table["a_km"].to_numpy()[kept]
        )
    table["status"] = status

    counts = {"n_sets": int(len(table))}
    for reason in (SET_THINNED, SET_SMA_SPIKE, SET_PLANE_SPIKE):
        counts[reason] = int(np.sum(status == reason))

    i1, i2 = kept[:-1], kept[1:]
    pairs = _pair_frame(table, i1, i2)
    reason = np.full(len(pairs), "", dtype=object)
    reason[pairs["dt_days"].to_numpy() > config.max_interval_days] = REASON_INTERVAL_TOO_LONG
    plane_bad = (pairs["plane_change_deg"].to_numpy() > config.max_plane_change_deg) & (reason == "")
    reason[plane_bad] = REASON_PLANE_JUMP
    gap_check = getattr(space_weather, "unusable_between", None)
    if gap_check is not None and len(pairs):
        gap = gap_check(pairs["t1_mjd"].to_numpy(), pairs["t2_mjd"].to_numpy() + _GAP_MARGIN_DAYS) & (reason == "")
        reason[gap] = REASON_SPACE_WEATHER_GAP
    ok = np.flatnonzero(reason == "")
    if ok.size:
        t_end = table["epoch_mjd"].to_numpy()[i2[ok]]
        cap = np.where(t_end <= (-np.inf if coarse_before_mjd is None else coarse_before_mjd),
                       min(config.coarse_orbits_per_pair, config.max_orbits_per_pair), config.max_orbits_per_pair)
        phys, sgp4_bad = _cached_pair_physics(table, sats, i1[ok], i2[ok], space_weather, config, density_model,
                                              pair_cache, line1, line2, cap)
        for col, val in phys.items():
            pairs.loc[pairs.index[ok], col] = val
        reason[ok[sgp4_bad]] = REASON_SGP4_ERROR
        for col in phys:
            pairs.loc[pairs.index[ok[sgp4_bad]], col] = np.nan
    pairs["reject_reason"] = reason
    counts["n_pairs"] = int(len(pairs))
    for r in (REASON_INTERVAL_TOO_LONG, REASON_PLANE_JUMP, REASON_SGP4_ERROR):
        counts[r] = int(np.sum(reason == r))
    if np.any(reason == REASON_SPACE_WEATHER_GAP):  # only when it happens: clean runs keep their counts
        counts[REASON_SPACE_WEATHER_GAP] = int(np.sum(reason == REASON_SPACE_WEATHER_GAP))
    counts["n_pairs_computed"] = int(np.sum(reason == ""))
    return InstantaneousCb(sets=table, pairs=pairs, counts=counts, object_id=object_id)


def instantaneous_cb_from_frame(df: pd.DataFrame, space_weather: SpaceWeatherSource, **kw) -> InstantaneousCb:
    """:func:`instantaneous_cb` on a tidy TLE table with columns ``line1, line2`` and
    optionally ``epoch_mjd`` (checked) and ``norad_id`` (used as the object id)."""
    for col in ("line1", "line2"):
        if col not in df.columns:
            raise ValueError(f"TLE table has no column {col!r} (columns: {list(df.columns)})")
    if "object_id" not in kw and "norad_id" in df.columns and len(df):
        kw["object_id"] = str(df["norad_id"].iloc[0])
    ep = df["epoch_mjd"].to_numpy() if "epoch_mjd" in df.columns else None
    return instantaneous_cb(df["line1"].tolist(), df["line2"].tolist(), space_weather, epoch_mjd=ep, **kw)


def recompute_pairs(inst: InstantaneousCb, space_weather: SpaceWeatherSource, since_mjd: float, *,
                    config: CbPairConfig = CbPairConfig(), density_model=density_kg_m3) -> InstantaneousCb:
    """``inst`` with the physics of every computed pair ending after ``since_mjd`` (UTC MJD)
    recomputed against ``space_weather``: the same sets, screening, pairs and sampled paths
    (the sets' TLE lines), only the drivers of the density differ; every other pair is kept.
    With the space weather ``inst`` was computed with, the result equals ``inst``.

    Used for C_B "as known at the start" (:mod:`leonid_core.spaceweather.known_at_start`): only
    the pairs whose samples lie within 41 days of the start see the 81-day centred F10.7
    average reach past it, so only they need the drivers as known then."""
    pairs = inst.pairs
    sel = np.flatnonzero((pairs["t2_mjd"].to_numpy() > float(since_mjd))
                         & (pairs["reject_reason"] == "").to_numpy())
    if sel.size == 0:
        return inst
    sets = inst.sets
    if "line1" not in sets.columns or "line2" not in sets.columns:
        raise ValueError(f"{inst.object_id}: the element-set table has no TLE lines (an artefact of an older "
                         "version): recompute the C_B set-up (--refresh cb)")
    i1 = pairs["i1"].to_numpy()[sel].astype(np.int64)
    i2 = pairs["i2"].to_numpy()[sel].astype(np.int64)
    rows = np.unique(np.concatenate([i1, i2]))
    sub = sets.iloc[rows].reset_index(drop=True)
    sats = read_satrecs(sub["line1"], sub["line2"], inst.object_id)
    phys, bad = _pair_physics(sub, sats, np.searchsorted(rows, i1), np.searchsorted(rows, i2),
                              space_weather, config, density_model)
    if bad.any():  # the same lines and offsets as before: SGP4 cannot newly fail
        raise ValueError(f"{inst.object_id}: SGP4 failed recomputing {int(bad.sum())} pair(s) that computed before")
    out = pairs.copy()
    for col, val in phys.items():
        out.loc[out.index[sel], col] = val
    return InstantaneousCb(sets=sets, pairs=out, counts=dict(inst.counts), object_id=inst.object_id)


_PHYS_COLS = (
    "dh_m2_s", "rho_mean_kg_m3", "v_rel2_mean_m2_s2", "torque_mean_kg_s2", "f_drag_m_s2",
    "cb_m2_per_kg", "cb_whitepaper_m2_per_kg", "f107_mean_sfu", "ap_mean", "n_samples",
)


def _pair_frame(table: pd.DataFrame, i1: np.ndarray, i2: np.ndarray) -> pd.DataFrame:
    t = table["epoch_mjd"].to_numpy()
    a = table["a_km"].to_numpy()
    ang = plane_angle_deg(
        table["inc_deg"].to_numpy()[i1], table["raan_deg"].to_numpy()[i1],
        table["nodedot_deg_day"].to_numpy()[i1], t[i2] - t[i1],
        table["inc_deg"].to_numpy()[i2], table["raan_deg"].to_numpy()[i2],
    )
    cbb = table["cb_bstar_m2_per_kg"].to_numpy()
    df = pd.DataFrame(
        {
            "i1": i1, "i2": i2, "t1_mjd": t[i1], "t2_mjd": t[i2], "dt_days": t[i2] - t[i1],
            "mid_mjd": 0.5 * (t[i1] + t[i2]), "a1_km": a[i1], "a2_km": a[i2], "da_km": a[i2] - a[i1],
            "sma_alt_mid_km": 0.5 * (a[i1] + a[i2]) - R_EARTH_KM,
            "cb_bstar_m2_per_kg": 0.5 * (cbb[i1] + cbb[i2]), "plane_change_deg": ang,
        }
    )
    for col in _PHYS_COLS:
        df[col] = np.nan
    return df


def _cached_pair_physics(table, sats, i1, i2, space_weather, config, density_model, cache, line1, line2, cap):
    """:func:`_pair_physics` for the pairs not in ``cache`` (None: no cache); the rest copied.
    ``cap``: orbits per pair (part of the cache key)."""
    if cache is None:
        return _pair_physics(table, sats, i1, i2, space_weather, config, density_model, cap)
    src = table["input_index"].to_numpy()
    keys = [(line1[src[a]], line2[src[a]], line1[src[b]], line2[src[b]], int(c)) for a, b, c in zip(i1, i2, cap)]
    todo = np.array([k not in cache for k in keys], dtype=bool)
    if todo.any():
        new, bad = _pair_physics(table, sats, i1[todo], i2[todo], space_weather, config, density_model, cap[todo])
        for j, k in enumerate(np.flatnonzero(todo)):
            cache[keys[k]] = ({c: new[c][j] for c in _PHYS_COLS}, bool(bad[j]))
    cols = {c: np.array([cache[k][0][c] for k in keys], dtype=float) for c in _PHYS_COLS}
    return cols, np.array([cache[k][1] for k in keys], dtype=bool)


def _pair_physics(table, sats, i1, i2, space_weather, config, density_model, cap=None):
    """Vectorised physics for pairs (i1[k], i2[k]) in chunks; returns (columns, sgp4_bad).
    ``cap``: orbits per pair (default ``config.max_orbits_per_pair``)."""
    n = i1.size
    cap = np.full(n, config.max_orbits_per_pair) if cap is None else np.asarray(cap)
    cols = {c: np.full(n, np.nan) for c in _PHYS_COLS}
    sgp4_bad = np.zeros(n, dtype=bool)
    zero = {}
    for s0 in range(0, n, config.chunk_pairs):
        sl = slice(s0, min(n, s0 + config.chunk_pairs))
        out, bad = _pair_chunk(table, sats, i1[sl], i2[sl], space_weather, config, density_model, zero, cap[sl])
        for c in cols:
            cols[c][sl] = out[c]
        sgp4_bad[sl] = bad
    return cols, sgp4_bad


def _pair_chunk(table, sats, i1, i2, space_weather, config, density_model, zero_cache, cap):
    t = table["epoch_mjd"].to_numpy()
    a_km = table["a_km"].to_numpy()
    mu = sats[0].mu  # km^3/s^2 (WGS-72, consistent with SGP4's a)
    t1, t2 = t[i1], t[i2]
    dt = t2 - t1
    a1, a2 = a_km[i1], a_km[i2]
    period_days = 2.0 * np.pi * np.sqrt(a1**3 / mu) / SECONDS_PER_DAY
    offsets = _sample_offsets_days(dt, period_days, config, cap, table["e"].to_numpy()[i1])
    npair = i1.size
    sizes = np.array([o.size for o in offsets])
    pair_of = np.repeat(np.arange(npair), sizes)
    r = np.empty((sizes.sum(), 3))
    v = np.empty((sizes.sum(), 3))
    bad = np.zeros(npair, dtype=bool)
    pos = 0
    for k in range(npair):
        j = i1[k]
        off = offsets[k]
        if config.path == "mean_kepler":
            rr, vv = mean_kepler_states(sats[j], off * 1440.0)
        else:
            if j not in zero_cache:
                zero_cache[j] = zero_drag_satrec(sats[j])
            z = zero_cache[j]
            jd = np.full(off.size, z.jdsatepoch)
            fr = z.jdsatepochF + (t1[k] - (z.jdsatepoch - JD_MJD0 + z.jdsatepochF)) + off
            err, rr, vv = z.sgp4_array(jd, fr)
            if np.any(err != 0):
                bad[k] = True
        r[pos:pos + off.size] = rr
        v[pos:pos + off.size] = vv
        pos += off.size
    # impose the observed mean-SMA decay on the zero-drag path (whose mean SMA is a1
    # throughout): radial shift delta(t) = (a2 - a1) (t - t1)/dt, speed scaled by
    # sqrt(a1/(a1 + delta)) (vis-viva at fixed eccentricity)
    off_all = np.concatenate(offsets)
    t_s = t1[pair_of] + off_all
    delta = (a2 - a1)[pair_of] * off_all / dt[pair_of]
    rn = np.linalg.norm(r, axis=1)
    r = r * ((rn + delta) / rn)[:, None]
    v = v * np.sqrt(a1[pair_of] / (a1[pair_of] + delta))[:, None]
    # density along the corrected path, one pymsis call for the whole chunk
    lat, lon, alt = inertial_to_geodetic(r, t_s)
    drivers = space_weather.msis_inputs(t_s)
    rho = density_model(t_s, lat, lon, alt, drivers)
    w = np.array([0.0, 0.0, OMEGA_EARTH_RAD_S])
    r_m, v_ms = r * 1.0e3, v * 1.0e3
    v_rel = v_ms - np.cross(w, r_m)
    h_vec = np.cross(r_m, v_ms)
    h_hat = h_vec / np.linalg.norm(h_vec, axis=1)[:, None]
    vr = np.linalg.norm(v_rel, axis=1)
    torque = rho * vr * np.sum(h_hat * np.cross(r_m, v_rel), axis=1)

    def pmean(x):
        return np.bincount(pair_of, weights=x, minlength=npair) / sizes

    rho_m = pmean(rho)
    v2_m = pmean(vr**2)
    tq_m = pmean(torque)
    f107_m = pmean(np.broadcast_to(np.asarray(drivers.f107, float), t_s.shape))
    ap_m = pmean(np.broadcast_to(np.asarray(drivers.ap, float), t_s.shape + (7,))[:, 0])
    if config.momentum == "mean":
        h = table["h_mean_m2_s"].to_numpy()
        dh = h[i2] - h[i1]
    else:
        dh = np.array([osculating_h_m2_s(sats[b]) - osculating_h_m2_s(sats[a]) for a, b in zip(i1, i2)])
    dt_s = dt * SECONDS_PER_DAY
    a_mean_m = 0.5 * (a1 + a2) * 1.0e3
    f = dh / (a_mean_m * dt_s)
    out = {
        "dh_m2_s": dh,
        "rho_mean_kg_m3": rho_m,
        "v_rel2_mean_m2_s2": v2_m,
        "torque_mean_kg_s2": tq_m,
        "f_drag_m_s2": f,
        "cb_m2_per_kg": -2.0 * dh / (dt_s * tq_m),
        "cb_whitepaper_m2_per_kg": -2.0 * f / (rho_m * v2_m),
        "f107_mean_sfu": f107_m,
        "ap_mean": ap_m,
        "n_samples": sizes.astype(float),
    }
    return out, bad

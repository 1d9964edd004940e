"""Behaviour tests of leonid_core.drag.filtering on synthetic decays with known C_B.

The synthetic history is a circular orbit decaying in an exponential atmosphere,
``da/dt = -C_B(t) rho(a) sqrt(mu a)``, integrated finely; element sets are the true mean
SMA at irregular epochs plus Gaussian TLE noise; each pair's drag exposure is the exact
time integral of ``rho v^2 a / 2`` along the true path (what cb_estimation measures).
Spikes, manoeuvres and level changes are then injected where the physics puts them.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from leonid_core.drag.estimation import InstantaneousCb
from leonid_core.drag.filtering import (
    NOT_CONVERGED_DECAY,
    NOT_CONVERGED_NO_PAIRS,
    REASON_BEFORE_STEP,
    REASON_MANOEUVRE,
    REASON_NONPHYSICAL,
    REASON_OUTLIER,
    CbFilterConfig,
    detect_level_steps,
    estimate_cb,
    flag_pairs,
    running_cb,
)

MU = 3.986004418e14  # m^3/s^2
RE_KM = 6378.137


def synthetic(cb_of_t=lambda t: 0.02, days=400.0, alt0_km=450.0, sigma_a_km=0.02, seed=1,
              rho400=3e-12, scale_km=60.0, raise_at=None, raise_km=0.0):
    """InstantaneousCb-like tables for a synthetic decay (module doc)."""
    rng = np.random.default_rng(seed)
    step = 0.01
    tg = np.arange(0.0, days + step, step)
    a = np.empty_like(tg)
    tq = np.empty_like(tg)  # rho v^2 a [kg/s^2]
    a[0] = (RE_KM + alt0_km) * 1e3
    for k in range(tg.size):
        rho = rho400 * np.exp(-(a[k] / 1e3 - RE_KM - 400.0) / scale_km)
        tq[k] = rho * MU / a[k] * a[k]
        if k + 1 < tg.size:
            da = -cb_of_t(tg[k]) * rho * np.sqrt(MU * a[k]) * step * 86400.0
            a[k + 1] = a[k] + da + (raise_km * 1e3 if raise_at is not None and tg[k] < raise_at <= tg[k + 1] else 0.0)
    t = np.cumsum(rng.uniform(1.5, 3.5, size=int(days / 2.5) + 10))
    t = t[t < days - 0.5]
    a_obs = np.interp(t, tg, a) + rng.normal(0.0, sigma_a_km * 1e3, t.size)
    h = np.sqrt(MU * a_obs)
    ctq = np.concatenate([[0.0], np.cumsum(0.5 * (tq[1:] + tq[:-1]) * step * 86400.0)])
    ex = np.interp(t, tg, ctq)  # integral of rho v^2 a dt
    t0 = 60000.0
    sets = pd.DataFrame({
        "epoch_mjd": t0 + t, "a_km": a_obs / 1e3, "sma_alt_km": a_obs / 1e3 - RE_KM,
        "h_mean_m2_s": h, "cb_bstar_m2_per_kg": 0.3 * np.array([cb_of_t(x) for x in t]), "status": "",
    })
    i1, i2 = np.arange(t.size - 1), np.arange(1, t.size)
    dt = t[i2] - t[i1]
    torque = (ex[i2] - ex[i1]) / (dt * 86400.0)
    dh = h[i2] - h[i1]
    pairs = pd.DataFrame({
        "i1": i1, "i2": i2, "t1_mjd": t0 + t[i1], "t2_mjd": t0 + t[i2], "dt_days": dt,
        "a1_km": a_obs[i1] / 1e3, "a2_km": a_obs[i2] / 1e3, "da_km": (a_obs[i2] - a_obs[i1]) / 1e3,
        "dh_m2_s": dh, "torque_mean_kg_s2": torque,
        "cb_m2_per_kg": -2.0 * dh / (dt * 86400.0 * torque), "reject_reason": "",
    })
    return InstantaneousCb(sets=sets, pairs=pairs, counts={}, object_id="synthetic")


def _set_pair_cb(inst, k, factor):
    """Corrupt pair k's momentum change by ``factor`` (a pair-level spike)."""
    p = inst.pairs
    p.loc[k, "dh_m2_s"] *= factor
    p.loc[k, "cb_m2_per_kg"] *= factor


def test_clean_synthetic_recovers_cb_with_honest_sigma():
    inst = synthetic()
    for lookback in (30.0, 365.0, None):
        est = estimate_cb(inst, lookback_days=lookback)
        assert est.converged and est.reason == ""
        assert est.cb_m2_per_kg == pytest.approx(0.02, rel=0.02)
        assert abs(est.cb_m2_per_kg - 0.02) < 4 * est.cb_sigma_m2_per_kg
        assert est.n_pairs_rejected.get(REASON_OUTLIER, 0) <= 0.02 * est.n_pairs_used + 1
    est = estimate_cb(inst, lookback_days=365.0)
    assert est.sigma_sma_km == pytest.approx(0.02, rel=0.3)  # noise level recovered from the sets
    assert est.cb_bstar_m2_per_kg == pytest.approx(0.006)


def test_injected_spikes_are_rejected():
    inst = synthetic(seed=2)
    clean = estimate_cb(inst, lookback_days=365.0).cb_m2_per_kg
    rng = np.random.default_rng(5)
    k_spikes = rng.choice(np.arange(5, len(inst.pairs) - 5), size=12, replace=False)
    for j, k in enumerate(k_spikes):
        _set_pair_cb(inst, k, [8.0, -4.0, 0.1, 5.0][j % 4])
    naive = -inst.pairs["dh_m2_s"].sum() / (inst.pairs["dt_days"] * 86400 * inst.pairs["torque_mean_kg_s2"] / 2).sum()
    assert abs(naive / 0.02 - 1) > 0.1  # the spikes matter without filtering
    flagged = flag_pairs(inst)
    assert set(k_spikes) <= set(np.flatnonzero(flagged["filter_reason"].isin([REASON_OUTLIER, REASON_NONPHYSICAL])))
    est = estimate_cb(inst, lookback_days=365.0)
    assert est.converged
    assert est.cb_m2_per_kg == pytest.approx(clean, rel=0.03)
    assert est.cb_m2_per_kg == pytest.approx(0.02, rel=0.03)


def test_manoeuvre_raise_is_rejected():
    inst = synthetic(raise_at=200.0, raise_km=10.0, seed=3)
    flagged = flag_pairs(inst)
    man = flagged[flagged["filter_reason"] == REASON_MANOEUVRE]
    assert len(man) == 1
    assert man["t1_mjd"].iat[0] <= 60200.0 <= man["t2_mjd"].iat[0]
    est = estimate_cb(inst)
    assert est.converged and est.n_pairs_rejected[REASON_MANOEUVRE] == 1
    assert est.cb_m2_per_kg == pytest.approx(0.02, rel=0.02)
    # without the rule the raise would pull the estimate far down
    keep = inst.pairs
    naive = -keep["dh_m2_s"].sum() / (keep["dt_days"] * 86400 * keep["torque_mean_kg_s2"] / 2).sum()
    assert naive < 0.02 * 0.9


def test_level_step_uses_the_recent_segment():
    inst = synthetic(cb_of_t=lambda t: 0.01 if t < 250 else 0.025, seed=4)
    est = estimate_cb(inst)  # all data
    assert est.n_level_steps >= 1
    assert est.segment_start_mjd == pytest.approx(60250.0, abs=8.0)
    assert est.cb_m2_per_kg == pytest.approx(0.025, rel=0.04)
    assert est.n_pairs_rejected[REASON_BEFORE_STEP] > 50
    # a gentle 20 % drift is not a step
    drift = synthetic(cb_of_t=lambda t: 0.02 * (1 + 0.2 * t / 400), seed=4)
    assert detect_level_steps(flag_pairs(drift)["cb_m2_per_kg"].to_numpy()) == []


def test_window_uses_only_data_up_to_the_date():
    inst = synthetic(seed=6)
    at = 60250.0
    ref = estimate_cb(inst, at_mjd=at, lookback_days=30.0)
    # corrupt everything after the date: spikes, a manoeuvre, a level change
    p = inst.pairs
    late = p["t2_mjd"] > at
    p.loc[late, "dh_m2_s"] *= 3.0
    p.loc[late, "cb_m2_per_kg"] *= 3.0
    late_sets = inst.sets["epoch_mjd"] > at
    inst.sets.loc[late_sets, "a_km"] += 5.0
    inst.sets.loc[late_sets, "h_mean_m2_s"] *= 1.01
    inst.sets.loc[late_sets, "cb_bstar_m2_per_kg"] *= 10.0
    again = estimate_cb(inst, at_mjd=at, lookback_days=30.0)
    assert again.to_dict() == ref.to_dict()
    # and the window really is (at - 30, at]: n_pairs equals the pairs ending inside it
    inside = ((p["t2_mjd"] > at - 30.0) & (p["t2_mjd"] <= at)).sum()
    assert ref.n_pairs_used + sum(ref.n_pairs_rejected.values()) == inside
    assert ref.window_start_mjd == at - 30.0


def test_non_convergence_is_reported():
    # weak drag far below the SMA noise over a week: decay not significant
    weak = synthetic(alt0_km=800.0, sigma_a_km=0.2, days=60.0)
    est = estimate_cb(weak, lookback_days=7.0)
    assert not est.converged and est.reason == NOT_CONVERGED_DECAY
    empty = estimate_cb(synthetic(), at_mjd=60001.0, lookback_days=7.0)
    assert not empty.converged and empty.reason == NOT_CONVERGED_NO_PAIRS and empty.n_pairs_used == 0
    assert empty.to_dict()["cb_m2_per_kg"] is None  # NaN -> null in JSON
    with pytest.raises(ValueError, match="lookback_days"):
        estimate_cb(synthetic(), lookback_days=0.0)


def test_nonphysical_pair_values_are_rejected_but_noise_negatives_kept():
    inst = synthetic(alt0_km=560.0, sigma_a_km=0.03, seed=8)  # weak drag: some pairs negative
    flagged = flag_pairs(inst)
    neg_ok = (flagged["cb_m2_per_kg"] < 0) & (flagged["filter_reason"] == "")
    assert neg_ok.sum() >= 1  # the noise tail is kept (dropping it would bias C_B high)
    _set_pair_cb(inst, 40, 200.0)
    flagged = flag_pairs(inst, config=CbFilterConfig(outlier_z=1e9))
    assert flagged["filter_reason"].iat[40] == REASON_NONPHYSICAL
    est = estimate_cb(inst, lookback_days=365.0)
    assert est.cb_m2_per_kg == pytest.approx(0.02, rel=0.1)


def test_running_cb_matches_windowed_estimates():
    inst = synthetic(seed=9)
    fl = flag_pairs(inst)
    k = 100
    at = fl["t2_mjd"].iat[k]
    acc = (fl["filter_reason"] == "") & (fl["t2_mjd"] > at - 30) & (fl["t2_mjd"] <= at)
    direct = -fl.loc[acc, "dh_m2_s"].sum() / fl.loc[acc, "exposure_kg_s"].sum()
    assert running_cb(fl, 30.0, "exposure")[k] == pytest.approx(direct, rel=1e-12)
    w = fl.loc[acc, "dt_days"]
    direct_t = (w * fl.loc[acc, "cb_m2_per_kg"]).sum() / w.sum()
    assert running_cb(fl, 30.0)[k] == pytest.approx(direct_t, rel=1e-12)


def test_time_weighting_reproduces_the_time_to_cross_the_band():
    # C_B rising from 0.015 to 0.030 over 400 days. The time spent per altitude band is
    # proportional to 1/C_B, so the constant C_B that crosses the last year's band in
    # the same time is the time average of C_B(t) over that year.
    cb_t = lambda t: 0.015 + 0.015 * t / 400.0  # noqa: E731
    inst = synthetic(cb_of_t=cb_t, days=400.0, sigma_a_km=0.01, seed=11)
    at = inst.pairs["t2_mjd"].iat[-1]
    t_grid = np.linspace(at - 365.0 - 60000.0, at - 60000.0, 2001)
    time_mean = np.mean(cb_t(t_grid))
    est_t = estimate_cb(inst, at_mjd=at, lookback_days=365.0, config=CbFilterConfig(step_z=np.inf))
    est_e = estimate_cb(inst, at_mjd=at, lookback_days=365.0,
                        config=CbFilterConfig(step_z=np.inf, estimator="exposure"))
    assert est_t.cb_m2_per_kg == pytest.approx(time_mean, rel=0.02)
    assert est_e.cb_m2_per_kg > 1.05 * time_mean  # dense late months dominate the exposure
    with pytest.raises(ValueError, match="estimator"):
        estimate_cb(inst, config=CbFilterConfig(estimator="median"))

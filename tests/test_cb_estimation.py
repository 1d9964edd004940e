"""Physics tests of leonid_core.drag.estimation (BSTAR conversion, instantaneous C_B).

The synthetic decay test is end to end and independent of the estimator's own density
averaging: the "truth" is a Cowell integration (two-body + J2/J3/J4 + co-rotating drag with a
known C_B in an analytic exponential atmosphere), and the element sets are produced the
way real TLEs are -- an SGP4 least-squares fit (differential correction, BSTAR = 0) to
one orbit of that ephemeris around each epoch, exported as TLE text.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares
from sgp4.api import WGS72, Satrec
from sgp4.earth_gravity import wgs72
from sgp4.exporter import export_tle

from leonid_core.drag.estimation import (
    REASON_INTERVAL_TOO_LONG,
    REASON_PLANE_JUMP,
    CbPairConfig,
    instantaneous_cb,
    instantaneous_cb_from_frame,
)
from leonid_core.drag.mean_elements import bstar_to_cb_m2_per_kg
from leonid_core.drag.screening import SET_PLANE_SPIKE, SET_SMA_SPIKE, SET_THINNED
from leonid_core.constants import OMEGA_EARTH_RAD_S
from leonid_core.spaceweather.source import ConstantSpaceWeather

DATA = Path(__file__).parent / "data" / "cb"


# --------------------------------------------------------------------------- helpers


def read_3le(path: Path):
    """Minimal 3-line reader for test data (the project parser is leonid_core.elements.tle)."""
    lines = path.read_text().splitlines()
    l1 = [a for a, b in zip(lines, lines[1:]) if a.startswith("1 ") and b.startswith("2 ")]
    l2 = [b for a, b in zip(lines, lines[1:]) if a.startswith("1 ") and b.startswith("2 ")]
    return l1, l2


def checksum(line68: str) -> str:
    s = sum(int(c) if c.isdigit() else (1 if c == "-" else 0) for c in line68)
    return line68 + str(s % 10)


def edit_line2(line2: str, *, inc_deg=None, raan_deg=None, n_rev_day=None) -> str:
    body = line2[:68]
    if inc_deg is not None:
        body = body[:8] + f"{inc_deg:8.4f}" + body[16:]
    if raan_deg is not None:
        body = body[:17] + f"{raan_deg % 360.0:8.4f}" + body[25:]
    if n_rev_day is not None:
        body = body[:52] + f"{n_rev_day:11.8f}" + body[63:]
    return checksum(body)


# --------------------------------------------------------------------------- BSTAR


def test_bstar_conversion_hand_calculation():
    # C_B = 2 B* / (R rho0), R = 6375.135, rho0 = 2.461e-5 (kg/m^2 per km): R rho0 = 0.156892072 kg/m^2
    r_rho0 = 6375.135 * 2.461e-5
    assert r_rho0 == pytest.approx(0.156892072, rel=1e-8)
    assert bstar_to_cb_m2_per_kg(1.0e-4) == pytest.approx(2.0e-4 / 0.156892072, rel=1e-8)
    assert bstar_to_cb_m2_per_kg(1.0e-4) == pytest.approx(1.27476e-3, rel=1e-5)
    # the element set "28288-3" (B* = 2.8288e-4 /ER) -> 3.606e-3 m^2/kg; sign is kept
    np.testing.assert_allclose(
        bstar_to_cb_m2_per_kg([2.8288e-4, -1.0e-5]), [3.60605e-3, -1.27476e-4], rtol=1e-5
    )
    # a 1U CubeSat (Cd 2.2, 0.01 m^2, 1.33 kg) has C_B ~ 0.0165: its B* is ~1.3e-3 /ER
    assert bstar_to_cb_m2_per_kg(1.3e-3) == pytest.approx(0.0166, rel=0.01)


# --------------------------------------------------------------------------- synthetic decay

_MU, _RE, _J2, _J3, _J4 = wgs72.mu, wgs72.radiusearthkm, wgs72.j2, wgs72.j3, wgs72.j4
_F = 1.0 / 298.257223563
_RW = 6378.137
_E2 = _F * (2.0 - _F)
_H_KM, _RHO_REF, _H_REF = 50.0, 1.0e-11, 350.0


def _geodetic_alt_km(p, z):
    lat = math.atan2(z, p * (1.0 - _E2))
    for _ in range(5):
        s = math.sin(lat)
        n = _RW / math.sqrt(1.0 - _E2 * s * s)
        h = p / math.cos(lat) - n
        lat = math.atan2(z, p * (1.0 - _E2 * n / (n + h)))
    s, c = math.sin(lat), math.cos(lat)
    return p * c + z * s - _RW * _RW / (_RW / math.sqrt(1.0 - _E2 * s * s))


def _exp_density(mjd, lat, lon, alt_km, drivers):
    """Analytic exponential atmosphere in geodetic altitude (the estimator's density model)."""
    return _RHO_REF * np.exp(-(np.asarray(alt_km, float) - _H_REF) / _H_KM)


def _rhs(t, y, cb):
    x, yy, z, vx, vy, vz = y
    r2 = x * x + yy * yy + z * z
    r = math.sqrt(r2)
    k = -_MU / (r2 * r)
    fz = 1.5 * _J2 * _MU * _RE * _RE / (r2 * r2 * r)
    zr = 5.0 * z * z / r2
    ax, ay, az = k * x - fz * x * (1 - zr), k * yy - fz * yy * (1 - zr), k * z - fz * z * (3 - zr)
    # J3 and J4 zonals (SGP4 models their long-period/secular effects; the truth must have them)
    r7 = r2 * r2 * r2 * r
    z2 = z * z / r2
    f3 = -2.5 * _J3 * _MU * _RE**3 / r7
    ax, ay = ax + f3 * x * (3 * z - 7 * z * z2), ay + f3 * yy * (3 * z - 7 * z * z2)
    az += f3 * (6 * z * z - 7 * z * z * z2 - 0.6 * r2)
    f4 = 15.0 / 8.0 * _J4 * _MU * _RE**4 / r7
    g4 = 1 - 14 * z2 + 21 * z2 * z2
    ax, ay = ax + f4 * x * g4, ay + f4 * yy * g4
    az += f4 * z * (5 - 70.0 / 3.0 * z2 + 21 * z2 * z2)
    rho = _RHO_REF * math.exp(-(_geodetic_alt_km(math.hypot(x, yy), z) - _H_REF) / _H_KM) * 1e9  # kg/km^3
    vrx, vry, vrz = vx + OMEGA_EARTH_RAD_S * yy, vy - OMEGA_EARTH_RAD_S * x, vz
    vr = math.sqrt(vrx * vrx + vry * vry + vrz * vrz)
    d = -0.5 * cb * 1e-6 * rho * vr  # C_B m^2/kg -> km^2/kg
    return [vx, vy, vz, ax + d * vrx, ay + d * vry, az + d * vrz]


def _fitted_tles(cb, epochs_days, ecc=0.0011, n_rev_day=15.5):
    l2 = checksum(f"2 43155  97.4821 319.4260 {round(ecc * 1e7):07d} 347.0957  12.9998 {n_rev_day:11.8f} 98709"[:68])
    l1 = checksum("1 43155U 18004G   22194.82673462  .00000000  00000+0  00000+0 0  999")
    s0 = Satrec.twoline2rv(l1, l2)
    _, r0, v0 = s0.sgp4(s0.jdsatepoch, s0.jdsatepochF)
    t_end = (max(epochs_days) + 0.2) * 86400.0
    sol = solve_ivp(_rhs, (0.0, t_end), list(r0) + list(v0), args=(cb,), method="DOP853",
                    rtol=1e-11, atol=1e-9, dense_output=True)
    jd0 = s0.jdsatepoch + s0.jdsatepochF
    period_s = 2 * math.pi * math.sqrt((s0.a * _RE) ** 3 / _MU)
    out1, out2 = [], []
    for tk in epochs_days:
        ts = tk * 86400.0 + np.linspace(-period_s / 2, period_s / 2, 61)
        truth = sol.sol(ts)[:3].T
        ep = jd0 + tk

        def sat(p):
            n, ex, ey, inc, raan, lam = p
            e, w = math.hypot(ex, ey), math.atan2(ey, ex)
            s = Satrec()
            s.sgp4init(WGS72, "i", 43155, ep - 2433281.5, 0.0, 0.0, 0.0, e, w % (2 * math.pi), inc,
                       (lam - w) % (2 * math.pi), n, raan % (2 * math.pi))
            return s

        def res(p):
            s = sat(p)
            jd = np.full(ts.size, math.floor(ep - 0.5) + 0.5)
            _, r, _ = s.sgp4_array(jd, (ep - jd[0]) + (ts - tk * 86400.0) / 86400.0)
            return (r - truth).ravel()

        p0 = [s0.no_kozai, s0.ecco * math.cos(s0.argpo), s0.ecco * math.sin(s0.argpo), s0.inclo,
              s0.nodeo + s0.nodedot * tk * 1440, s0.mo + s0.argpo + (s0.mdot + s0.argpdot) * tk * 1440]
        fit = least_squares(res, p0, x_scale=[1e-5, 1e-4, 1e-4, 1e-4, 1e-4, 1e-3], xtol=1e-14, ftol=1e-14)
        assert np.sqrt(np.mean(fit.fun**2)) < 0.05  # km: SGP4 reproduces the J2 ephemeris
        a, b = export_tle(sat(fit.x))
        out1.append(a)
        out2.append(b)
    return out1, out2


@pytest.fixture(scope="module")
def synthetic_tles():
    return _fitted_tles(0.02, (0.5, 2.0, 3.5))


def test_synthetic_decay_recovers_known_cb(synthetic_tles):
    l1, l2 = synthetic_tles
    res = instantaneous_cb(l1, l2, ConstantSpaceWeather(), density_model=_exp_density, object_id="synthetic")
    p = res.pairs
    assert list(p["reject_reason"]) == ["", ""]
    assert np.all(p["da_km"] < -0.2)  # ~0.19 km/day of decay at 414 km
    np.testing.assert_allclose(p["cb_m2_per_kg"], 0.02, rtol=0.01)
    np.testing.assert_allclose(p["cb_whitepaper_m2_per_kg"], 0.02, rtol=0.01)
    # drag acceleration f = (1/a) dh/dt vs the analytic -1/2 C_B rho v^2 at the mean altitude
    assert np.all(p["f_drag_m_s2"] < 0)
    f_expected = -0.5 * 0.02 * p["rho_mean_kg_m3"] * p["v_rel2_mean_m2_s2"]
    np.testing.assert_allclose(p["f_drag_m_s2"], f_expected, rtol=0.03)


def test_osculating_momentum_is_swamped_by_j2_short_period_terms(synthetic_tles):
    l1, l2 = synthetic_tles
    res = instantaneous_cb(l1, l2, ConstantSpaceWeather(), density_model=_exp_density,
                           config=CbPairConfig(momentum="osculating"))
    err = np.abs(res.pairs["cb_m2_per_kg"].to_numpy() / 0.02 - 1.0)
    assert np.all(err > 1.0)  # |r x v| at the epochs oscillates by far more than drag changes it


def test_eccentric_orbit_torque_form_recovers_cb():
    # e = 0.02: density at perigee (~275 km) is ~15x that at apogee; rho and v correlate
    l1, l2 = _fitted_tles(0.02, (0.5, 2.0), ecc=0.02, n_rev_day=15.5)
    res = instantaneous_cb(l1, l2, ConstantSpaceWeather(), density_model=_exp_density)
    p = res.pairs
    np.testing.assert_allclose(p["cb_m2_per_kg"], 0.02, rtol=0.01)
    # the product-of-means form <rho><v^2> under-weights the fast, dense perigee: biased high
    wp = p["cb_whitepaper_m2_per_kg"].to_numpy()
    assert np.all(wp > p["cb_m2_per_kg"].to_numpy()) and np.all(np.abs(wp / 0.02 - 1) < 0.03)


# --------------------------------------------------------------------------- screening


@pytest.fixture(scope="module")
def excerpt():
    return read_3le(DATA / "43155_excerpt.tle")


def _sw():
    return ConstantSpaceWeather(f107_sfu=150.0, ap=10.0)


def _small(excerpt, n=30, start=10):
    l1, l2 = excerpt
    return l1[start:start + n], l2[start:start + n]


def test_cross_tagged_set_is_removed_and_paired_across(excerpt):
    l1, l2 = _small(excerpt)
    base = instantaneous_cb(l1, l2, _sw())
    assert (base.sets["status"] == "").all()
    k = 12
    inc, raan = float(l2[k][8:16]), float(l2[k][17:25])
    bad2 = list(l2)
    bad2[k] = edit_line2(l2[k], inc_deg=inc - 0.6, raan_deg=raan + 3.0)  # another object's plane
    res = instantaneous_cb(l1, bad2, _sw())
    assert res.sets["status"].iat[k] == SET_PLANE_SPIKE
    assert res.counts[SET_PLANE_SPIKE] == 1
    p = res.pairs
    assert len(p) == len(base.pairs) - 1
    bridged = p[(p["i1"] == k - 1) & (p["i2"] == k + 1)]
    assert len(bridged) == 1 and bridged["reject_reason"].iat[0] == ""
    # the bridged pair equals the momentum change of the two original pairs
    b = base.pairs
    dh_two = b.loc[b["i1"].isin([k - 1, k]), "dh_m2_s"].sum()
    assert bridged["dh_m2_s"].iat[0] == pytest.approx(dh_two, rel=1e-9)


def test_sma_spike_is_removed(excerpt):
    l1, l2 = _small(excerpt)
    k = 7
    n = float(l2[k][52:63])
    bad2 = list(l2)
    bad2[k] = edit_line2(l2[k], n_rev_day=n * (1 - 1.5 * 3.0 / 6880.0))  # SMA +3 km (dn/n = -3/2 da/a)
    res = instantaneous_cb(l1, bad2, _sw())
    assert res.sets["status"].iat[k] == SET_SMA_SPIKE
    assert (res.sets["status"].drop(index=k) == "").all()


def test_persistent_plane_change_rejects_the_pair(excerpt):
    l1, l2 = _small(excerpt)
    k = 15
    bad2 = list(l2[:k]) + [edit_line2(x, raan_deg=float(x[17:25]) + 1.0) for x in l2[k:]]
    res = instantaneous_cb(l1, bad2, _sw())
    p = res.pairs
    jump = p[p["reject_reason"] == REASON_PLANE_JUMP]
    assert len(jump) == 1 and int(jump["i2"].iat[0]) == k
    assert res.counts[REASON_PLANE_JUMP] == 1
    assert (res.sets["status"] == "").all()


def test_short_intervals_thinned_and_long_intervals_rejected(excerpt):
    l1, l2 = excerpt
    t = np.array([float(x[18:32]) for x in l1])  # YYDDD.DDDDDDDD; same year within a slice
    # a slice with a > 21 day gap exists in the excerpt (weekly cadence with outages)
    res = instantaneous_cb(l1[:60], l2[:60], _sw())
    long = res.pairs["dt_days"] > 21.0
    assert (res.pairs.loc[long, "reject_reason"] == REASON_INTERVAL_TOO_LONG).all()
    assert res.counts[REASON_INTERVAL_TOO_LONG] == int(long.sum())
    assert np.all(np.isnan(res.pairs.loc[long, "cb_m2_per_kg"]))
    # duplicate an element set 0.1 day later (re-fit): it is thinned and counted
    k = 5
    s = Satrec.twoline2rv(l1[k], l2[k])
    s2 = Satrec()
    s2.sgp4init(WGS72, "i", s.satnum, s.jdsatepoch + s.jdsatepochF - 2433281.5 + 0.1, s.bstar, 0.0, 0.0,
                s.ecco, s.argpo, s.inclo, s.mo, s.no_kozai, s.nodeo)
    a, b = export_tle(s2)
    res2 = instantaneous_cb(l1[:12] + [a], l2[:12] + [b], _sw())
    assert res2.counts[SET_THINNED] == 1
    assert res2.sets.loc[res2.sets["input_index"] == 12, "status"].iat[0] == SET_THINNED
    assert t.size == len(l1)


def test_input_errors_name_the_object(excerpt):
    l1, l2 = _small(excerpt, n=5)
    with pytest.raises(ValueError, match="OBJ-1.*line-1"):
        instantaneous_cb(l1, l2[:-1], _sw(), object_id="OBJ-1")
    with pytest.raises(ValueError, match="OBJ-2: element set 2: epoch_mjd"):
        s = [Satrec.twoline2rv(a, b) for a, b in zip(l1, l2)]
        ep = np.array([x.jdsatepoch + x.jdsatepochF - 2400000.5 for x in s])
        ep[2] += 0.01
        instantaneous_cb(l1, l2, _sw(), epoch_mjd=ep, object_id="OBJ-2")
    with pytest.raises(ValueError, match="momentum"):
        instantaneous_cb(l1, l2, _sw(), config=CbPairConfig(momentum="both"))


# --------------------------------------------------------------------------- real data


def test_real_excerpt_gives_plausible_cb():
    from leonid_core.drag.filtering import estimate_cb
    from leonid_core.spaceweather.celestrak_format import load_space_weather
    from leonid_core.spaceweather.history import HistoricalSpaceWeather
    from leonid_core.elements.history import parse_history_file

    df, report = parse_history_file(DATA / "43155_excerpt.tle", "3le")
    assert len(df) == 100
    sw = HistoricalSpaceWeather(load_space_weather(DATA / "SW-All_2022-11_2024-10.csv"))
    inst = instantaneous_cb_from_frame(df, sw)
    assert inst.object_id == "43155"
    ok = inst.pairs["reject_reason"] == ""
    assert ok.sum() >= 80
    # instantaneous values: mostly physical, density and speed in the LEO range
    cb = inst.pairs.loc[ok, "cb_m2_per_kg"]
    assert 0.001 < cb.median() < 0.2
    assert (inst.pairs.loc[ok, "v_rel2_mean_m2_s2"].between(7.0e3**2, 8.0e3**2)).all()
    assert (inst.pairs.loc[ok, "rho_mean_kg_m3"].between(1e-14, 1e-9)).all()
    for lookback in (30.0, 365.0, None):
        est = estimate_cb(inst, lookback_days=lookback)
        assert est.converged, est
        assert 0.001 < est.cb_m2_per_kg < 0.2
        assert 0 < est.cb_sigma_m2_per_kg < 0.5 * est.cb_m2_per_kg
    # BSTAR-derived C_B is a different (SGP4-fitted) quantity: same order, not equal
    assert 0.01 < est.cb_bstar_m2_per_kg / est.cb_m2_per_kg < 3.0


def test_cli_json_window_and_causality(capsys):
    import json

    from flows.cli import main

    sw = str(DATA / "SW-All_2022-11_2024-10.csv")
    args = ["cb", "--history", str(DATA / "43155_excerpt.tle"), "--at", "2024-03-01", "--lookback-days", "30",
            "--space-weather-file", sw, "--json"]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["norad_id"] == 43155 and out["at"] == "2024-03-01T00:00:00Z"
    assert out["converged"] is True
    assert 0.001 < out["cb_m2_per_kg"] < 0.2 and 0 < out["cb_sigma_m2_per_kg"] < out["cb_m2_per_kg"]
    assert 0 < out["cb_bstar_m2_per_kg"] < out["cb_m2_per_kg"]
    assert out["n_pairs_used"] >= 3 and out["n_pairs_rejected_total"] == sum(out["n_pairs_rejected"].values())
    assert out["ingest"]["n_sets_up_to_at"] < out["ingest"]["n_ok"] == 100  # later sets not read
    # no data in the window -> not converged, exit status 3, null estimate
    assert main(args[:4] + ["2021-01-01"] + args[5:]) == 1  # before the first element set: error
    assert "fewer than 2 element sets" in capsys.readouterr().err
    assert main(["cb", "--history", str(DATA / "43155_excerpt.tle"), "--at", "2024-09-01", "--lookback-days",
                 "7", "--space-weather-file", sw, "--json"]) == 3
    out = json.loads(capsys.readouterr().out)
    assert out["converged"] is False and out["reason"] == "no_pairs" and out["cb_m2_per_kg"] is None


def test_persistent_raise_is_not_a_spike(excerpt):
    # a manoeuvre (+4 km from set 15 on) must survive screening so cb_filter can see it
    l1, l2 = _small(excerpt)
    k = 15
    bad2 = list(l2[:k]) + [edit_line2(x, n_rev_day=float(x[52:63]) * (1 - 1.5 * 4.0 / 6880.0)) for x in l2[k:]]
    res = instantaneous_cb(l1, bad2, _sw())
    assert (res.sets["status"] == "").all()
    p = res.pairs
    assert p.loc[p["i2"] == k, "da_km"].iat[0] > 2.5  # +4 km minus a week of decay


def test_mean_kepler_path_sits_below_the_sgp4_path(excerpt):
    # SGP4's orbit-mean radius is ~4.6 km above the Brouwer mean a (J2 short-period
    # terms): on the mean ellipse the density is higher, so C_B comes out lower
    l1, l2 = _small(excerpt, n=8)
    a = instantaneous_cb(l1, l2, _sw())
    b = instantaneous_cb(l1, l2, _sw(), config=CbPairConfig(path="mean_kepler"))
    ratio = (b.pairs["rho_mean_kg_m3"] / a.pairs["rho_mean_kg_m3"]).to_numpy()
    assert np.all((ratio > 1.03) & (ratio < 1.15))
    np.testing.assert_allclose(b.pairs["cb_m2_per_kg"] * ratio, a.pairs["cb_m2_per_kg"], rtol=0.02)


def test_pair_cache_samples_each_pair_once_and_changes_nothing(excerpt):
    # the backtest set-up computes the history up to the start and up to the truth: with one
    # shared cache the common pairs are sampled once, and both results are bit-identical to
    # independent calls (a pair's physics depends only on its two element sets)
    l1, l2 = _small(excerpt, n=16)
    calls = []

    def counting_density(t, lat, lon, alt, drivers):
        from leonid_core.dynamics.atmosphere import density_kg_m3

        calls.append(np.size(t))
        return density_kg_m3(t, lat, lon, alt, drivers)

    short_ref = instantaneous_cb(l1[:10], l2[:10], _sw())
    long_ref = instantaneous_cb(l1, l2, _sw())
    cache: dict = {}
    short = instantaneous_cb(l1[:10], l2[:10], _sw(), pair_cache=cache, density_model=counting_density)
    n_short = sum(calls)
    long = instantaneous_cb(l1, l2, _sw(), pair_cache=cache, density_model=counting_density)
    n_long = sum(calls) - n_short
    pd_testing = pytest.importorskip("pandas").testing
    pd_testing.assert_frame_equal(short.pairs, short_ref.pairs)
    pd_testing.assert_frame_equal(long.pairs, long_ref.pairs)
    assert long.counts == long_ref.counts
    # only the pairs after the short history's end were sampled the second time
    new_pairs = long_ref.pairs["t1_mjd"] >= short_ref.pairs["t2_mjd"].max()
    assert n_long == long_ref.pairs.loc[new_pairs, "n_samples"].sum() > 0
    assert n_short == short_ref.pairs["n_samples"].sum()


def test_coarse_sampling_of_old_pairs_only(excerpt):
    # pairs ending at or before coarse_before_mjd: at most coarse_orbits_per_pair orbits; the rest as before
    l1, l2 = _small(excerpt, n=16)
    ref = instantaneous_cb(l1, l2, _sw())
    cut = float(ref.pairs["t2_mjd"].iloc[7])
    res = instantaneous_cb(l1, l2, _sw(), coarse_before_mjd=cut, pair_cache={})
    old = (ref.pairs["t2_mjd"] <= cut).to_numpy()
    cfg = CbPairConfig()
    assert (res.pairs["n_samples"][old] <= cfg.coarse_orbits_per_pair * cfg.samples_per_orbit).all()
    assert (ref.pairs["n_samples"][old] > cfg.coarse_orbits_per_pair * cfg.samples_per_orbit).any()
    pd_testing = pytest.importorskip("pandas").testing
    pd_testing.assert_frame_equal(res.pairs[~old], ref.pairs[~old])
    # the coarse C_B of a pair is the same physics on fewer orbits: close to the full one
    np.testing.assert_allclose(res.pairs["cb_m2_per_kg"][old], ref.pairs["cb_m2_per_kg"][old], rtol=0.05)


def test_near_circular_pairs_on_12_samples_per_orbit_match_the_dense_rule():
    """The reduced per-orbit quadrature (12 samples for e < 0.003) against 48 per orbit on
    real pairs with real space weather: per-pair C_B within 2e-3 (median 3e-4; measured on 27
    objects' 10,139 near-circular pairs: median 1.6e-4, max 5.2e-3, bench/cb_sampling_convergence.py),
    the filtered estimate within 3e-4; the pairs take 12 samples per orbit, the dense rule 48."""
    from dataclasses import replace

    from leonid_core.drag.filtering import estimate_cb
    from leonid_core.elements.history import parse_history_file
    from leonid_core.spaceweather.celestrak_format import load_space_weather
    from leonid_core.spaceweather.history import HistoricalSpaceWeather

    df, _ = parse_history_file(DATA / "43155_excerpt.tle", "3le")
    sw = HistoricalSpaceWeather(load_space_weather(DATA / "SW-All_2022-11_2024-10.csv"))
    cfg = CbPairConfig()
    assert cfg.samples_per_orbit_near_circular == 12 and cfg.near_circular_ecc == 0.003
    dense = replace(cfg, samples_per_orbit=48, samples_per_orbit_near_circular=48)
    a = instantaneous_cb_from_frame(df, sw)
    b = instantaneous_cb_from_frame(df, sw, config=dense)
    ok = (a.pairs["reject_reason"] == "").to_numpy()
    assert ok.sum() >= 80 and (a.sets["e"] < 0.003).all()
    assert (a.pairs["n_samples"][ok] % 12 == 0).all()
    np.testing.assert_array_equal(b.pairs["n_samples"][ok], 4 * a.pairs["n_samples"][ok])
    rel = np.abs(a.pairs["cb_m2_per_kg"][ok].to_numpy() / b.pairs["cb_m2_per_kg"][ok].to_numpy() - 1.0)
    assert np.median(rel) < 3e-4 and rel.max() < 2e-3, (np.median(rel), rel.max())
    for lookback in (30.0, 365.0):
        ea, eb = estimate_cb(a, lookback_days=lookback), estimate_cb(b, lookback_days=lookback)
        assert abs(ea.cb_m2_per_kg / eb.cb_m2_per_kg - 1.0) < 3e-4


def test_eccentric_pairs_keep_the_full_samples_per_orbit():
    # e = 0.02 (perigee peak): 24 per orbit; the same pairs with a circular-orbit bound above 0.02 take 12
    from dataclasses import replace

    l1, l2 = _fitted_tles(0.02, (0.5, 2.0), ecc=0.02, n_rev_day=15.5)
    cfg = CbPairConfig()
    res = instantaneous_cb(l1, l2, ConstantSpaceWeather(), density_model=_exp_density)
    low = instantaneous_cb(l1, l2, ConstantSpaceWeather(), density_model=_exp_density,
                           config=replace(cfg, near_circular_ecc=0.05))
    n_orb = res.pairs["n_samples"].to_numpy() / cfg.samples_per_orbit
    assert np.all(n_orb == np.round(n_orb)) and np.all(n_orb >= 1)
    np.testing.assert_array_equal(low.pairs["n_samples"].to_numpy(), n_orb * cfg.samples_per_orbit_near_circular)

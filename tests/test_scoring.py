"""Scoring numerics against hand-computed cases and independent references (scipy, quadrature)."""

import numpy as np
import pytest
import scipy.stats

from leonid_core.backtest import scoring as S

MJD0 = 60000.0  # realistic epoch magnitude to exercise precision



def crps_pairwise(x, y):
    """Reference CRPS [days] by the whitepaper's literal O(n^2) double sum, per object row."""
    n = x.shape[-1]
    term1 = np.mean(np.abs(x - y[..., None]), axis=-1)
    term2 = np.sum(np.abs(x[..., :, None] - x[..., None, :]), axis=(-2, -1)) / (2.0 * n**2)
    return term1 - term2

def crps_by_quadrature(x, y):
    """Independent CRPS definition: integral of (F_ens(t) - 1{t >= y})^2 dt, evaluated exactly
    on the piecewise-constant grid of the sorted cases and the truth."""
    x = np.sort(np.asarray(x, float))
    pts = np.sort(np.concatenate([x, [y]]))
    total = 0.0
    for a, b in zip(pts[:-1], pts[1:]):
        mid = 0.5 * (a + b)
        F = np.mean(x <= mid)
        H = 1.0 if mid >= y else 0.0
        total += (F - H) ** 2 * (b - a)
    return total


# ---------------------------------------------------------------- CRPS
@pytest.mark.parametrize(
    "x, y, expected",
    [
        ([1.0, 2.0, 3.0], 2.0, 2.0 / 3.0 - 8.0 / 18.0),  # 2/3 - 4/9 = 2/9
        ([0.0, 10.0], 0.0, 5.0 - 20.0 / 8.0),  # 2.5
        ([1.0, 2.0, 3.0], 10.0, 8.0 - 4.0 / 9.0),  # 68/9, truth outside the ensemble
        ([4.0, 4.0, 4.0, 4.0], 1.0, 3.0),  # degenerate ensemble = absolute error
    ],
)
def test_crps_hand_computed(x, y, expected):
    got = S.crps_empirical(MJD0 + np.array(x), MJD0 + y)
    assert got == pytest.approx(expected, abs=1e-9)
    assert crps_by_quadrature(x, y) == pytest.approx(expected, abs=1e-12)


def test_crps_single_case_is_absolute_error():
    x = MJD0 + np.array([[3.5], [-7.25], [0.0]])
    y = MJD0 + np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(S.crps_empirical(x, y), np.abs(x[:, 0] - y), atol=1e-9)


def test_crps_sorted_equals_double_sum_and_quadrature():
    rng = np.random.default_rng(1)
    x = MJD0 + rng.normal(0, 30, size=(6, 37))
    y = MJD0 + rng.normal(0, 40, size=6)
    fast = S.crps_empirical(x, y)
    np.testing.assert_allclose(fast, crps_pairwise(x, y), rtol=1e-10, atol=1e-8)
    ref = [crps_by_quadrature(x[k] - MJD0, y[k] - MJD0) for k in range(6)]
    np.testing.assert_allclose(fast, ref, rtol=1e-9, atol=1e-8)


def test_crps_invariances_and_minimum():
    rng = np.random.default_rng(2)
    x = rng.normal(0, 5, 21)
    c = S.crps_empirical(x, 1.3)
    assert S.crps_empirical(rng.permutation(x), 1.3) == pytest.approx(c, rel=1e-12)
    assert S.crps_empirical(x + MJD0, 1.3 + MJD0) == pytest.approx(c, rel=1e-9)
    assert S.crps_empirical(2 * x, 2.6) == pytest.approx(2 * c, rel=1e-12)  # units scale linearly
    assert c >= 0
    # CRPS never exceeds the mean absolute error (the spread term is a reward)
    assert c <= np.mean(np.abs(x - 1.3))


def test_errors_sign_convention():
    # predicted later than truth -> the object decayed earlier -> positive error
    e = S.errors_days(MJD0 + np.array([10.0, -5.0]), MJD0)
    np.testing.assert_allclose(e, [10.0, -5.0])
    assert S.median_error_days(MJD0 + np.array([1.0, 2.0, 9.0]), MJD0 + 5.0) == pytest.approx(-3.0)


def test_rank_percentile_counts_ties_as_below_or_equal():
    assert S.rank_percentile([1.0, 2.0, 2.0, 3.0], 2.0) == pytest.approx(0.75)
    assert S.rank_percentile([1.0, 2.0, 3.0], 0.5) == 0.0
    assert S.rank_percentile([1.0, 2.0, 3.0], 3.0) == 1.0
    np.testing.assert_allclose(S.rank_percentile([[1, 2, 3, 4], [5, 6, 7, 8]], [2.5, 9]), [0.5, 1.0])


def test_shape_mismatch_and_nan_are_errors():
    with pytest.raises(ValueError, match="does not match"):
        S.crps_empirical(np.zeros((3, 4)), np.zeros(2))
    with pytest.raises(ValueError, match="apply_censoring"):
        S.crps_empirical([1.0, np.nan], 0.0)
    with pytest.raises(ValueError, match="no cases"):
        S.rank_percentile(np.zeros((2, 0)), [0.0, 0.0])


# ---------------------------------------------------------------- censoring
def test_censoring_fills_counts_and_bounds():
    rng = np.random.default_rng(3)
    start, dur = MJD0, 600.0
    truth = start + 365.0
    true_x = truth + rng.normal(150, 80, 41)  # some cases beyond start + 600
    c = start + dur
    x = np.where(true_x > c, np.nan, true_x)
    n_nan = int(np.isnan(x).sum())
    assert 3 <= n_nan < 20
    cp = S.apply_censoring(x, c, truth)
    assert int(cp.n_censored) == n_nan
    assert np.all(cp.predicted_mjd[cp.censored] == c)
    # rank percentile exact, median exact (< half censored), CRPS a lower bound
    assert S.rank_percentile(cp.predicted_mjd, truth) == S.rank_percentile(true_x, truth)
    assert S.median_error_days(cp.predicted_mjd, truth) == pytest.approx(S.median_error_days(true_x, truth))
    assert S.crps_empirical(cp.predicted_mjd, truth) < S.crps_empirical(true_x, truth)


def test_censoring_rejects_inconsistent_input():
    with pytest.raises(ValueError, match="not after the truth"):
        S.apply_censoring([np.nan, 1.0], 5.0, truth_mjd=6.0)
    with pytest.raises(ValueError, match="later than the censoring epoch"):
        S.apply_censoring([7.0, 1.0], 5.0)


# ---------------------------------------------------------------- bootstrap
def test_bootstrap_reproducible_with_seed():
    rng = np.random.default_rng(4)
    x = MJD0 + rng.normal(0, 20, size=(5, 21))
    y = MJD0 + rng.normal(0, 20, size=5)
    a = S.bootstrap_scores(x, y, 100, rng=np.random.default_rng(42))
    b = S.bootstrap_scores(x, y, 100, rng=42)
    c = S.bootstrap_scores(x, y, 100, rng=43)
    for f in ("crps_days", "median_error_days", "rank_percentile"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
        assert not np.array_equal(getattr(a, f), getattr(c, f))
        assert getattr(a, f).shape == (5,)


def test_bootstrap_expectations():
    # E[CRPS of a resample] = CRPS + D/(2n), D = (1/n^2) sum_ij |x_i - x_j|; E[percentile] = percentile
    rng = np.random.default_rng(5)
    x = rng.normal(0, 10, 21)
    y = 4.0
    n = x.size
    D = np.mean(np.abs(x[:, None] - x[None, :]))
    bs = S.bootstrap_scores(x, y, n_boot=20000, rng=6)
    assert float(bs.crps_days) == pytest.approx(S.crps_empirical(x, y) + D / (2 * n), rel=0.01)
    assert float(bs.rank_percentile) == pytest.approx(float(S.rank_percentile(x, y)), abs=0.005)
    # a degenerate ensemble has nothing to resample
    d = S.bootstrap_scores(np.full(7, 3.0), 1.0, 50, rng=1)
    assert float(d.crps_days) == pytest.approx(2.0) and float(d.median_error_days) == pytest.approx(2.0)


def test_bootstrap_rejects_bad_n_boot():
    with pytest.raises(ValueError):
        S.bootstrap_scores([1.0, 2.0], 1.0, n_boot=0, rng=1)


# ---------------------------------------------------------------- ensemble
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cvm_matches_scipy(seed):
    rng = np.random.default_rng(seed)
    p = rng.beta(2.0, 3.0, size=57)
    assert S.cramer_von_mises(p) == pytest.approx(scipy.stats.cramervonmises(p, "uniform").statistic, rel=1e-12)
    # discrete percentiles k/21 as produced by 21-case ensembles, with ties
    q = rng.integers(0, 22, size=40) / 21.0
    assert S.cramer_von_mises(q) == pytest.approx(scipy.stats.cramervonmises(q, "uniform").statistic, rel=1e-12)


def test_cvm_minimum_for_perfectly_spread_percentiles():
    m = 20
    p = (2 * np.arange(1, m + 1) - 1) / (2 * m)
    assert S.cramer_von_mises(p) == pytest.approx(1 / (12 * m))
    assert S.cramer_von_mises(np.zeros(m)) > S.cramer_von_mises(p)


def test_calibration_ecdf_and_histogram():
    x, y = S.calibration_ecdf([0.9, 0.5, 0.1, 0.5])
    np.testing.assert_allclose(x, [0.1, 0.5, 0.9])
    np.testing.assert_allclose(y, [0.25, 0.75, 1.0])
    counts, edges = S.percentile_histogram([0.0, 0.05, 0.5, 1.0, 1.0], bins=10)
    assert counts.sum() == 5 and counts[0] == 2 and counts[5] == 1 and counts[-1] == 2
    np.testing.assert_allclose(edges, np.linspace(0, 1, 11))
    with pytest.raises(ValueError):
        S.percentile_histogram([1.2])


def test_summarise_uses_true_remaining_lifetime():
    crps = np.array([2.0, 4.0, 6.0, 8.0, 100.0])
    med = np.array([-1.0, 0.0, 3.0, 5.0, 50.0])
    pct = np.array([0.1, 0.3, 0.5, 0.7, 0.9])
    s = S.summarise({"crps_days": crps, "median_error_days": med, "rank_percentile": pct})
    assert s.median_crps_days == 6.0
    assert s.median_crps_pct == pytest.approx(100 * 6.0 / 365.0)
    assert s.p90_crps_days == pytest.approx(8.0 + 0.6 * 92.0)  # linear interpolation at 90 %
    assert s.median_error_days == 3.0
    assert s.cvm == pytest.approx(scipy.stats.cramervonmises(pct, "uniform").statistic)
    assert s.n_objects == 5 and s.remaining_lifetime == "default_365_days"
    life = np.array([100.0, 200.0, 365.0, 400.0, 1000.0])
    truth = MJD0 + life
    s2 = S.summarise({"crps_days": crps, "median_error_days": med, "rank_percentile": pct,
                      "truth_mjd": truth, "start_mjd": np.full(5, MJD0)})
    assert s2.median_crps_pct == pytest.approx(np.median(100 * crps / life))
    assert s2.remaining_lifetime == "truth_minus_start"
    d = s2.as_dict()
    for key in ("median_crps_days", "median_crps_pct", "p90_crps_days", "median_error_days", "cvm", "n_objects"):
        assert key in d


def test_score_objects_end_to_end_with_censoring_and_per_object_seeds():
    rng = np.random.default_rng(7)
    m, n = 6, 21
    start = MJD0 + np.arange(m) * 10.0
    truth = start + 365.0
    pred = truth[:, None] + rng.normal(0, 20, size=(m, n))
    pred[2, 5] = np.nan  # never deorbited within the maximum duration
    with pytest.raises(ValueError, match="max_duration_days"):
        S.score_objects(pred, truth, start)
    seeds = [11, 12, 13, 14, 15, 16]
    sc = S.score_objects(pred, truth, start, max_duration_days=730.0, n_boot=100, bootstrap_seeds=seeds)
    assert sc.n_censored.tolist() == [0, 0, 1, 0, 0, 0]
    assert sc.crps_days.shape == (m,) and sc.n_cases == n
    np.testing.assert_allclose(sc.nominal_error_days[[0, 1]], pred[[0, 1], 0] - truth[[0, 1]])
    # per-object seeds: an object's scores do not depend on the other objects scored with it
    sub = S.score_objects(pred[3:], truth[3:], start[3:], max_duration_days=730.0, bootstrap_seeds=seeds[3:])
    np.testing.assert_array_equal(sub.crps_days, sc.crps_days[3:])
    summ = S.summarise(sc)
    assert summ.n_censored_cases == 1 and summ.n_objects_with_censored == 1
    assert summ.remaining_lifetime == "truth_minus_start"
    assert summ.median_crps_days == pytest.approx(np.median(sc.crps_days))


def test_an_object_whose_cases_are_all_censored_scores_without_numpy_warnings():
    """Every case of one object still above 300 km at its censor epoch (after the truth): it is
    scored at the censor epoch, and no 'All-NaN slice' RuntimeWarning is emitted on the way."""
    import warnings

    import pandas as pd

    from leonid_core.backtest.report import prediction_matrix, score_predictions

    n = 4
    rows = []
    for nid, pred, cens, status in ((1, [np.nan] * n, [60200.0] * n, "max_duration"),
                                    (2, [60090.0, 60070.0, 60100.0, 60110.0], [np.nan] * n, "deorbited")):
        rows.append(pd.DataFrame({"norad_id": nid, "case": np.arange(n), "scenario": "historical",
                                  "dispersion": 0.1, "predicted_mjd": pred, "censor_mjd": cens,
                                  "status": status, "truth_mjd": 60080.0, "start_mjd": 59715.0,
                                  "cb_m2_per_kg": 0.02}))
    pred = pd.concat(rows, ignore_index=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ids, x, n_cens, _, _ = prediction_matrix(pred)
        table, _ = score_predictions(pred, n_boot=5)
    assert list(ids) == [1, 2] and list(n_cens) == [n, 0]
    assert np.all(x[0] == 60200.0) and np.array_equal(x[1], [60090.0, 60070.0, 60100.0, 60110.0])
    assert table["crps_days"].iloc[0] == pytest.approx(120.0)

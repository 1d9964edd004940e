"""The robust statistics shared by C_B screening and filtering, against pandas / scipy references."""

import numpy as np
import pandas as pd
import pytest
from scipy.stats import median_abs_deviation

from leonid_core.drag.robust import MAD_TO_SIGMA, mad_sigma, running_mad_sigma, running_median


def _data(n=200, seed=3):
    x = np.random.default_rng(seed).normal(2.0, 0.5, n)
    x[[5, 17, 90]] = np.nan
    return x


def test_mad_sigma_matches_scipy_and_estimates_sigma():
    x = _data(20_000)
    ref = median_abs_deviation(x, nan_policy="omit") * MAD_TO_SIGMA
    assert mad_sigma(x) == pytest.approx(ref, rel=1e-12)
    assert mad_sigma(x) == pytest.approx(0.5, rel=0.03)
    assert np.isnan(mad_sigma([np.nan]))


@pytest.mark.parametrize("half", [1, 4, 25])
def test_running_median_matches_pandas_centred_rolling(half):
    x = _data()
    ref = pd.Series(x).rolling(2 * half + 1, center=True, min_periods=1).median().to_numpy()
    np.testing.assert_allclose(running_median(x, half), ref, rtol=0, atol=1e-12)


def test_running_median_without_the_centre():
    x = np.array([1.0, 100.0, 3.0, 4.0, 5.0])
    # windows of 3 without the centre: {100}, {1,3}, {100,4}, {3,5}, {4}
    np.testing.assert_allclose(running_median(x, 1, exclude_centre=True), [100.0, 2.0, 52.0, 4.0, 4.0])


def test_running_mad_sigma_is_the_windowed_mad():
    x = _data(120)
    half = 5
    got = running_mad_sigma(x, half)
    for i in range(x.size):
        w = x[max(0, i - half): i + half + 1]
        assert got[i] == pytest.approx(MAD_TO_SIGMA * median_abs_deviation(w, nan_policy="omit"), rel=1e-12)

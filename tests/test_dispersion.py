"""Monte Carlo case sampling: distributions (vs scipy), nominal case, seeds."""

import os
import subprocess
import sys
import zlib

import numpy as np
import pytest
import scipy.stats

from leonid_core.backtest import dispersion as D


@pytest.mark.parametrize("method", ["random", "sobol_random", "latin_hypercube"])
def test_scale_is_log_uniform_and_log_symmetric(method):
    d = 0.25
    c = D.sample_cases(31134, "historical", 2000, d, sample_method=method)
    s = c.scale[1:]
    assert c.scale.shape == (2001,) and c.flux_k.shape == (2001,)
    assert s.min() >= 1 / (1 + d) and s.max() <= 1 + d
    # ln s ~ U(-ln(1+d), ln(1+d)): median ~ 0 and symmetric
    L = np.log(1 + d)
    assert abs(np.median(np.log(s))) < 0.05 * L
    assert abs(np.mean(np.log(s))) < 0.05 * L
    ks = scipy.stats.kstest(s, scipy.stats.loguniform(1 / (1 + d), 1 + d).cdf)
    assert ks.pvalue > 0.01
    # the draws fill the range (both ends within 1 % of the bounds)
    assert np.log(s).min() < -0.98 * L and np.log(s).max() > 0.98 * L


def test_nominal_case_and_zero_dispersion():
    for scen in D.SCENARIOS:
        c = D.sample_cases(43118, scen, 20, 0.08)
        assert c.n_cases == 21
        assert c.scale[0] == 1.0 and c.flux_k[0] == 0.0
        assert np.all(c.scale[1:] != 1.0)
    z = D.sample_cases(43118, "perfect", 20, 0.0)
    np.testing.assert_array_equal(z.scale, np.ones(21))
    np.testing.assert_array_equal(z.flux_k, np.zeros(21))
    # d = 0 still disperses the forecast flux in the predictive scenario
    zp = D.sample_cases(43118, "predictive", 100, 0.0)
    np.testing.assert_array_equal(zp.scale, np.ones(101))
    assert np.std(zp.flux_k[1:]) > 0.5
    assert D.sample_cases(43118, "perfect", 0, 0.08).scale.tolist() == [1.0]


def test_flux_multiples_standard_normal_only_in_predictive():
    c = D.sample_cases(39770, "predictive", 2000, 0.1, sample_method="random")
    ks = scipy.stats.kstest(c.flux_k[1:], scipy.stats.norm.cdf)
    assert ks.pvalue > 0.01
    # independent of the drag scale
    assert abs(np.corrcoef(np.log(c.scale[1:]), c.flux_k[1:])[0, 1]) < 0.1
    for scen in ("perfect", "historical"):
        np.testing.assert_array_equal(D.sample_cases(39770, scen, 50, 0.1).flux_k, np.zeros(51))


def test_reproducible_and_distinct_per_object_and_scenario():
    a = D.sample_cases(45857, "predictive", 100, 0.1)
    b = D.sample_cases(45857, "predictive", 100, 0.1)
    np.testing.assert_array_equal(a.scale, b.scale)
    np.testing.assert_array_equal(a.flux_k, b.flux_k)
    other_obj = D.sample_cases(45858, "predictive", 100, 0.1)
    other_scen = D.sample_cases(45857, "historical", 100, 0.1)
    other_seed = D.sample_cases(45857, "predictive", 100, 0.1, seed=1)
    for o in (other_obj, other_scen, other_seed):
        assert not np.allclose(o.scale[1:], a.scale[1:])
    assert a.seed == zlib.crc32(b"45857:predictive:0")


def test_seed_is_stable_across_processes():
    code = (
        "from leonid_core.backtest.dispersion import sample_cases;"
        "c = sample_cases(31134, 'predictive', 20, 0.08);"
        "print(repr(c.scale.tolist())); print(repr(c.flux_k.tolist()))"
    )
    env = dict(os.environ, PYTHONHASHSEED="12345")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    here = D.sample_cases(31134, "predictive", 20, 0.08)
    lines = out.strip().splitlines()
    assert eval(lines[0]) == here.scale.tolist()
    assert eval(lines[1]) == here.flux_k.tolist()


def test_common_random_numbers_across_dispersion():
    # the percentiles do not depend on d: ln(s) / ln(1 + d) is the same draw for every d
    a = D.sample_cases(42000, "perfect", 20, 0.05)
    b = D.sample_cases(42000, "perfect", 20, 0.30)
    np.testing.assert_allclose(np.log(a.scale) / np.log(1.05), np.log(b.scale) / np.log(1.30), atol=1e-9)


def test_bad_arguments():
    with pytest.raises(ValueError, match="scenario"):
        D.sample_cases(1, "optimistic", 20, 0.1)
    with pytest.raises(ValueError, match="dispersion"):
        D.sample_cases(1, "perfect", 20, -0.1)
    with pytest.raises(ValueError, match="n_dispersed"):
        D.sample_cases(1, "perfect", -1, 0.1)
    with pytest.raises(ValueError, match="sample method"):
        D.sample_cases(1, "perfect", 20, 0.1, sample_method="sobol")

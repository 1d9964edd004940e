"""One HistoricalSpaceWeather per history content, shared by a process's tasks (issue 14.3):
the shared source gives exactly the numbers of a fresh one, equal content (an unpickled copy,
as a Dask worker gets it) shares it, any change of content or settings does not, and nobody
can change its tables."""

from __future__ import annotations

import pickle
from dataclasses import replace

import numpy as np
import pytest

from leonid_core.spaceweather.history import (
    HistoricalSpaceWeather,
    SpaceWeatherGapError,
    SpaceWeatherHistory,
    historical_space_weather,
    history_fingerprint,
)

from synthetic_space_weather import MJD0, synthetic_history


def _history(ndays=300, seed=0, missing=(), source="synthetic") -> SpaceWeatherHistory:
    return synthetic_history(ndays, missing, seed, source)


def test_shared_source_gives_the_numbers_of_a_fresh_one():
    h = _history(missing=[150])
    shared, fresh = historical_space_weather(h), HistoricalSpaceWeather(h)
    t = np.linspace(MJD0 + 41, MJD0 + 140, 5001)
    a, b = shared.msis_inputs(t), fresh.msis_inputs(t)
    assert np.array_equal(a.f107, b.f107) and np.array_equal(a.f107a, b.f107a) and np.array_equal(a.ap, b.ap)
    assert shared.coverage_mjd == fresh.coverage_mjd and shared.description == fresh.description
    assert np.array_equal(shared.unusable_between(t[:-1], t[1:] + 20), fresh.unusable_between(t[:-1], t[1:] + 20))
    with pytest.raises(SpaceWeatherGapError, match="2018-02-01"):  # day 150
        shared.msis_inputs(np.array([MJD0 + 150.5]))


def test_equal_content_shares_one_source_and_other_content_or_settings_do_not():
    h = _history()
    first = historical_space_weather(h)
    assert historical_space_weather(h) is first
    copy = pickle.loads(pickle.dumps(h))  # what a task on another process receives
    assert copy is not h and historical_space_weather(copy) is first
    rebuilt = _history()  # the same numbers built again
    assert history_fingerprint(rebuilt) == history_fingerprint(h) and historical_space_weather(rebuilt) is first

    f = h.f107_obs.copy()
    f[200] += 1.0  # one day's F10.7
    other = replace(h, f107_obs=f)
    assert history_fingerprint(other) != history_fingerprint(h)
    assert historical_space_weather(other) is not first
    t = np.array([MJD0 + 190.0])
    assert historical_space_weather(other).msis_inputs(t).f107a != first.msis_inputs(t).f107a
    assert historical_space_weather(replace(h, source="another file")) is not first
    assert historical_space_weather(_history(missing=[250])) is not first  # a gap
    assert historical_space_weather(h, flare_burst_sfu=None) is not first
    assert historical_space_weather(h, observed_only=False) is not first


def test_shared_tables_cannot_be_changed():
    sw = historical_space_weather(_history(seed=3))
    for table in (sw._ap_table, sw._f107a, sw._f107_prev, sw._usable):
        with pytest.raises(ValueError):
            table[..., 0] = 0.0
    out = sw.msis_inputs(np.array([MJD0 + 100.0]))
    out.ap[...] = -1.0  # the caller's copy, not the table
    assert np.all(sw.msis_inputs(np.array([MJD0 + 100.0])).ap >= 0)

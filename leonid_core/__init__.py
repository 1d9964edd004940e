"""leonid_core: the pure domain layer of the Leonid lifetime pipeline.

Numerics take numpy arrays and return numpy arrays; I/O (parsers, downloads,
caches) lives in its own modules; plotting lives in :mod:`leonid_core.plotting`.
Nothing in this package imports Prefect.

The names below are the library API (the README's "As a library"); each is imported
on first use (module ``__getattr__``), so ``import leonid_core`` stays cheap::

    import leonid_core as lc
    el = lc.MeanElements.from_perigee_apogee(480, 620, 51.5)
    res = lc.propagate(el, epoch_mjd=58849.0, cb_m2_per_kg=0.033,
                       space_weather=lc.ConstantSpaceWeather(180, 4), max_days=365)
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: public name -> module defining it
_API = {
    # orbit and propagation
    "MeanElements": "leonid_core.dynamics.propagator",
    "PropagationResult": "leonid_core.dynamics.propagator",
    "propagate": "leonid_core.dynamics.propagator",
    # space weather
    "ConstantSpaceWeather": "leonid_core.spaceweather.source",
    "SpaceWeatherCoverageError": "leonid_core.spaceweather.source",
    "SpaceWeatherHistory": "leonid_core.spaceweather.history",
    "HistoricalSpaceWeather": "leonid_core.spaceweather.history",
    "load_space_weather": "leonid_core.spaceweather.celestrak_format",
    "space_weather_file": "leonid_core.io.spaceweather_files",
    "latest_history": "leonid_core.io.spaceweather_files",
    "ForecastSpaceWeather": "leonid_core.spaceweather.solar_forecast",
    "contemporary_forecast": "leonid_core.spaceweather.solar_forecast",
    "default_archive": "leonid_core.io.msfc_files",
    # element sets and C_B
    "parse_history_file": "leonid_core.elements.history",
    "instantaneous_cb": "leonid_core.drag.estimation",
    "instantaneous_cb_from_frame": "leonid_core.drag.estimation",
    "estimate_cb": "leonid_core.drag.filtering",
    # backtest scoring and the operational forecast
    "score_predictions": "leonid_core.backtest.report",
    "forecast_object": "leonid_core.operations.lifetime_forecast",
}

__all__ = sorted(_API)


def __getattr__(name: str):
    try:
        module = _API[name]
    except KeyError:
        raise AttributeError(f"module 'leonid_core' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))

"""The flows' parameters, described once: the text the Prefect UI's run form shows.

Prefect builds a flow's parameter schema from its signature (names, types, defaults) and the
"Args:" section of its docstring (Google style, parsed with griffe). The stage flows and the
backtest flow share most parameters, so their descriptions live here, in
:data:`PARAMETER_DOCS`, and :func:`described` writes each flow's "Args:" section from them
(plus the flow's own wording where its meaning differs). The signatures stay explicit in each
flow: they are the deployments' interface.
"""

from __future__ import annotations

import inspect
import textwrap
from typing import Callable, Literal, TypeVar

F = TypeVar("F", bound=Callable)

#: the solar-cycle forecast methods of the predictive scenario (leonid_core.spaceweather.forecast_methods)
SolarForecast = Literal["default", "msfc", "anchored", "analog"]

PARAMETER_DOCS: dict[str, str] = {
    "histories": "Histories directory (index.csv + histories/). Empty: the embedded real sample.",
    "scenario": "perfect, historical or predictive.",
    "dispersion": "Drag dispersion d as a FRACTION (0.25 = 25 %); the default is the historical scenario's "
                  "auto d.",
    "cases": "Dispersed Monte Carlo cases per object (the nominal case comes on top).",
    "lookback_days": "C_B lookback window before the start for historical/predictive [days], > 0.",
    "lead_days": "Start = truth - lead [days] (365: one year before the 300 km crossing).",
    "n_boot": "Bootstrap resamples per object for the score uncertainties.",
    "artefacts": "Artefact store (directory or fsspec URL). Empty: $LEONID_ARTEFACTS, else the per-user "
                 "cache folder.",
    "norad_ids": "Only these NORAD ids. Empty: every indexed object.",
    "space_weather_file": "Observed space-weather file (CelesTrak SW-All or CSSI). Empty: the newest of the "
                          "cached download and the packaged files.",
    "refresh": "Stages to recompute even where cached artefacts exist (their tasks run with Prefect's "
               "refresh_cache): ingest, cb, propagate, score, forecast -- the names every flow and the CLI's "
               "--refresh accept; a stage this flow does not run is logged and recomputes nothing.",
    "solar_forecast": "The predictive scenario's solar-cycle forecast: msfc (NASA MSFC as published), anchored "
                      "(MSFC anchored to the observed level), analog (anchored averaged with a phase-analog "
                      "regression on the observed record), default (= analog).",
    "driver_fluctuations": "The predictive scenario's driver fluctuations: none (every case sees the solar "
                           "forecast's smooth F10.7/Ap level) or bootstrap (each case's drivers carry day-to-day "
                           "and storm fluctuations block-bootstrapped from the observed record before the start; "
                           "leonid_core.spaceweather.fluctuations).",
}

_WIDTH = 108


def args_section(names, own: dict[str, str] | None = None, where: str = "flow") -> str:
    """The Google-style "Args:" section for the parameters ``names``: ``own[name]`` where
    given, else :data:`PARAMETER_DOCS`. Raises TypeError naming ``where`` and the parameter
    when one has no description."""
    own = own or {}
    lines = ["Args:"]
    for name in names:
        text = own.get(name) or PARAMETER_DOCS.get(name)
        if not text:
            raise TypeError(f"{where}: parameter {name!r} has no description (flows.parameters.PARAMETER_DOCS "
                            "or the flow's own)")
        lines += textwrap.wrap(f"{name}: {' '.join(text.split())}", _WIDTH, initial_indent="    ",
                               subsequent_indent="        ", break_on_hyphens=False)
    return "\n".join(lines)


def described(**own: str) -> Callable[[F], F]:
    """Decorator, placed under ``@flow``: appends to the function's docstring the "Args:"
    section of every parameter of its signature (``own`` overrides the shared text). The
    docstring itself must not have an "Args:" section."""
    def decorate(fn: F) -> F:
        where = getattr(fn, "__qualname__", repr(fn))
        names = list(inspect.signature(fn).parameters)
        unknown = sorted(set(own) - set(names))
        if unknown:
            raise TypeError(f"{where}: descriptions for parameters it does not have: {', '.join(unknown)}")
        doc = inspect.cleandoc(fn.__doc__ or "")
        if "\nArgs:" in f"\n{doc}":
            raise TypeError(f"{where}: its docstring has an Args: section already")
        fn.__doc__ = f"{doc}\n\n{args_section(names, own, where)}\n"
        return fn

    return decorate

"""The solar-cycle forecast methods by name: ``msfc`` (the seed), ``anchored``, ``analog`` and ``default``.

* ``msfc`` -- the NASA MSFC issue published by the date, as published
  (:mod:`leonid_core.spaceweather.msfc`, :mod:`leonid_core.spaceweather.solar_forecast`);
  the whitepaper's method.
* ``anchored`` -- the project's own forecast: that issue anchored to the observed recent
  level with a causally fitted, lead-decaying correction and a causally calibrated band
  (:mod:`leonid_core.spaceweather.anchored`).
* ``analog`` -- anchored averaged (equal weights to 24 months of lead, tapering to MSFC's curve
  by 36) with a phase-analog regression of the observed record on cycle phase and level
  (:mod:`leonid_core.spaceweather.analog`, :mod:`leonid_core.spaceweather.phase_analog`).
* ``default`` -- the method the predictive scenario and ``leonid forecast`` use unless told
  otherwise: ``analog`` (since 2026-12-21; ``anchored`` before). It meets the forecast target
  (12-month RMSE 0.848 x MSFC's over the 325 issues, 5-95 % coverage 0.91; better than anchored
  at every lead 6-24 months, coverage 0.88-0.92) and moves the predictive scenario's median error
  on the shared set from +32 d to +13 d (seed C_B; README "The project's own solar-cycle forecast").

Every method yields issues of the same form (:class:`~leonid_core.spaceweather.msfc.MsfcIssue`:
13-month smoothed F10.7 at 5/50/95 % and Ap per month), so the forecast space-weather source
and the scoring treat them alike.
"""

from __future__ import annotations

SOLAR_FORECAST_METHODS = ("msfc", "anchored", "analog")
DEFAULT_SOLAR_FORECAST = "analog"
SEED_SOLAR_FORECAST = "msfc"
METHOD_CHOICES = (*SOLAR_FORECAST_METHODS, "default")


def resolve_method(name: str) -> str:
    """``default`` -> the default method; a known name -> itself; anything else -> ValueError."""
    n = str(name).strip().lower()
    if n == "default":
        return DEFAULT_SOLAR_FORECAST
    if n not in SOLAR_FORECAST_METHODS:
        raise ValueError(f"unknown solar-cycle forecast method {name!r}; expected one of {', '.join(METHOD_CHOICES)}")
    return n


def parse_methods(text: str | None) -> list[str]:
    """Comma list of method names (``all`` or None: every method) -> resolved names, no repeats."""
    if text is None or str(text).strip().lower() == "all":
        return list(SOLAR_FORECAST_METHODS)
    out: list[str] = []
    for part in str(text).split(","):
        if part.strip():
            m = resolve_method(part)
            if m not in out:
                out.append(m)
    if not out:
        raise ValueError(f"no solar-cycle forecast method in {text!r}")
    return out


def contemporary_source(method: str, start, flux_k=None, archive=None, history=None, rule: str = "next-month",
                        **kwargs):
    """The forecast space-weather source a run starting at ``start`` would have had with ``method``."""
    m = resolve_method(method)
    if m == "msfc":
        from leonid_core.spaceweather.solar_forecast import contemporary_forecast

        return contemporary_forecast(start, flux_k=flux_k, archive=archive, history=history, rule=rule, **kwargs)
    if m == "analog":
        from leonid_core.spaceweather.analog import contemporary_analog_forecast

        return contemporary_analog_forecast(start, flux_k=flux_k, archive=archive, history=history, rule=rule,
                                            **kwargs)
    from leonid_core.spaceweather.anchored import contemporary_anchored_forecast

    return contemporary_anchored_forecast(start, flux_k=flux_k, archive=archive, history=history, rule=rule, **kwargs)


def method_archive(method: str, archive, history, rule: str = "next-month"):
    """Every issue of ``archive`` as ``method`` would have issued it at its publication date ->
    (MsfcArchive, list of (issue name, reason) left out)."""
    m = resolve_method(method)
    if m == "msfc":
        return archive, []
    if m == "analog":
        from leonid_core.spaceweather.analog import analog_archive

        out, _, skipped = analog_archive(archive, history, rule=rule)
        return out, skipped
    from leonid_core.spaceweather.anchored import anchored_archive

    out, _, skipped = anchored_archive(archive, history, rule=rule)
    return out, skipped

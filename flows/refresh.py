"""Refresh flows: the observed space-weather file and the MSFC forecast archive (need a network)."""

from __future__ import annotations

from prefect import flow

from flows.runtime import default_task_runner


def refresh_space_weather(url: str | None = None, cache_dir: str | None = None, max_age_days: float = 1.0) -> dict:
    from leonid_core.spaceweather.celestrak_format import load_space_weather
    from leonid_core.io.spaceweather_files import CELESTRAK_SW_URL, download_space_weather

    path = download_space_weather(url or CELESTRAK_SW_URL, cache_dir, max_age_days=max_age_days)
    h = load_space_weather(path)
    return {"path": str(path), "last_observed": str(h.last_observed_date)}


def refresh_msfc(cache_dir: str | None = None, until: str | None = None) -> dict:
    from leonid_core.io.msfc_files import load_archive, update_cache

    archive = load_archive()
    upd = update_cache(archive, until=until, cache_dir=cache_dir)
    return {"downloaded": [str(r.issue_month) for r in upd.downloaded],
            "not_available": [str(r.issue_month) for r in upd.missing], "summary": upd.summary()}


@flow(name="leonid-refresh-space-weather", task_runner=default_task_runner())
def refresh_space_weather_flow(url: str | None = None, cache_dir: str | None = None, max_age_days: float = 1.0) -> dict:
    return refresh_space_weather(url, cache_dir, max_age_days)


@flow(name="leonid-refresh-msfc", task_runner=default_task_runner())
def refresh_msfc_flow(cache_dir: str | None = None, until: str | None = None) -> dict:
    return refresh_msfc(cache_dir, until)

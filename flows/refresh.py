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
def refresh_space_weather_flow(url: str = "", cache_dir: str = "", max_age_days: float = 1.0) -> dict:
    """Download the observed space-weather file (F10.7, Ap) into the local cache.

    Args:
        url: Download URL. Empty: CelesTrak's SW-All.csv.
        cache_dir: Cache directory. Empty: the per-user cache folder (leonid/spaceweather).
        max_age_days: Re-download only when the cached file is older than this [days].
    """
    return refresh_space_weather(url or None, cache_dir or None, max_age_days)


@flow(name="leonid-refresh-msfc", task_runner=default_task_runner())
def refresh_msfc_flow(cache_dir: str = "", until: str = "") -> dict:
    """Fetch the NASA MSFC solar-cycle forecast issues newer than the archive into the cache.

    Args:
        cache_dir: Cache directory. Empty: the per-user cache folder (leonid/msfc).
        until: Last issue month to look for, YYYY-MM. Empty: the current month.
    """
    return refresh_msfc(cache_dir or None, until or None)

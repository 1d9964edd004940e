"""One rule chooses the space-weather file for every command: after ``leonid spaceweather
--download`` put a newer file into the cache, ``cb``, ``propagate``, ``solar-forecast``,
``spaceweather`` and the backtest flow's inputs all name that same file (local files only)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from flows.cli import main
from leonid_core.io import spaceweather_files as swio

DATA = Path(__file__).parent / "data"
SW = DATA / "cb" / "SW-All_2022-11_2024-10.csv"  # observed 2022-11-01 .. 2024-10-31


@pytest.fixture
def downloaded(tmp_path, monkeypatch):
    """A cache holding a fresh download (observed to 2024-10-31) and an installed "packaged"
    file that is older (the same record cut at 2024-06-30), as after a download months later."""
    monkeypatch.setenv("LEONID_CACHE", str(tmp_path / "cache"))
    lines = SW.read_text().splitlines(keepends=True)
    old = tmp_path / "wheel" / "SW-All.csv"
    old.parent.mkdir()
    old.write_text("".join([lines[0]] + [ln for ln in lines[1:] if ln[:10] <= "2024-06-30"]))
    monkeypatch.setattr(swio, "packaged_space_weather_files", lambda: [old])
    served = tmp_path / "web" / "SW-All.csv"
    served.parent.mkdir()
    served.write_bytes(SW.read_bytes())
    assert main(["spaceweather", "--download", "--url", served.as_uri(), "--json"]) == 0
    cached = tmp_path / "cache" / "spaceweather" / "SW-All.csv"
    assert cached.is_file()
    return str(cached.resolve()), str(old.resolve())


def _json(capsys, argv):
    assert main(argv) in (0, 3), capsys.readouterr().err  # cb: 3 = not converged, still a result
    return json.loads(capsys.readouterr().out)


def test_every_command_names_the_downloaded_file(downloaded, capsys):
    cached, old = downloaded
    capsys.readouterr()
    assert swio.space_weather_file() == Path(cached)

    cb = _json(capsys, ["cb", "--history", str(DATA / "cb" / "43155_excerpt.tle"), "--at", "2024-09-01",
                        "--lookback-days", "30", "--json"])
    prop = _json(capsys, ["propagate", "--perigee-km", "400", "--apogee-km", "420", "--inc-deg", "51.6",
                          "--cb", "0.02", "--epoch", "2024-08-01", "--days", "30",
                          "--space-weather", "historical", "--json"])
    solar = _json(capsys, ["solar-forecast", "--at", "2024-09-01", "--json"])
    sw = _json(capsys, ["spaceweather", "--json"])
    from tasks.backtest_tasks import space_weather_params  # what the backtest and forecast flows key on

    backtest = space_weather_params()["space_weather_file"]

    assert cached in cb["space_weather"] and old not in cb["space_weather"]
    assert cached in prop["space_weather"] and old not in prop["space_weather"]
    assert solar["space_weather_file"] == cached
    # two years hold no complete solar cycle for the climatology; the reason names the cached
    # file's record cut at the start (the packaged copy ends 2024-06)
    assert "record 2022-11..2024-08" in solar["observed_join_unavailable"]
    assert sw["source"].startswith(cached)
    assert backtest == cached


def test_the_older_packaged_file_cannot_serve_dates_after_it(downloaded, capsys):
    """Guard that the fixture's two files really differ where the commands read them."""
    cached, old = downloaded
    capsys.readouterr()
    args = ["propagate", "--perigee-km", "400", "--apogee-km", "420", "--inc-deg", "51.6", "--cb", "0.02",
            "--epoch", "2024-08-01", "--days", "30", "--space-weather", "historical", "--json"]
    assert main(args + ["--space-weather-file", old]) == 1
    assert "2024-08" in capsys.readouterr().err


def test_explicit_file_wins_and_a_missing_one_is_an_error(downloaded, tmp_path):
    cached, old = downloaded
    assert swio.space_weather_file(old) == Path(old)
    with pytest.raises(FileNotFoundError, match="nowhere.csv"):
        swio.space_weather_file(tmp_path / "nowhere.csv")


def test_solar_forecast_reports_the_join_to_the_observations(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("LEONID_CACHE", str(tmp_path))  # nothing cached: the newest packaged file
    out = _json(capsys, ["solar-forecast", "--at", "2010-06-15", "--json"])
    assert out["space_weather_file"] == str(swio.space_weather_file().resolve())
    join = out["observed_join"]
    assert join["last_observed_day_end"] == "2010-06-15T00:00:00Z"
    assert 60 < join["f107_81d_mean_sfu"] < 90  # deep solar minimum of 2009-10

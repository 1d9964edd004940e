"""``leonid forecast`` for flying objects: the date, data ages, probabilities, the report, and
clear one-line outcomes when nothing can be forecast or the network is away."""

import json
import shutil
from pathlib import Path

import pytest

from flows.cli import main

SAMPLE = Path(__file__).resolve().parents[1] / "leonid_core" / "data" / "sample_histories"


def _without_stale_handler_errors(text: str) -> str:
    """Drop logging's "--- Logging error ---" blocks: a console handler another test created
    still points at that test's (closed) captured stream -- a test artefact, not output."""
    import re

    return re.sub(r"--- Logging error ---.*?^Arguments: .*?$", "", text, flags=re.S | re.M)


@pytest.fixture
def offline(monkeypatch, tmp_path):
    """No network: every CelesTrak download fails as urllib would; an empty cache."""
    from leonid_core.io import celestrak

    def refuse(url, timeout_s=60.0):
        raise celestrak.CelesTrakError(f"{url}: download failed (<urlopen error [Errno -3] name resolution>)")

    monkeypatch.setattr(celestrak, "http_get", refuse)
    monkeypatch.setenv("LEONID_CACHE", str(tmp_path / "cache"))
    for v in ("SPACETRACK_USERNAME", "SPACETRACK_PASSWORD", "SPACE_TRACK_USERNAME", "SPACE_TRACK_PASSWORD"):
        monkeypatch.delenv(v, raising=False)
    return tmp_path / "cache"


def test_forecast_at_a_date_reports_ages_probabilities_and_writes_the_report(capsys, tmp_path):
    out = tmp_path / "fc"
    rc = main(["forecast", "--histories", str(SAMPLE), "--norad-ids", "41459", "--at", "2024-01-01",
               "--cases", "6", "--out", str(out), "--no-prefect", "--json"])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    assert s["at"].startswith("2024-01-01") and len(s["forecasts"]) == 1
    f = s["forecasts"][0]
    q = f["deorbit_quantiles_mjd"]
    assert q["p05"] <= q["p25"] <= q["p50"] <= q["p75"] <= q["p95"]
    assert 0 <= f["p_deorbit_within_1y"] <= f["p_deorbit_within_5y"] <= f["p_deorbit_within_25y"] <= 1
    assert f["cb_m2_per_kg"] > 0 and f["cb_sigma_m2_per_kg"] > 0
    inp = f["inputs"]
    # only what was known at the date: the observations cut there, the issue published by then
    assert inp["space_weather_last_observed"] <= "2024-01-01" and inp["space_weather_age_days"] >= 0
    assert inp["msfc_issue_published"] <= "2024-01-01" and inp["msfc_issue"].startswith("nov2023")
    assert inp["element_sets_file"].endswith("41459.tle") and inp["cb_window"] == "all data"
    assert 0 < inp["element_set_age_days"] < 30
    assert any("element set" in w and "days old" in w for w in f["warnings"])  # 4.4 d > 3 d threshold
    md = (out / "forecast.md").read_text()
    assert "# Deorbit forecast at 2024-01-01" in md and "forecast_deorbit_dates.png" in md and "41459" in md
    assert (out / "forecast_deorbit_dates.png").stat().st_size > 10_000
    assert json.loads((out / "forecast.json").read_text())["forecasts"][0]["norad_id"] == 41459
    # the default solar-cycle forecast is analog (the seed's MSFC issue one flag away), with its anchored member
    assert inp["solar_forecast"] == "analog" and inp["anchored_forecast"].startswith("anchored forecast at")
    assert "nov2023" in inp["anchored_forecast"] and inp["analog_forecast"].startswith("analog forecast at")
    # the default d is the predictive scenario's auto d for the forecast's C_B method (one definition)
    from leonid_core.backtest.scenarios import AUTO_DISPERSION, DEFAULT_FORECAST_CB_METHOD

    assert inp["dispersion"] == AUTO_DISPERSION[DEFAULT_FORECAST_CB_METHOD]["predictive"]
    assert f"d = {inp['dispersion']:g}" in md
    # the drivers: the forecast's smooth level unless --driver-fluctuations bootstrap (recorded either way)
    assert inp["driver_fluctuations"] == "none" and "driver fluctuations: none" in md


def test_forecast_dispersion_auto_follows_the_cb_method_and_a_number_overrides_it(monkeypatch):
    from leonid_core.backtest import scenarios as S

    monkeypatch.setitem(S.AUTO_DISPERSION, "seed", {**S.AUTO_DISPERSION["seed"], "predictive": 0.33})
    monkeypatch.setitem(S.AUTO_DISPERSION, "solar-corrected", {**S.AUTO_DISPERSION["solar-corrected"],
                                                                "predictive": 0.44})
    assert S.forecast_dispersion("auto", "seed") == 0.33
    assert S.forecast_dispersion("", "solar-corrected") == 0.44
    assert S.forecast_dispersion(0.1, "seed") == 0.1 and S.forecast_dispersion("0.2", "seed") == 0.2
    for bad in ("lots", -0.1, 10.0):
        with pytest.raises(ValueError, match="dispersion"):
            S.forecast_dispersion(bad, "seed")


def test_forecast_rejects_a_bad_dispersion_before_anything_starts(capsys):
    with pytest.raises(SystemExit) as e:
        main(["forecast", "--histories", str(SAMPLE), "--dispersion", "0.1,0.2", "--no-prefect"])
    assert e.value.code == 2 and "one dispersion expected" in capsys.readouterr().err


def test_forecast_driver_fluctuations_are_recorded_and_a_bad_choice_is_refused_before_anything_starts(capsys):
    args = ["forecast", "--histories", str(SAMPLE), "--norad-ids", "41459", "--at", "2024-01-01", "--cases", "4",
            "--no-prefect", "--json"]
    with pytest.raises(SystemExit) as e:
        main(args + ["--driver-fluctuations", "gaussian"])
    assert e.value.code == 2 and "--driver-fluctuations" in capsys.readouterr().err
    assert main(args) == 0
    smooth = json.loads(capsys.readouterr().out)["forecasts"][0]
    assert main(args + ["--driver-fluctuations", "bootstrap"]) == 0
    fl = json.loads(capsys.readouterr().out)["forecasts"][0]
    assert fl["inputs"]["driver_fluctuations"] == "bootstrap" and smooth["inputs"]["driver_fluctuations"] == "none"
    assert "block-bootstrapped" in fl["space_weather"]
    assert fl["cb_m2_per_kg"] == smooth["cb_m2_per_kg"]  # the C_B window keeps the smooth drivers
    assert fl["deorbit_quantiles_mjd"]["p50"] != smooth["deorbit_quantiles_mjd"]["p50"]


def test_forecast_with_the_msfc_issue_as_published(capsys):
    rc = main(["forecast", "--histories", str(SAMPLE), "--norad-ids", "41459", "--at", "2024-01-01",
               "--cases", "4", "--no-prefect", "--json", "--solar-forecast", "msfc"])
    assert rc == 0
    inp = json.loads(capsys.readouterr().out)["forecasts"][0]["inputs"]
    assert inp["solar_forecast"] == "msfc" and "anchored_forecast" not in inp


def test_forecast_of_objects_no_longer_flying_is_one_clear_message(capsys):
    rc = main(["forecast", "--at", "2026-12-01", "--no-prefect"])  # the embedded sample: decayed in 2024
    assert rc == 1
    err = _without_stale_handler_errors(capsys.readouterr().err)
    assert "no object forecast at 2026-12-01 out of 6 in the embedded sample" in err
    assert "not flying then" in err and "Traceback" not in err


def test_offline_without_cached_element_sets_is_one_line(capsys, offline):
    rc = main(["forecast", "--norad-ids", "41459,25544", "--no-prefect"])
    assert rc == 1
    err = _without_stale_handler_errors(capsys.readouterr().err).strip().splitlines()
    msg = [ln for ln in err if ln.startswith("leonid forecast: error:")]
    assert len(msg) == 1 and "offline: CelesTrak unreachable" in msg[0] and "--histories" in msg[0]
    assert not any("Traceback" in ln for ln in err)


def test_offline_uses_the_cached_element_sets_and_says_so(capsys, offline):
    hist = offline / "watch_histories" / "histories"
    hist.mkdir(parents=True)
    shutil.copy(SAMPLE / "histories" / "41459.tle", hist / "41459.tle")
    rc = main(["forecast", "--norad-ids", "41459", "--at", "2024-01-01", "--cases", "4", "--no-prefect"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "note: offline: CelesTrak unreachable" in out and "cached element sets" in out
    assert "forecast at 2024-01-01T00:00:00Z: 1 of 1 object(s)" in out


def test_progress_goes_to_stderr_after_the_date_and_quiet_silences_it(capsys, tmp_path):
    main(["forecast", "--at", "2026-12-01", "--no-prefect", "--out", str(tmp_path)])
    err = _without_stale_handler_errors(capsys.readouterr().err)
    assert err.startswith(f"forecast at 2026-12-01; outputs in {tmp_path}")
    assert "no object forecast" in (tmp_path / "forecast.md").read_text()
    assert "ingest" in err and "6/6 objects" in err and "ETA" in err
    main(["forecast", "--at", "2026-12-01", "--no-prefect", "--quiet"])
    err = _without_stale_handler_errors(capsys.readouterr().err)
    assert "6/6" not in err and "no object forecast" in err


@pytest.mark.slow
def test_forecast_report_is_a_prefect_markdown_artifact(tmp_path, prefect_api):
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import ArtifactFilter, ArtifactFilterKey

    from flows import runtime
    from flows.forecast import forecast, forecast_flow

    params = {"histories": str(SAMPLE), "norad_ids": [41459], "at": "2024-01-01", "cases": 3,
              "artefacts": str(tmp_path / "art"), "out": str(tmp_path / "out")}
    s = runtime.run_flow(forecast_flow, params, impl=forecast, runner="thread", n_workers=1)
    assert [f["norad_id"] for f in s["forecasts"]] == [41459]
    with get_client(sync_client=True) as client:
        arts = client.read_artifacts(artifact_filter=ArtifactFilter(key=ArtifactFilterKey(any_=["forecast-report"])))
    assert arts and "# Deorbit forecast at 2024-01-01" in str(arts[0].data) and "41459" in str(arts[0].data)


def test_space_track_history_fills_the_cache_when_credentials_are_configured(capsys, offline, monkeypatch):
    """CelesTrak away, Space-Track configured: its gp_history of the last 60 days lands in the
    cached histories (the client replaced by one serving a real history), and the forecast runs."""
    from leonid_core.elements.history import parse_history_file
    from leonid_core.io import spacetrack

    calls = []

    class FakeSource:
        def __init__(self, credentials=None):  # the getter flows pass (env, else a Prefect Secret)
            self.credentials = credentials

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def gp_history(self, ids, *, epoch_range, fmt):
            calls.append((list(ids), epoch_range, fmt))
            return parse_history_file(SAMPLE / "histories" / "41459.tle", "3le", expected_norad_id=41459)

    monkeypatch.setenv("SPACETRACK_USERNAME", "user@example.org")
    monkeypatch.setenv("SPACETRACK_PASSWORD", "not-a-real-password")
    monkeypatch.setattr(spacetrack, "SpaceTrackSource", FakeSource)
    rc = main(["forecast", "--norad-ids", "41459", "--at", "2024-01-01", "--cases", "3", "--no-prefect"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    assert calls and calls[0][0] == [41459] and (calls[0][1][1] - calls[0][1][0]).days == 60
    assert (offline / "watch_histories" / "histories" / "41459.tle").read_text().count("\n1 ") > 100
    assert "not-a-real-password" not in out.out + out.err


def test_summary_of_an_object_outliving_the_horizon_is_valid_json():
    # a LEO object above ~600 km: most cases still in orbit after max_days -> the median
    # lifetime is unknown (None, with n_beyond_max_days), not inf (which JSON cannot carry)
    import numpy as np

    from leonid_core.jsonable import to_jsonable
    from leonid_core.operations.lifetime_forecast import LifetimeForecast

    d = np.array([60_800.0, np.nan, np.nan, np.nan, np.nan])
    f = LifetimeForecast(1, 60_735.0, 60_734.5, 0.01, float("nan"), d, np.ones(5), np.zeros(5), "test", 9_500.0)
    s = f.summary()
    assert s["median_lifetime_years"] is None and s["n_beyond_max_days"] == 4
    assert s["p_deorbit_within_1y"] == 0.2
    json.dumps(to_jsonable(s, "summary"), allow_nan=False)
    d[:3] = [60_800.0, 60_900.0, 61_000.0]
    assert LifetimeForecast(1, 60_735.0, 60_734.5, 0.01, 0.0, d, np.ones(5), np.zeros(5), "t", 9_500.0).summary()[
        "median_lifetime_years"] == pytest.approx((61_000.0 - 60_735.0) / 365.25)  # 3rd of 5

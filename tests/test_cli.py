"""The leonid command line: the issue-specified JSON of ``leonid propagate`` and its C_B sources."""

import json
from pathlib import Path

import pytest

from flows.cli import main

DATA = Path(__file__).parent / "data"
SEED = ["propagate", "--perigee-km", "480", "--apogee-km", "620", "--inc-deg", "51.5", "--cb", "0.033",
        "--f107", "180", "--ap", "4", "--days", "365", "--epoch", "2020-01-01", "--json"]


def test_propagate_seed_case_json(capsys):
    assert main(SEED) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["deorbit_epoch"] is None and out["status"] == "max_duration"
    assert 6860 < out["final_mean_sma_km"] < 6900  # ~45 km of decay in a year at F10.7 = 180
    assert out["runtime_s"] > 0


def test_propagate_historical_space_weather_and_discos(capsys):
    args = ["propagate", "--perigee-km", "400", "--apogee-km", "420", "--inc-deg", "51.6",
            "--discos", str(DATA / "catalog" / "discos_excerpt.parquet"), "--norad-ids", "4814",
            "--epoch", "2023-01-01", "--days", "3650", "--space-weather", "historical", "--json"]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["cb_source"].startswith("DISCOS")
    assert out["deorbit_epoch"] is not None and out["deorbit_epoch"] < "2025"  # solar maximum: months


def test_propagate_errors_are_clear(capsys):
    assert main(SEED[:-1] + ["--epoch", "1900-01-01", "--space-weather", "historical"]) == 1
    assert "no space weather for 1900" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["propagate", "--perigee-km", "480"])


def test_propagate_with_propulsion_json(capsys):
    """--mass-kg/--thrust-n/--isp-s/--propellant-kg/--hold-sma-alt-km add the issue's three keys;
    the hold ends when the propellant is gone and the Tsiolkovsky delta-v matches the burn."""
    import math

    args = ["propagate", "--perigee-km", "480", "--apogee-km", "500", "--inc-deg", "51.6", "--cb", "0.01",
            "--f107", "150", "--ap", "4", "--epoch", "2025-01-01", "--mass-kg", "100", "--thrust-n", "0.01",
            "--isp-s", "220", "--propellant-kg", "1", "--hold-sma-alt-km", "480", "--json"]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["propellant_used_kg"] == pytest.approx(1.0)
    assert out["delta_v_m_s"] == pytest.approx(220 * 9.80665 * math.log(100 / 99), rel=1e-9)
    assert "2025-01-01" < out["hold_end_epoch"] < out["deorbit_epoch"]
    base = args[:15]  # up to --epoch 2025-01-01
    assert main(base + ["--json"]) == 0
    assert json.loads(capsys.readouterr().out)["deorbit_epoch"] < out["deorbit_epoch"]
    # hold until a date with propellant to spare: the hold ends on that date
    assert main(args[:-4] + ["10", "--hold-sma-alt-km", "480", "--hold-until", "2026-01-01", "--json"]) == 0
    held = json.loads(capsys.readouterr().out)
    assert held["hold_end_epoch"].startswith("2026-01-01") and held["propellant_used_kg"] < 10
    assert main(base + ["--mass-kg", "100", "--thrust-n", "0.01", "--json"]) == 1
    assert "propulsion needs --isp-s" in capsys.readouterr().err

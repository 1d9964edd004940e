"""``leonid design`` (lifetime band against launch date, propellant sizing) and ``leonid
compliance`` (FCC 5-year rule, 25-year guideline) on the forecast space weather."""

import json
from pathlib import Path

import pytest

from flows.cli import main
from leonid_core.dynamics.propagator import MeanElements
from leonid_core.dynamics.propulsion import propellant_for_delta_v_kg
from leonid_core.operations import design
from leonid_core.timeutil import to_mjd

SAMPLE = Path(__file__).resolve().parents[1] / "leonid_core" / "data" / "sample_histories"
LOW = ["--perigee-km", "340", "--apogee-km", "360", "--inc-deg", "51.6"]


def test_design_rows_have_the_issue_keys_and_ordered_quantiles(capsys, tmp_path):
    rc = main(["design", *LOW, "--mass-kg", "4", "--area-m2", "0.04", "--launch-from", "2027-01-15",
               "--launch-to", "2027-07-15", "--step-months", "3", "--cases", "4", "--out", str(tmp_path), "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["cb_m2_per_kg"] == pytest.approx(2.2 * 0.04 / 4)
    assert [r["launch"] for r in out["rows"]] == ["2027-01-15", "2027-04-15", "2027-07-15"]
    for r in out["rows"]:
        assert set(r) == {"launch", "lifetime_years", "p_within_5y", "p_within_25y"}
        q = r["lifetime_years"]
        assert set(q) == {"p05", "p50", "p95"} and 0 < q["p05"] <= q["p50"] <= q["p95"] < 5
        assert r["p_within_5y"] == r["p_within_25y"] == 1.0
    # a launch 9 months after the packaged observations end: the analog default, decayed anchor
    assert out["space_weather"].startswith("analog forecast (MSFC issue ")
    assert (tmp_path / "design_lifetime_band.png").stat().st_size > 10_000
    assert "| 2027-04-15 |" in (tmp_path / "design.md").read_text()


def test_propellant_sizing_follows_the_rocket_equation_and_the_hold_length():
    el = MeanElements.from_perigee_apogee(345.0, 355.0, 51.6)
    start = float(to_mjd("2027-01-01"))
    kw = dict(confidence=0.9, thrust_n=0.02, isp_s=220.0, mass_kg=20.0, hold_sma_alt_km=350.0, n_cases=4)
    short = design.size_propellant(el, start, 0.01, hold_years=0.25, **kw)
    longer = design.size_propellant(el, start, 0.01, hold_years=0.5, **kw)
    assert short["n_cases_not_held"] == longer["n_cases_not_held"] == 0
    assert 0 < short["propellant_kg"] < longer["propellant_kg"]
    assert short["propellant_kg_median"] <= short["propellant_kg"]
    # the quantile propellant and the quantile delta-v obey Tsiolkovsky (to the interpolation of
    # the quantile between two cases through the convex rocket equation)
    assert short["propellant_kg"] == pytest.approx(
        float(propellant_for_delta_v_kg(short["delta_v_m_s"], 20.0, 220.0)), rel=1e-4)


def test_design_cli_sizes_propellant(capsys):
    rc = main(["design", *LOW, "--cb", "0.01", "--launch-from", "2027-01-01", "--launch-to", "2027-01-01",
               "--cases", "3", "--mass-kg", "20", "--thrust-n", "0.02", "--isp-s", "220", "--propellant-kg", "1",
               "--hold-sma-alt-km", "345", "--size-propellant-years", "0.25", "--confidence", "0.9", "--json"])
    assert rc == 0
    row = json.loads(capsys.readouterr().out)["rows"][0]
    ps = row["propellant_sizing"]
    assert ps["hold_years"] == 0.25 and ps["confidence"] == 0.9 and ps["propellant_kg"] > 0
    assert row["propellant_used_kg_p50"] == pytest.approx(1.0)  # the flown system burns all its 1 kg
    assert row["lifetime_years"]["p50"] > 0


def test_compliance_verdicts_for_a_design(capsys, tmp_path):
    rc = main(["compliance", "--end-of-mission", "2027-06-01", *LOW, "--cb", "0.01", "--cases", "4",
               "--out", str(tmp_path), "--json"])
    assert rc == 0
    rep = json.loads(capsys.readouterr().out)
    rules = {r["limit_years"]: r for r in rep["compliance"]["rules"]}
    assert rules[5.0]["probability"] == 1.0 and rules[5.0]["verdict"] == "meets"
    assert rules[25.0]["verdict"] == "meets"
    assert any("C_B 0.01000" in a for a in rep["assumptions"]) and any("MSFC" in a for a in rep["assumptions"])
    md = (tmp_path / "compliance.md").read_text()
    assert "FCC 5-year" in md and "**meets**" in md and "## Assumptions" in md
    assert (tmp_path / "compliance_lifetime.png").stat().st_size > 10_000
    # a high orbit within a 3-year horizon: nothing re-enters, the 5-year rule is not met
    rc = main(["compliance", "--end-of-mission", "2027-06-01", "--perigee-km", "690", "--apogee-km", "710",
               "--inc-deg", "98", "--cb", "0.01", "--cases", "2", "--max-years", "3", "--json"])
    rep = json.loads(capsys.readouterr().out)
    assert rc == 0 and rep["compliance"]["rules"][0]["verdict"] == "does not meet"
    assert rep["compliance"]["rules"][0]["probability"] == 0.0 and rep["compliance"]["lifetime_years"]["p50"] is None


def test_compliance_of_an_object_takes_its_orbit_and_cb_from_the_element_sets(capsys):
    rc = main(["compliance", "--end-of-mission", "2024-01-01", "--histories", str(SAMPLE), "--norad-ids", "41459",
               "--cases", "4", "--json"])
    assert rc == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["subject"] == "NORAD 41459"
    assert any("filtered from all its element sets" in a for a in rep["assumptions"])
    assert rep["compliance"]["rules"][0]["verdict"] == "meets"  # it came down in 2024
    assert rep["compliance"]["lifetime_years"]["p95"] < 1.0


def test_cb_from_mass_area_and_bad_inputs():
    assert design.cb_from_mass_area(100.0, 1.0) == pytest.approx(0.022)
    with pytest.raises(ValueError, match="mass > 0"):
        design.cb_from_mass_area(0.0, 1.0)
    assert main(["design", *LOW, "--launch-from", "2027-01-01", "--launch-to", "2026-01-01", "--cb", "0.01"]) == 1
    assert main(["design", *LOW, "--launch-from", "2027-01-01", "--launch-to", "2027-01-01"]) == 1  # no C_B

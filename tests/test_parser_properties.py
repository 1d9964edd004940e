"""Property tests (hypothesis) over every parser with mutated real inputs.

Seeds: small real extracts in ``tests/data/fuzz/`` (see its README) plus the real
space-weather and MSFC samples. Each example applies 1-4 random mutations (delete, insert or
replace characters from an alphabet of the separators and digits parsers trip over, drop,
duplicate or swap lines, truncate, replace a number by a huge / infinite / NaN one, change
line endings) and asserts the hardening rules:

* no exception escapes except a ``ValueError`` that names the file (a file that is not a
  table at all);
* the report accounts for every data row: read = ok + duplicates + quarantined + skipped;
* every quarantine entry has the file, a line >= 1 (or none for whole-file problems) and a
  documented code;
* everything kept passes the plausibility rules (epoch range, 0 <= e < 1, perigee above the
  surface, finite values, id ranges, space-weather and MSFC value ranges, MSFC completeness);
* damage inside one line of TLE text or CSV costs at most one record.

Bounded for CI: a fixed number of derandomized examples per parser (whole file < 2 min on 2
cores; measured in the commit message).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from leonid_core.catalog.discos import AREA_RANGE_M2, CB_RANGE_M2_PER_KG, MASS_RANGE_KG, load_discos_cb
from leonid_core.catalog.satcat import load_satcat
from leonid_core.elements.omm import parse_gp_csv_text, parse_gp_json_text
from leonid_core.elements.tle import EPOCH_MIN, epoch_max, parse_tle_text
from leonid_core.spaceweather import celestrak_format as swf
from leonid_core.spaceweather import msfc

DATA = Path(__file__).parent / "data"
FUZZ = DATA / "fuzz"

#: every quarantine code the parsers may write (README "Quarantine codes")
ELEMENT_CODES = {"length", "line_number", "checksum", "field_format", "catalog_mismatch", "range",
                 "sgp4_error", "orphan_line", "missing_field", "omm_mismatch", "object_mismatch",
                 "parse_error", "epoch_range", "perigee_below_surface", "id_range"}
SATCAT_CODES = {"parse_error", "id_range", "field_format", "duplicate_id"}

EXAMPLES = 60
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

ALPHABET = ' "\r\n\t,.-+0123456789eE{}[]:\x00Z'
NUMBERS = ["99999999999999999999", "1e999", "-1e999", "nan", "inf", "1e-300", "-0", "0", "5", "1e20", ""]


@st.composite
def mutated(draw, seed: str, max_mutations: int = 4, single_line: bool = False):
    """``seed`` with 1..max_mutations random mutations (``single_line``: one mutation that
    changes no line break and stays inside one line; returns (text, line index))."""
    if single_line:
        lines = seed.split("\n")
        k = draw(st.integers(0, len(lines) - 1))
        line = lines[k]
        pos = draw(st.integers(0, len(line)))
        kind = draw(st.sampled_from(["delete", "insert", "replace"]))
        ch = draw(st.sampled_from([c for c in ALPHABET if c not in "\r\n"]))
        if kind == "delete" and line:
            pos = min(pos, len(line) - 1)
            line = line[:pos] + line[pos + 1:]
        elif kind == "replace" and line:
            pos = min(pos, len(line) - 1)
            line = line[:pos] + ch + line[pos + 1:]
        else:
            line = line[:pos] + ch + line[pos:]
        lines[k] = line
        return "\n".join(lines), k
    text = seed
    for _ in range(draw(st.integers(1, max_mutations))):
        kind = draw(st.sampled_from(["delete", "insert", "replace", "drop_line", "dup_line", "swap_lines",
                                     "truncate", "number", "line_ends"]))
        n = len(text)
        if kind in ("delete", "insert", "replace"):
            pos = draw(st.integers(0, max(n - 1, 0)))
            ch = draw(st.sampled_from(ALPHABET))
            text = {"delete": text[:pos] + text[pos + 1:], "insert": text[:pos] + ch + text[pos:],
                    "replace": text[:pos] + ch + text[pos + 1:]}[kind]
        elif kind in ("drop_line", "dup_line", "swap_lines"):
            lines = text.split("\n")
            i = draw(st.integers(0, len(lines) - 1))
            j = draw(st.integers(0, len(lines) - 1))
            if kind == "drop_line":
                del lines[i]
            elif kind == "dup_line":
                lines.insert(j, lines[i])
            else:
                lines[i], lines[j] = lines[j], lines[i]
            text = "\n".join(lines)
        elif kind == "truncate":
            text = text[: draw(st.integers(0, n))]
        elif kind == "number":
            spans = [m.span() for m in re.finditer(r"\d+(?:\.\d+)?", text)]
            if spans:
                a, b = spans[draw(st.integers(0, len(spans) - 1))]
                text = text[:a] + draw(st.sampled_from(NUMBERS)) + text[b:]
        else:
            text = text.replace("\r\n", "\n").replace("\n", draw(st.sampled_from(["\r", "\r\n", "\n"])))
    return text


def _check_elements(df: pd.DataFrame, rep, source: str) -> None:
    assert rep.n_read == rep.n_ok + rep.n_duplicates + rep.n_quarantined + rep.n_skipped_other
    assert rep.n_ok == len(df) and rep.n_quarantined == len(rep.quarantine)
    for e in rep.quarantine:
        assert e.source == source and e.code in ELEMENT_CODES, e
        assert e.line is None or e.line >= 1
    if len(df):
        assert (df["epoch"] >= EPOCH_MIN).all() and (df["epoch"] <= epoch_max()).all()
        assert ((df["eccentricity"] >= 0) & (df["eccentricity"] < 1)).all()
        assert (df["perigee_alt_km"] > 0).all()
        num = df.select_dtypes("number")
        assert np.isfinite(num.to_numpy(dtype=float)).all()
        assert df["norad_id"].between(1, 999_999_999).all()


def _seed(name: str) -> str:
    return (FUZZ / name).read_text()


# --------------------------------------------------------------------------- elements
TLE_SEED = _seed("4814_6sets.tle")
CSV_SEED = _seed("46719_gp_history_6rows.csv")
JSON_SEED = _seed("37820_gp_history_4objects.json")


def test_seeds_parse_cleanly():
    for parse, seed, n in ((parse_tle_text, TLE_SEED, 6), (parse_gp_csv_text, CSV_SEED, 6),
                           (parse_gp_json_text, JSON_SEED, 4)):
        df, rep = parse(seed, "seed")
        assert rep.n_read == n and rep.n_quarantined == 0 and rep.n_ok + rep.n_duplicates == n


@SETTINGS
@given(mutated(TLE_SEED))
def test_tle_text_mutations(text):
    _check_elements(*parse_tle_text(text, "f.tle"), "f.tle")


@SETTINGS
@given(mutated(TLE_SEED, single_line=True))
def test_tle_damage_in_one_line_costs_at_most_one_element_set(case):
    text, _ = case
    df, rep = parse_tle_text(text, "f.tle")
    _check_elements(df, rep, "f.tle")
    assert len(df) >= 5


@SETTINGS
@given(mutated(CSV_SEED))
def test_gp_csv_mutations(text):
    try:
        df, rep = parse_gp_csv_text(text, "f.csv")
    except ValueError as exc:  # only a damaged header makes the file unreadable
        assert str(exc).startswith("f.csv:") and "header" in str(exc)
        return
    _check_elements(df, rep, "f.csv")


@SETTINGS
@given(mutated(CSV_SEED, single_line=True))
def test_gp_csv_damage_in_one_row_costs_that_row_only(case):
    text, k = case
    try:
        df, rep = parse_gp_csv_text(text, "f.csv")
    except ValueError as exc:
        assert k == 0 and "header" in str(exc)
        return
    _check_elements(df, rep, "f.csv")
    if k > 0:  # (k = 7 is the empty line after the last line break: garbage there is a 7th record)
        assert rep.n_read == (7 if k == 7 and text.split("\n")[7].strip() else 6)
        assert len(df) + rep.n_duplicates >= 5 and rep.n_quarantined <= 1
        assert all(e.line == k + 1 for e in rep.quarantine)


@SETTINGS
@given(mutated(JSON_SEED))
def test_gp_json_mutations(text):
    try:
        df, rep = parse_gp_json_text(text, "f.json")
    except ValueError as exc:  # not a JSON array / object at all
        assert str(exc).startswith("f.json")
        return
    _check_elements(df, rep, "f.json")


# --------------------------------------------------------------------------- catalog
SATCAT_CSV_SEED = _seed("satcat_8rows.csv")
SATCAT_JSON_SEED = _seed("satcat_spacetrack_4objects.json")


def _loaded(load, path: Path):
    """``load(path)``; None when it raised the one clear error of a file that is not a table
    at all, which must name the file."""
    try:
        return load(path)
    except ValueError as exc:
        assert str(path) in str(exc)
        return None


def _check_satcat(path: Path) -> None:
    sc = _loaded(load_satcat, path)
    if sc is None:
        return
    r = sc.report
    assert r.n_read == r.n_ok + r.n_duplicates + r.n_quarantined + r.n_skipped_other
    assert r.n_ok == len(sc.table)
    for e in r.quarantine:
        assert e.source == str(path) and e.code in SATCAT_CODES and e.line >= 1, e
    ids = sc.table["norad_id"]
    assert ids.between(1, 999_999_999).all() and not ids.duplicated().any()


@SETTINGS
@given(mutated(SATCAT_CSV_SEED))
def test_satcat_csv_mutations(tmp_path_factory, text):
    p = tmp_path_factory.mktemp("sc") / "satcat.csv"
    p.write_text(text, encoding="utf-8")
    _check_satcat(p)


@SETTINGS
@given(mutated(SATCAT_JSON_SEED))
def test_satcat_json_mutations(tmp_path_factory, text):
    p = tmp_path_factory.mktemp("sc") / "satcat.json"
    p.write_text(text, encoding="utf-8")
    _check_satcat(p)


DISCOS_SEED = (FUZZ / "discos_8rows.parquet").read_bytes()


@st.composite
def mutated_bytes(draw, seed: bytes):
    data = bytearray(seed)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["flip", "truncate", "zero"]))
        pos = draw(st.integers(0, len(data) - 1))
        if kind == "flip":
            data[pos] ^= 1 << draw(st.integers(0, 7))
        elif kind == "truncate":
            del data[pos:]
            if not data:
                break
        else:
            data[pos:pos + 16] = bytes(len(data[pos:pos + 16]))
    return bytes(data)


@settings(SETTINGS, max_examples=40)
@given(mutated_bytes(DISCOS_SEED))
def test_discos_parquet_damage(tmp_path_factory, blob):
    p = tmp_path_factory.mktemp("d") / "discos.parquet"
    p.write_bytes(blob)
    d = _loaded(load_discos_cb, p)
    if d is None:
        return
    t = d.table
    # every object with a usable id has a C_B or a problem, never both
    assert not t["norad_id"].isin(d.problems["norad_id"]).any()
    assert d.n_rows >= d.n_without_norad_id + len(t) + len(d.problems)
    assert sum(d.without_norad_id_by_reason.values()) == d.n_without_norad_id
    assert t["mass_kg"].between(*MASS_RANGE_KG).all() and t["xsect_avg_m2"].between(*AREA_RANGE_M2).all()
    assert t["cb_m2_per_kg"].between(*CB_RANGE_M2_PER_KG).all()
    assert t["norad_id"].between(1, 999_999_999).all() and not t["norad_id"].duplicated().any()


# --------------------------------------------------------------------------- space weather
SW_CSV_SEED = _seed("SW-All_120days.csv")
SW_TXT_SEED = (DATA / "spaceweather" / "SW-All_excerpt.txt").read_text()


SW_CODES = {"sw_format", "sw_range", "sw_date", "sw_conflict"}
SW_TXT_REF = swf.load_sw_txt(DATA / "spaceweather" / "SW-All_excerpt.txt")
SW_CSV_REF = swf.load_sw_csv(FUZZ / "SW-All_120days.csv")


def _check_sw(path: Path):
    """The hardening rules for one parsed space-weather file; returns the history (None when
    the file as a whole is unreadable, which must be a ValueError naming it)."""
    h = _loaded(swf.parse_space_weather, path)
    if h is None:
        return None
    r = h.report
    assert r.n_read == r.n_ok + r.n_duplicates + r.n_quarantined + r.n_skipped_other
    assert r.n_quarantined == len(r.quarantine) and r.n_ok == int(h.valid.sum())
    for e in r.quarantine:
        assert e.source == str(path) and e.code in SW_CODES and e.line >= 1, e
    v = h.valid
    lo, hi = swf.F107_DAILY_RANGE_SFU
    for a in (h.f107_obs, h.f107_adj):
        assert ((a[v] >= lo) & (a[v] <= hi)).all() and np.isnan(a[~v]).all()
    lo, hi = swf.AP_RANGE
    assert ((h.ap_3h[v] >= lo) & (h.ap_3h[v] <= hi)).all() and ((h.ap_daily[v] >= lo) & (h.ap_daily[v] <= hi)).all()
    assert (np.diff(h.dates.astype(np.int64)) == 1).all()
    assert set(h.gaps) == {str(d) for d in h.dates[~v]}
    # no NaN ever reaches NRLMSISE-00: every usable time gives finite inputs, the others raise
    if h.n_observed >= 81 and h.valid[:h.n_observed].sum() >= 81:
        from leonid_core.spaceweather.history import HistoricalSpaceWeather, SpaceWeatherGapError

        try:
            src = HistoricalSpaceWeather(h)
        except ValueError:  # e.g. too few observed rows left
            return h
        t = np.arange(*src.coverage_mjd, 0.125) + 0.01
        ok = src.usable(t)
        if ok.any():
            m = src.msis_inputs(t[ok])
            assert np.isfinite(m.f107).all() and np.isfinite(m.f107a).all() and np.isfinite(m.ap).all()
        if (~ok).any():
            with pytest.raises(SpaceWeatherGapError, match="no usable space weather for"):
                src.msis_inputs(t[~ok][:1])
    return h


@SETTINGS
@given(mutated(SW_CSV_SEED))
def test_space_weather_csv_mutations(tmp_path_factory, text):
    p = tmp_path_factory.mktemp("sw") / "SW-All.csv"
    p.write_text(text, encoding="ascii", errors="replace")
    _check_sw(p)


@SETTINGS
@given(mutated(SW_TXT_SEED))
def test_space_weather_fixed_width_mutations(tmp_path_factory, text):
    p = tmp_path_factory.mktemp("sw") / "SW-All.txt"
    p.write_text(text, encoding="ascii", errors="replace")
    _check_sw(p)


def _costs_at_most_that_day(h, ref, text, k):
    """A mutation inside line k changed nothing but (at most) the day of that line."""
    r = h.report
    assert r.n_quarantined <= 1 and all(e.line == k + 1 for e in r.quarantine)
    assert int((~h.valid).sum()) <= 1
    common = np.intersect1d(h.dates[h.valid], ref.dates)
    assert common.size >= ref.ndays - 1
    i, j = ((common - x.dates[0]).astype(int) for x in (h, ref))
    for name in ("f107_obs", "f107_adj", "ap_daily", "ap_3h"):
        a, b = getattr(h, name)[i], getattr(ref, name)[j]
        same = (a == b) if a.ndim == 1 else (a == b).all(axis=1)
        assert same.sum() >= a.shape[0] - 1  # only the damaged line's own values may differ (still plausible)


@SETTINGS
@given(mutated(SW_CSV_SEED, single_line=True))
def test_space_weather_csv_damage_in_one_row_costs_that_day_only(tmp_path_factory, case):
    text, k = case
    p = tmp_path_factory.mktemp("sw") / "SW-All.csv"
    p.write_text(text, encoding="ascii", errors="replace")
    h = _check_sw(p)
    if h is None:
        assert k == 0  # only a damaged header makes the file unreadable
        return
    if k > 0:
        _costs_at_most_that_day(h, SW_CSV_REF, text, k)


@SETTINGS
@given(mutated(SW_TXT_SEED, single_line=True))
def test_space_weather_fixed_width_damage_in_one_row_costs_that_day_only(tmp_path_factory, case):
    text, k = case
    line = SW_TXT_SEED.split("\n")[k]
    if not line[:1].isdigit():  # keyword/section lines are the file's structure, not a row
        return
    p = tmp_path_factory.mktemp("sw") / "SW-All.txt"
    p.write_text(text, encoding="ascii", errors="replace")
    h = _check_sw(p)
    assert h is not None
    _costs_at_most_that_day(h, SW_TXT_REF, text, k)


# --------------------------------------------------------------------------- MSFC
MSFC_SEED = (DATA / "msfc" / "may2010f10.txt").read_text()


@SETTINGS
@given(mutated(MSFC_SEED))
def test_msfc_issue_mutations(text):
    try:
        issue = msfc.parse_issue_text(text, "may2010f10.txt")
    except msfc.MsfcFormatError as exc:
        assert str(exc).startswith("may2010f10.txt") and exc.code in {"msfc_format", "msfc_range",
                                                                      "msfc_incomplete"}
        return
    assert len(issue.months) >= msfc.MIN_ISSUE_MONTHS
    assert (np.diff(issue.months.astype(np.int64)) == 1).all()
    lo, hi = msfc.F107_RANGE_SFU
    for a in (issue.f107_p95, issue.f107_p50, issue.f107_p5):
        assert ((a >= lo) & (a <= hi)).all()
    assert (issue.f107_p95 >= issue.f107_p50).all() and (issue.f107_p50 >= issue.f107_p5).all()


def test_msfc_archive_with_a_damaged_issue_loads_the_rest(tmp_path):
    from leonid_core.io import msfc_files

    (tmp_path / "may2010f10.txt").write_text(MSFC_SEED[: len(MSFC_SEED) // 3])
    for n in ("jan2010f10.txt", "aug2012f10.txt"):
        (tmp_path / n).write_bytes((DATA / "msfc" / n).read_bytes())
    arch = msfc_files.load_archive([tmp_path])
    assert [i.name for i in arch.issues] == ["jan2010f10.txt", "aug2012f10.txt"]
    assert [q.source for q in arch.quarantine] == [str(tmp_path / "may2010f10.txt")]


@pytest.mark.parametrize("name", ["4814_6sets.tle", "46719_gp_history_6rows.csv", "37820_gp_history_4objects.json",
                                  "satcat_8rows.csv", "satcat_spacetrack_4objects.json", "SW-All_120days.csv",
                                  "discos_8rows.parquet"])
def test_fuzz_seeds_are_documented(name):
    assert name in (FUZZ / "README.md").read_text()

"""MSFC issues: parsing (all shipped issues + every quirk), the archive, contemporary selection, download cache."""

from __future__ import annotations

import re
import shutil

from pathlib import Path

import numpy as np
import pytest

from leonid_core.spaceweather import msfc

from leonid_core.io import msfc_files as msfc_io
from leonid_core.io.cache import resolve_cache_dir
from leonid_core.io.http import DownloadError
from leonid_core.spaceweather.msfc import MsfcFormatError
from leonid_core.timeutil import datetime64_to_mjd, to_mjd

DATA = Path(__file__).parent / "data" / "msfc"


@pytest.fixture(scope="module")
def shipped():
    return msfc_io.load_archive(include_cache=False)


def _raw_rows(path: Path) -> list[str]:
    """Independent count: lines that start with a 4-digit decimal year."""
    return [ln for ln in path.read_bytes().decode("ascii").splitlines() if re.match(r"^\s*\d{4}\.\d", ln)]


# ---------------------------------------------------------------- every shipped issue
def test_every_shipped_issue_parses(shipped):
    assert len(shipped) == 325
    months = shipped.issue_months
    assert str(months[0]) == "1999-03" and str(months[-1]) == "2026-03"
    assert np.all(np.diff(months).astype(int) == 1)  # one issue every month, none missing
    for iss in shipped:
        assert iss.first_month == iss.issue_month - 6
        assert np.all(np.diff(iss.months).astype(int) == 1)
        assert np.all(iss.f107_p95 >= iss.f107_p50) and np.all(iss.f107_p50 >= iss.f107_p5)
        assert np.all(iss.f107_p5 > 0)
        # rows = data-looking lines minus the identical repeats that were dropped
        assert iss.months.size == len(_raw_rows(Path(iss.source_path))) - iss.n_duplicate_rows
        assert iss.name == msfc.issue_file_name(iss.issue_month)  # naming eras of the data README


def test_default_archive_is_parsed_once_and_read_only(monkeypatch, tmp_path):
    monkeypatch.setenv("LEONID_CACHE", str(tmp_path))  # empty cache: packaged issues only
    a = msfc_io.default_archive()
    assert a is msfc_io.default_archive() and len(a) == 325
    with pytest.raises(ValueError, match="read-only"):
        a.issues[0].f107_p50[0] = 1.0


def test_quirks_counted(shipped):
    q = shipped.quirks
    assert q["issues"] == 325
    assert q["crlf_files"] == 82  # data README: CRLF in 82 files
    dups = {i.name for i in shipped if i.n_duplicate_rows}
    assert dups == {"mar1999f10.txt", "sep1999f10.txt"}  # repeated last rows in mar/sep 1999
    assert q["duplicate_rows"] == 2
    ap_bad = {i.name for i in shipped if i.n_ap_p5_nonpositive}
    assert ap_bad and all(n[3:7] in ("2009", "2010") for n in ap_bad)
    assert q["ap_p5_nonpositive_rows"] == sum(int(np.sum(i.ap_p5 <= 0)) for i in shipped)
    assert q["skipped_files"] == 0


# ---------------------------------------------------------------- single files (tests/data copies)
def test_crlf_and_repeated_last_row():
    iss = msfc.parse_issue(DATA / "mar1999f10.txt")
    assert iss.line_ending == "CRLF" and iss.n_duplicate_rows == 1
    assert str(iss.months[0]) == "1998-09" and str(iss.last_month) == "2018-03"
    assert np.sum(iss.months == np.datetime64("2018-03")) == 1
    assert iss.f107_p50[0] == pytest.approx(127.7) and iss.ap_p5[0] == pytest.approx(12.4)


def test_page_breaks_tabs_and_nonpositive_ap():
    nov = msfc.parse_issue(DATA / "nov2001f10.txt")  # 5 pages, headers repeated mid-table
    assert nov.months.size == len(_raw_rows(DATA / "nov2001f10.txt"))
    assert np.all(np.diff(nov.months).astype(int) == 1)
    aug = msfc.parse_issue(DATA / "aug2012f10.txt")  # tab-separated header
    assert str(aug.first_month) == "2012-02"
    jan = msfc.parse_issue(DATA / "jan2010f10.txt")
    assert jan.n_ap_p5_nonpositive == int(np.sum(jan.ap_p5 <= 0)) > 0
    assert np.min(jan.ap_p5) < 0  # kept as published, only counted


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def _lines(name="may2010f10.txt"):
    return (DATA / name).read_text().splitlines()


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda ls, i: ls.__setitem__(i, ls[i][:30]), "malformed data row"),
        (lambda ls, i: ls.__setitem__(i, ls[i].replace("JUN", "JUX")), "unknown month"),
        (lambda ls, i: ls.insert(i, "<html><body>404 Not Found</body></html>"), "unexpected text"),
        (lambda ls, i: ls.pop(i), "does not follow"),
        (lambda ls, i: ls.insert(i + 1, ls[i].replace(ls[i].split()[2], "299.9")), "repeated with different values"),
    ],
)
def test_malformed_file_names_file_and_line(tmp_path, mutate, message):
    ls = _lines()
    i = next(k for k, ln in enumerate(ls) if " JUN " in ln and k > 20)
    mutate(ls, i)
    p = _write(tmp_path, "may2010f10.txt", "\n".join(ls) + "\n")
    with pytest.raises(MsfcFormatError, match=rf"may2010f10\.txt line \d+: .*{message}"):
        msfc.parse_issue(p)


def test_percentiles_out_of_order_and_wrong_month_rejected(tmp_path):
    ls = _lines()
    i = next(k for k, ln in enumerate(ls) if re.match(r"^\s*\d{4}\.", ln))
    f = ls[i].split()
    ls[i] = ls[i].replace(f" {f[2]} ", f" {float(f[4]) - 1:.1f} ", 1)  # p95 below p5
    with pytest.raises(MsfcFormatError, match="line .*not ordered"):
        msfc.parse_issue(_write(tmp_path, "may2010f10.txt", "\n".join(ls)))
    # the right content under the wrong name: first row is not issue month - 6
    shutil.copy(DATA / "may2010f10.txt", tmp_path / "jun2010f10.txt")
    with pytest.raises(MsfcFormatError, match="jun2010f10.txt line .*expected issue month - 6"):
        msfc.parse_issue(tmp_path / "jun2010f10.txt")
    with pytest.raises(MsfcFormatError, match="not an MSFC F10.7 issue name"):
        msfc.parse_issue_name("may2010ssn.txt")


def test_archive_from_folders_counts_skips_and_duplicates(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    for n in ("may2010f10.txt", "sep2023f10-prd.txt", "may2019f10_prd.txt"):
        shutil.copy(DATA / n, a / n)
    shutil.copy(DATA / "may2010f10.txt", b / "may2010f10.txt")  # identical copy
    (b / "may2010ssn.txt").write_text("sunspot table")
    arch = msfc_io.load_archive([a, b])
    assert [str(m) for m in arch.issue_months] == ["2010-05", "2019-05", "2023-09"]
    assert arch.quirks["duplicate_issue_files"] == 1 and arch.quirks["skipped_files"] == 1
    assert arch.skipped_files[0].endswith("may2010ssn.txt")
    # a different file for the same month is an error naming both
    txt = (DATA / "may2010f10.txt").read_text().replace("  89.7  ", "  89.8  ", 1)
    (b / "may2010f10.txt").write_text(txt)
    arch = msfc_io.load_archive([a, b])
    assert [str(m) for m in arch.issue_months] == ["2010-05", "2019-05", "2023-09"]
    (q,) = arch.quarantine
    assert q.code == "msfc_conflict" and q.source == str(b / "may2010f10.txt") and "differs from" in q.reason
    assert arch.issues[0].source_path == str(a / "may2010f10.txt")


def test_damaged_issues_are_quarantined_and_never_fallen_back_over(tmp_path):
    """Values 1e20, an issue truncated to 14 rows: quarantined with file, line and code; the
    rest of the archive loads; selecting at a date whose issue is quarantined is an error."""
    for n in ("may2010f10.txt", "jan2010f10.txt", "may2019f10_prd.txt"):
        shutil.copy(DATA / n, tmp_path / n)
    ls = _lines("may2010f10.txt")
    i = next(k for k, ln in enumerate(ls) if re.match(r"^\s*\d{4}\.", ln)) + 3
    f = ls[i].split()
    ls[i] = ls[i].replace(f" {f[2]} ", " 1e20 ", 1).replace("1e20", "100000000000000000000.0")
    (tmp_path / "may2010f10.txt").write_text("\n".join(ls) + "\n")
    ls = _lines("jan2010f10.txt")
    first = next(k for k, ln in enumerate(ls) if re.match(r"^\s*\d{4}\.", ln))
    (tmp_path / "jan2010f10.txt").write_text("\n".join(ls[:first + 14]) + "\n")
    arch = msfc_io.load_archive([tmp_path])
    assert [str(m) for m in arch.issue_months] == ["2019-05"]
    by_file = {Path(q.source).name: q for q in arch.quarantine}
    assert by_file["may2010f10.txt"].code == "msfc_range" and by_file["may2010f10.txt"].line == i + 1
    assert by_file["jan2010f10.txt"].code == "msfc_incomplete" and "only 14 monthly rows" in by_file["jan2010f10.txt"].reason
    assert arch.quirks["quarantined_files"] == 2
    with pytest.raises(ValueError, match="quarantined .*may2010f10.txt: msfc_range"):
        msfc.select_issue(arch, "2010-07-01")
    assert msfc.select_issue(arch, "2019-07-01").name == "may2019f10_prd.txt"


# ---------------------------------------------------------------- publication and selection
def test_publication_rule():
    assert msfc.publication_mjd("2010-05") == to_mjd("2010-06-01")
    assert msfc.publication_mjd("2010-12") == to_mjd("2011-01-01")
    assert msfc.publication_mjd("2010-05", "mid-month") == to_mjd("2010-05-15")
    with pytest.raises(ValueError, match="unknown publication rule"):
        msfc.publication_mjd("2010-05", "whenever")


@pytest.mark.parametrize("rule", ["next-month", "mid-month"])
def test_selection_never_returns_an_unpublished_issue(shipped, rule):
    rng = np.random.default_rng(7)
    first_pub = msfc.publication_mjd(shipped.issue_months[0], rule)
    pub_all = msfc.publication_mjd(shipped.issue_months, rule)
    # random instants, plus the instants just before and exactly at every publication
    days = np.concatenate([rng.uniform(first_pub, to_mjd("2027-06-01"), 3000), pub_all - 1e-6, pub_all])
    for t in days:
        if t < first_pub:
            continue
        iss = msfc.select_issue(shipped, float(t), rule=rule)
        assert iss.published_mjd(rule) <= t  # never the future
        later = pub_all[shipped.issue_months > iss.issue_month]
        assert later.size == 0 or later.min() > t  # and the most recent one
    with pytest.raises(ValueError, match="no MSFC issue was published by 1999-03-31"):
        msfc.select_issue(shipped, "1999-03-31T23:59:59", rule="next-month")


def test_selection_examples(shipped):
    assert msfc.select_issue(shipped, "2010-06-15").name == "may2010f10.txt"
    assert msfc.select_issue(shipped, "2010-06-15", rule="mid-month").name == "jun2010f10.txt"
    assert msfc.select_issue(shipped, "2010-06-14", rule="mid-month").name == "may2010f10.txt"
    assert msfc.select_issue(shipped, "2030-01-01").name == "mar2026f10-prd.txt"


# ---------------------------------------------------------------- download cache (no network)
class FakeWeb:
    """url -> bytes; anything else is a 404. Records every request."""

    def __init__(self, pages):
        self.pages = pages
        self.requests = []

    def __call__(self, url, timeout_s):
        self.requests.append(url)
        if url in self.pages:
            return self.pages[url]
        raise DownloadError(url, "HTTP 404 Not Found", 404)


def test_candidate_urls_follow_the_msfc_pattern():
    urls = msfc_io.candidate_urls("2026-04")
    assert urls[0] == "https://www.nasa.gov/wp-content/uploads/2026/04/apr2026f10-prd.txt"
    assert "https://www.nasa.gov/wp-content/uploads/2026/03/apr2026f10-prd.txt" in urls
    assert "https://www.nasa.gov/wp-content/uploads/2026/05/apr2026f10-prd.txt" in urls
    assert msfc_io.candidate_urls("2024-01")[3].endswith("/2023/12/jan2024f10-prd.txt")


def test_fetch_validates_and_writes_atomically(tmp_path):
    good = (DATA / "sep2023f10-prd.txt").read_bytes()
    base = "https://www.nasa.gov/wp-content/uploads"
    web = FakeWeb(
        {
            f"{base}/2023/09/sep2023f10-prd.txt": b"<!DOCTYPE html><html>moved</html>",  # served, but not a table
            f"{base}/2023/08/sep2023f10-prd.txt": (DATA / "may2019f10_prd.txt").read_bytes(),  # another month
            f"{base}/2023/10/sep2023f10-prd.txt": good,
        }
    )
    res = msfc_io.fetch_issue("2023-09", cache_dir=tmp_path, opener=web)
    assert res.path == tmp_path / "sep2023f10-prd.txt" and res.url.endswith("/2023/10/sep2023f10-prd.txt")
    assert res.path.read_bytes() == good
    assert any("not a valid" in a and "unexpected text" in a for a in res.attempts)
    assert any("expected issue month - 6" in a for a in res.attempts)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sep2023f10-prd.txt"]  # no temporary left
    assert msfc_io.load_archive([tmp_path]).issues[0].name == "sep2023f10-prd.txt"
    missing = msfc_io.fetch_issue("2023-10", cache_dir=tmp_path, opener=web)
    assert missing.path is None and len(missing.attempts) == len(msfc_io.candidate_urls("2023-10"))


def test_write_atomic_keeps_old_file_on_failure(tmp_path, monkeypatch):
    p = tmp_path / "x.txt"
    p.write_bytes(b"old")

    def boom(src, dst):
        raise OSError("disk full")

    from leonid_core.io import atomic as atomicio

    monkeypatch.setattr(atomicio.os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        atomicio.atomic_write_bytes(p, b"new")
    assert p.read_bytes() == b"old" and [q.name for q in tmp_path.iterdir()] == ["x.txt"]


def test_update_cache_fetches_months_after_the_archive(tmp_path):
    src = tmp_path / "pkg"
    src.mkdir()
    shutil.copy(DATA / "may2010f10.txt", src)
    arch = msfc_io.load_archive([src])
    # June 2010 is served under the May folder, July not at all (not yet released)
    jun = (msfc_io.packaged_archive_dir() / "jun2010f10.txt").read_bytes()
    web = FakeWeb({"https://www.nasa.gov/wp-content/uploads/2010/05/jun2010f10-prd.txt": jun})
    cache = tmp_path / "cache"
    res = msfc_io.update_cache(arch, until="2010-07", cache_dir=cache, opener=web)
    assert [str(r.issue_month) for r in res.downloaded] == ["2010-06"]
    assert [str(r.issue_month) for r in res.missing] == ["2010-07"]
    assert (cache / "jun2010f10.txt").is_file()  # stored under the canonical name
    merged = msfc_io.load_archive([src, cache])
    assert [str(m) for m in merged.issue_months] == ["2010-05", "2010-06"]
    assert msfc.select_issue(merged, "2010-07-02").name == "jun2010f10.txt"


def test_default_cache_dir_env(monkeypatch, tmp_path):
    monkeypatch.setenv("LEONID_CACHE", str(tmp_path))
    assert resolve_cache_dir("msfc") == tmp_path / "msfc"


def test_month_mid_mjd():
    m = msfc.month_mid_mjd(np.array(["2010-02", "2010-03"], dtype="datetime64[M]"))
    assert m[0] == pytest.approx(datetime64_to_mjd(np.datetime64("2010-02-15")))
    assert m[1] == pytest.approx(datetime64_to_mjd(np.datetime64("2010-03-16T12:00")))

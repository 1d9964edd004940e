"""CelesTrak GP (current element sets) download by NORAD id or group, with an atomic cache.

Queries take the documented form ``https://celestrak.org/NORAD/elements/gp.php?{QUERY}=VALUE&FORMAT=F``
with ``QUERY`` = ``CATNR`` (catalog number) or ``GROUP`` (e.g. ``stations``) and
``FORMAT`` = ``JSON`` / ``CSV`` (OMM keywords, no TLE lines) or ``TLE`` (3-line) / ``2LE``.
CelesTrak refreshes GP data about every two hours and blocks clients that download the
same data repeatedly, so responses are cached (default maximum age 2 h; see
:data:`DEFAULT_MAX_AGE_HOURS`).  Cache files are written to a temporary name and moved
into place (``os.replace``); error replies ("No GP data found", "Invalid query") are
never cached.

The HTTP layer is the opener contract of :mod:`leonid_core.io.http`,
``opener(url, timeout_s) -> bytes`` (default :func:`~leonid_core.io.http.http_get`), replaceable
for tests and proxies; a failed transfer raises :class:`CelesTrakError` naming the URL.  Parsing is :mod:`leonid_core.elements.omm` / :mod:`~leonid_core.elements.tle`.
"""

from __future__ import annotations

import time
import urllib.parse
from collections.abc import Iterable
from pathlib import Path

import pandas as pd

from leonid_core.io.cache import resolve_cache_dir
from leonid_core.elements.omm import parse_gp_csv_text, parse_gp_json_text
from leonid_core.elements.report import IngestReport, ObjectProblem, TLEFormatError
from leonid_core.elements.tidy import empty_tidy_table
from leonid_core.elements.tle import parse_tle_text
from leonid_core.io.atomic import atomic_write_bytes
from leonid_core.io.http import DownloadError, Opener, http_get
from leonid_core.errors import LeonidError

__all__ = [
    "CELESTRAK_GP_URL",
    "DEFAULT_MAX_AGE_HOURS",
    "CelesTrakError",
    "fetch_gp",
    "fetch_gp_many",
    "fetch_gp_raw",
    "gp_url",
]

CELESTRAK_GP_URL = "https://celestrak.org/NORAD/elements/gp.php"
#: CelesTrak updates GP data about every 2 hours; re-downloading sooner gains nothing.
DEFAULT_MAX_AGE_HOURS = 2.0
_FORMATS = {"json": "JSON", "csv": "CSV", "tle": "TLE", "3le": "TLE", "2le": "2LE"}
_EXT = {"json": "json", "csv": "csv", "tle": "tle", "3le": "tle", "2le": "2le"}


class CelesTrakError(LeonidError, RuntimeError):
    """CelesTrak refused the query or the transfer failed (message names the URL)."""


def gp_url(catnr: int | None = None, group: str | None = None, fmt: str = "json") -> str:
    """The GP query URL for exactly one of ``catnr`` / ``group`` in format ``fmt``."""
    if (catnr is None) == (group is None):
        raise ValueError("give exactly one of catnr or group")
    f = _FORMATS.get(fmt.lower())
    if f is None:
        raise ValueError(f"unknown CelesTrak GP format {fmt!r} (known: {', '.join(_FORMATS)})")
    if catnr is not None:
        if int(catnr) <= 0:
            raise ValueError(f"catalog number must be positive, got {catnr}")
        q = {"CATNR": str(int(catnr))}
    else:
        if not group or not all(c.isalnum() or c in "-_" for c in group):
            raise ValueError(f"invalid CelesTrak group name {group!r}")
        q = {"GROUP": group}
    q["FORMAT"] = f
    return f"{CELESTRAK_GP_URL}?{urllib.parse.urlencode(q)}"


def _cache_file(cache_dir: Path, catnr, group, fmt: str) -> Path:
    key = f"CATNR-{int(catnr)}" if catnr is not None else f"GROUP-{group}"
    return cache_dir / f"gp_{key}.{_EXT[fmt.lower()]}"


def _error_reply(body: bytes) -> str | None:
    head = body[:200].decode("utf-8", errors="replace").strip()
    if not head:
        return "empty reply"
    for marker in ("No GP data found", "Invalid query", "Invalid request"):
        if head.lower().startswith(marker.lower()):
            return head.splitlines()[0]
    if head.lower().startswith("<!doctype") or head.lower().startswith("<html"):
        return "HTML page instead of GP data"
    return None


def fetch_gp_raw(
    *,
    catnr: int | None = None,
    group: str | None = None,
    fmt: str = "json",
    cache_dir: str | Path | None = None,
    max_age_hours: float | None = DEFAULT_MAX_AGE_HOURS,
    opener: Opener | None = None,
    timeout_s: float = 60.0,
) -> tuple[bytes, str]:
    """Raw GP reply and its source label (cache path or URL).

    Replies are cached as ``<cache_dir>/gp_CATNR-<n>.<ext>`` / ``gp_GROUP-<name>.<ext>``
    (default folder ``$LEONID_CACHE/celestrak`` or the user cache).  A cached reply younger than
    ``max_age_hours`` is returned without a request (``None``: any cached reply is used;
    ``0``: always download).  Error replies raise :class:`CelesTrakError` and are not cached.
    """
    url = gp_url(catnr, group, fmt)
    path = _cache_file(resolve_cache_dir("celestrak", cache_dir), catnr, group, fmt)
    if path.exists():
        age_h = (time.time() - path.stat().st_mtime) / 3600.0
        if max_age_hours is None or age_h < max_age_hours:
            return path.read_bytes(), str(path)
    try:
        body = (opener or http_get)(url, timeout_s)
    except OSError as exc:  # DownloadError from the opener contract, or any transfer error
        raise CelesTrakError(str(exc) if isinstance(exc, DownloadError) else f"{url}: download failed ({exc})") from exc
    err = _error_reply(body)
    if err is not None:
        raise CelesTrakError(f"{url}: {err}")
    atomic_write_bytes(path, body)
    return body, str(path)


def fetch_gp(
    *,
    catnr: int | None = None,
    group: str | None = None,
    fmt: str = "json",
    strict: bool = False,
    **kw,
) -> tuple[pd.DataFrame, IngestReport]:
    """Current GP element sets (one object or a group) as a tidy table + ingest report.

    JSON/CSV carry OMM keywords only, so their TLE lines are exported by sgp4
    (``lines_synthesized``); ``fmt="tle"`` keeps CelesTrak's own lines.  Other keywords as
    in :func:`fetch_gp_raw`.  For ``catnr``, element sets of other objects are quarantined.
    """
    body, label = fetch_gp_raw(catnr=catnr, group=group, fmt=fmt, **kw)
    text = body.decode("utf-8-sig")
    expected = None if catnr is None else int(catnr)
    f = fmt.lower()
    if f == "json":
        return parse_gp_json_text(text, label, strict=strict, expected_norad_id=expected)
    if f == "csv":
        return parse_gp_csv_text(text, label, strict=strict, expected_norad_id=expected)
    return parse_tle_text(text, label, "2le" if f == "2le" else "3le", strict=strict, expected_norad_id=expected)


def fetch_gp_many(
    catnrs: Iterable[int], *, fmt: str = "json", strict: bool = False, **kw
) -> tuple[pd.DataFrame, IngestReport]:
    """:func:`fetch_gp` for several catalog numbers, one request each (cached).

    An object CelesTrak has no data for ("No GP data found", e.g. decayed) is reported
    as an object problem, not an error (``strict=True`` raises)."""
    frames, report = [], IngestReport()
    for c in sorted({int(i) for i in catnrs}):
        try:
            df, rep = fetch_gp(catnr=c, fmt=fmt, strict=strict, **kw)
        except CelesTrakError as exc:
            if "No GP data found" not in str(exc):
                raise
            p = ObjectProblem(c, gp_url(c, None, fmt), "CelesTrak has no current GP data")
            if strict:
                raise TLEFormatError(p) from exc
            report.object_problems.append(p)
            continue
        frames.append(df)
        report.merge(rep)
    frames = [f for f in frames if len(f)]
    if not frames:
        return empty_tidy_table(), report
    df = pd.concat(frames, ignore_index=True).sort_values(["norad_id", "epoch"], kind="stable").reset_index(drop=True)
    report.n_objects = int(df["norad_id"].nunique())
    return df, report

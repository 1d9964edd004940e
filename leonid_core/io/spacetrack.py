"""Space-Track access: ``gp_history`` by NORAD ids / id ranges, ``satcat``, ``decay``,
and reading Space-Track bulk-archive zip files.

Network access goes through the ``spacetrack`` client (python-astrodynamics), which
throttles every request to Space-Track's published API limits -- fewer than
**30 requests per minute and 300 per hour** (``SpaceTrackClient`` builds two
``rush`` throttles, ``Quota.per_minute(30)`` and ``Quota.per_hour(300)``, and sleeps
when either is exhausted; it also retries once after a "violated your query rate
limit" reply).  Those throttles use fixed windows, which can let up to twice the
limit through around a window boundary, so :class:`SpaceTrackSource` adds its own
:class:`SlidingWindowLimiter` (same 30/min and 300/h, over *any* 60 s / 3600 s span)
in front of every request it sends.  Both hold per object: one source keeps one
client for its lifetime; processes sharing an account must share a ``rush`` store
(``rush_store=``, e.g. Redis) and should not run sources in parallel.
Space-Track further asks that ``gp_history`` be downloaded once and kept (use
the cache: raw responses are stored and never re-requested), ``satcat`` at most
once a day and ``decay`` at most once a week (cached per UTC day / ISO week).

Credentials come from the environment (``SPACETRACK_USERNAME`` /
``SPACETRACK_PASSWORD``) or from an injected getter (e.g. a Prefect Secret wired by
the tasks layer).  They are read only when a request is made, held in
:class:`SpaceTrackCredentials` whose ``repr``/``str`` are redacted, passed only to the
client, and never logged or put in error messages.

Parsing is :mod:`leonid_core.elements.omm` / :mod:`~leonid_core.elements.tle` (Space-Track JSON/CSV field names as written).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import io
import json
import logging
import os
import time
import zipfile
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from leonid_core.io.cache import resolve_cache_dir
from leonid_core.elements.omm import parse_gp_csv_text, parse_gp_json_text
from leonid_core.elements.report import IngestReport, ObjectProblem, TLEFormatError
from leonid_core.elements.tidy import empty_tidy_table
from leonid_core.elements.tle import parse_tle_lines
from leonid_core.io.atomic import atomic_write_bytes
from leonid_core.errors import LeonidError

__all__ = [
    "ENV_PASSWORD",
    "ENV_USERNAME",
    "SPACETRACK_RATE_LIMITS",
    "SlidingWindowLimiter",
    "SpaceTrackCredentials",
    "SpaceTrackCredentialsError",
    "SpaceTrackSource",
    "credentials_from_env",
    "norad_id_batches",
    "read_bulk_archive",
    "resolve_credentials",
]

log = logging.getLogger(__name__)

ENV_USERNAME = "SPACETRACK_USERNAME"
ENV_PASSWORD = "SPACETRACK_PASSWORD"

#: Space-Track's published API limits, enforced by the ``spacetrack`` client.
SPACETRACK_RATE_LIMITS = {"requests_per_minute": 30, "requests_per_hour": 300}


class SpaceTrackCredentialsError(LeonidError, RuntimeError):
    """Credentials are missing or were refused (the message never contains them)."""


@dataclass(frozen=True)
class SpaceTrackCredentials:
    """A Space-Track login.  ``repr``/``str`` are redacted; do not log the fields."""

    username: str = field(repr=False)
    password: str = field(repr=False)

    def __post_init__(self):
        if not isinstance(self.username, str) or not isinstance(self.password, str) or not self.username or not self.password:
            raise SpaceTrackCredentialsError("Space-Track credentials must be two non-empty strings")

    def __repr__(self) -> str:
        return "SpaceTrackCredentials(<redacted>)"

    __str__ = __repr__


#: A credentials getter returns credentials, a (username, password) pair, or a mapping
#: with ``username``/``password`` keys (what a Prefect JSON Secret would hold).
CredentialsGetter = Callable[[], "SpaceTrackCredentials | tuple[str, str] | Mapping[str, str]"]


def credentials_from_env(environ: Mapping[str, str] | None = None) -> SpaceTrackCredentials:
    """Credentials from ``SPACETRACK_USERNAME`` / ``SPACETRACK_PASSWORD``."""
    env = os.environ if environ is None else environ
    user, pw = env.get(ENV_USERNAME, ""), env.get(ENV_PASSWORD, "")
    missing = [n for n, v in ((ENV_USERNAME, user), (ENV_PASSWORD, pw)) if not v]
    if missing:
        raise SpaceTrackCredentialsError(
            f"Space-Track credentials not configured: environment variable(s) {', '.join(missing)} "
            "unset or empty (or pass a credentials getter)"
        )
    return SpaceTrackCredentials(user, pw)


def resolve_credentials(getter: CredentialsGetter | None = None) -> SpaceTrackCredentials:
    """Credentials from ``getter`` (if given) else from the environment."""
    if getter is None:
        return credentials_from_env()
    value = getter()
    if isinstance(value, SpaceTrackCredentials):
        return value
    if isinstance(value, Mapping):
        try:
            return SpaceTrackCredentials(str(value["username"]), str(value["password"]))
        except KeyError:
            raise SpaceTrackCredentialsError(
                "credentials getter returned a mapping without 'username' and 'password' keys"
            ) from None
    if isinstance(value, tuple) and len(value) == 2:
        return SpaceTrackCredentials(*value)
    raise SpaceTrackCredentialsError(
        f"credentials getter returned a {type(value).__name__}; expected SpaceTrackCredentials, "
        "a (username, password) tuple or a mapping"
    )


def norad_id_batches(norad_ids: Iterable[int], max_per_query: int = 100) -> list[list[int]]:
    """Sorted unique ids split into lists of at most ``max_per_query`` (one query each)."""
    ids = sorted({int(i) for i in norad_ids})
    if any(i <= 0 for i in ids):
        raise ValueError(f"NORAD ids must be positive, got {[i for i in ids if i <= 0][:5]}")
    if max_per_query < 1:
        raise ValueError("max_per_query must be >= 1")
    return [ids[k : k + max_per_query] for k in range(0, len(ids), max_per_query)]


class SlidingWindowLimiter:
    """Blocks until a request fits every ``(max_requests, window_s)`` limit over the
    trailing window (default Space-Track's 30 per 60 s and 300 per 3600 s).

    ``clock`` (monotonic seconds) and ``sleep`` are injectable for tests.
    """

    def __init__(
        self,
        limits: tuple[tuple[int, float], ...] = (
            (SPACETRACK_RATE_LIMITS["requests_per_minute"], 60.0),
            (SPACETRACK_RATE_LIMITS["requests_per_hour"], 3600.0),
        ),
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ):
        if not limits or any(n < 1 or w <= 0 for n, w in limits):
            raise ValueError(f"invalid rate limits {limits!r}")
        self.limits = tuple((int(n), float(w)) for n, w in limits)
        self._clock, self._sleep = clock, sleep
        self._times: deque[float] = deque()
        self._horizon = max(w for _, w in self.limits)
        self.total_wait_s = 0.0

    def acquire(self, n: int = 1) -> None:
        """Wait (if needed) until ``n`` more requests fit every limit, then record them."""
        if any(n > lim for lim, _ in self.limits):
            raise ValueError(f"cannot acquire {n} requests at once under limits {self.limits}")
        while True:
            now = self._clock()
            while self._times and now - self._times[0] >= self._horizon:
                self._times.popleft()
            wait = 0.0
            for lim, w in self.limits:
                recent = [t for t in self._times if now - t < w]
                excess = len(recent) + n - lim
                if excess > 0:  # the `excess` oldest requests in the window must age out first
                    wait = max(wait, recent[excess - 1] + w - now)
            if wait <= 0.0:
                self._times.extend([now] * n)
                return
            log.info("Space-Track rate limit reached: waiting %.1f s", wait)
            self.total_wait_s += wait
            self._sleep(wait)


def _range_chunks(first: int, last: int, width: int) -> list[tuple[int, int]]:
    if first <= 0 or last < first:
        raise ValueError(f"invalid NORAD id range {first}--{last}")
    if width < 1:
        raise ValueError("range width must be >= 1")
    return [(a, min(a + width - 1, last)) for a in range(first, last + 1, width)]


def _iso(t) -> str:
    if isinstance(t, str):
        return t
    return pd.Timestamp(t).strftime("%Y-%m-%d %H:%M:%S")


def _default_client_factory(rush_store=None, cache_path=None):
    def factory(identity: str, password: str):
        from spacetrack import SpaceTrackClient

        return SpaceTrackClient(identity=identity, password=password, rush_store=rush_store, cache_path=cache_path)

    return factory


class SpaceTrackSource:
    """Space-Track queries with caching, returning tidy tables / DataFrames.

    ``credentials``: a getter (see :func:`resolve_credentials`); default: environment.
    ``client_factory(identity, password)`` builds the client (default: a
    ``spacetrack.SpaceTrackClient`` with its built-in 30/min + 300/h throttles; a custom
    factory must provide ``generic_request`` and ``close`` and is responsible for the limits).
    ``cache_dir``: raw responses are written there atomically (``<cache_dir>/<class>/<key>.<fmt>``)
    and reused; default ``leonid_core.io.cache.cache_dir("spacetrack")``.  A cached
    ``satcat`` reply is keyed by UTC day and ``decay`` by ISO week, so they refresh at
    most daily / weekly; ``gp_history`` replies never expire (delete the file to refetch).
    ``limiter``: request limiter (default :class:`SlidingWindowLimiter`, 30/min + 300/h).
    Use as a context manager or call :meth:`close` (logs out).
    """

    def __init__(
        self,
        credentials: CredentialsGetter | None = None,
        *,
        client_factory: Callable[[str, str], object] | None = None,
        cache_dir: str | Path | None = None,
        rush_store=None,
        limiter: SlidingWindowLimiter | None = None,
    ):
        self._getter = credentials
        self.limiter = limiter or SlidingWindowLimiter()
        self._factory = client_factory or _default_client_factory(rush_store=rush_store)
        self.cache_dir = resolve_cache_dir("spacetrack", cache_dir)
        self._client = None
        self._classes_used: set[str] = set()
        self.n_requests = 0  # requests issued through this source (cache hits excluded)

    def __repr__(self) -> str:
        state = "connected" if self._client is not None else "not connected"
        return f"SpaceTrackSource(cache_dir={str(self.cache_dir)!r}, {state})"

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        """Log out and close the client (if one was created)."""
        if self._client is not None:
            client, self._client = self._client, None
            self._classes_used.clear()
            client.close()

    # -- plumbing ------------------------------------------------------------

    def _get_client(self):
        if self._client is None:
            cred = resolve_credentials(self._getter)
            self._client = self._factory(cred.username, cred.password)
        return self._client

    def _cache_path(self, kind: str, key: str, ext: str) -> Path:
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in key)
        if len(safe) > 120:
            safe = safe[:80] + "_" + hashlib.sha256(key.encode()).hexdigest()[:16]
        return self.cache_dir / kind / f"{safe}.{ext}"

    def _request(self, class_: str, cache_key: str | None, fmt: str, **predicates) -> tuple[str, str]:
        """(raw text, source label) of one request, served from cache when present."""
        label = f"spacetrack:{class_}?" + "&".join(f"{k}={v}" for k, v in predicates.items())
        path = self._cache_path(class_, cache_key, fmt)
        if path.exists():
            log.debug("Space-Track %s served from cache %s", class_, path)
            return path.read_text(encoding="utf-8"), str(path)
        # Budget the client's own extra requests too: the login on a new client and the
        # one-off ``modeldef`` (predicate list) request for each request class it first uses.
        tokens = 1 + (self._client is None) + (class_ not in self._classes_used)
        self.limiter.acquire(tokens)
        client = self._get_client()
        self._classes_used.add(class_)
        log.info("Space-Track request %s", label)
        try:
            text = client.generic_request(class_, format=fmt, **predicates)
        except Exception as exc:  # the spacetrack client raises its own AuthenticationError
            if type(exc).__name__ == "AuthenticationError":
                self.close()  # drop the unauthenticated client
                raise SpaceTrackCredentialsError("Space-Track refused the configured credentials") from None
            raise
        self.n_requests += 1
        if not isinstance(text, str):
            text = "\n".join(text) if not isinstance(text, bytes) else text.decode("utf-8")
        atomic_write_bytes(path, text.encode("utf-8"))
        return text, str(path)

    @staticmethod
    def _parse(text: str, fmt: str, label: str, **kw) -> tuple[pd.DataFrame, IngestReport]:
        if fmt == "json":
            stripped = text.strip()
            if stripped.startswith("{") and '"error"' in stripped[:200]:
                raise ValueError(f"{label}: Space-Track error reply: {stripped[:300]}")
            return parse_gp_json_text(text, label, **kw)
        return parse_gp_csv_text(text, label, **kw)

    # -- gp_history ----------------------------------------------------------

    def gp_history(
        self,
        norad_ids: Iterable[int] | None = None,
        *,
        norad_range: tuple[int, int] | None = None,
        epoch_range: tuple | None = None,
        ids_per_query: int = 100,
        range_width: int = 500,
        fmt: str = "json",
        strict: bool = False,
    ) -> tuple[pd.DataFrame, IngestReport]:
        """Element-set history of the listed objects (``norad_ids``, in batches of
        ``ids_per_query`` ids per request) or of an inclusive id range ``norad_range``
        (``first--last``, split into sub-ranges of ``range_width`` ids per request),
        optionally limited to ``epoch_range`` (start, end) [UTC].

        Returns the combined tidy table (validated, deduplicated, sorted) and the
        ingest report.  Requests are ordered by ``NORAD_CAT_ID, EPOCH``.
        """
        if (norad_ids is None) == (norad_range is None):
            raise ValueError("give exactly one of norad_ids or norad_range")
        if fmt not in ("json", "csv"):
            raise ValueError(f"fmt must be 'json' or 'csv', not {fmt!r}")
        extra = {}
        ekey = ""
        if epoch_range is not None:
            a, b = _iso(epoch_range[0]), _iso(epoch_range[1])
            extra["epoch"] = f"{a}--{b}"
            ekey = f"_epoch_{a}--{b}"
        queries: list[tuple[str, str]] = []  # (predicate value, cache key)
        if norad_ids is not None:
            for batch in norad_id_batches(norad_ids, ids_per_query):
                value = ",".join(str(i) for i in batch)
                digest = hashlib.sha256(value.encode()).hexdigest()[:12]
                queries.append((value, f"ids_{batch[0]}-{batch[-1]}_n{len(batch)}_{digest}{ekey}"))
        else:
            for a, b in _range_chunks(int(norad_range[0]), int(norad_range[1]), range_width):
                queries.append((f"{a}--{b}", f"range_{a}--{b}{ekey}"))
        frames, report = [], IngestReport()
        for value, key in queries:
            text, label = self._request("gp_history", key, fmt, norad_cat_id=value, orderby="NORAD_CAT_ID,EPOCH", **extra)
            df, rep = self._parse(text, fmt, label, strict=strict)
            frames.append(df)
            report.merge(rep)
        return _combine(frames, report)

    # -- satcat / decay ------------------------------------------------------

    def satcat(self, norad_ids: Iterable[int] | None = None, *, ids_per_query: int = 500, **predicates):
        """SATCAT rows (Space-Track field names) as a :class:`leonid_core.catalog.satcat.Satcat`.

        ``norad_ids`` (batched) and/or further Space-Track predicates (e.g.
        ``decay="<2025-01-01"``, ``object_type="DEBRIS"``).  Cached per UTC day.
        """
        from leonid_core.catalog.satcat import load_satcat

        day = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d")
        rows = self._json_rows("satcat", norad_ids, ids_per_query, day, predicates)
        return load_satcat(pd.DataFrame(rows), source="spacetrack:satcat")

    def decay(self, norad_ids: Iterable[int] | None = None, *, ids_per_query: int = 500, **predicates) -> pd.DataFrame:
        """Space-Track ``decay`` records: ``norad_id``, ``decay_epoch`` (datetime64[ns]),
        ``msg_type``, ``precedence`` plus the raw fields.  Cached per ISO week."""
        y, w, _ = _dt.datetime.now(_dt.UTC).isocalendar()
        rows = self._json_rows("decay", norad_ids, ids_per_query, f"{y}-W{w:02d}", predicates)
        df = pd.DataFrame(rows)
        if df.empty:
            return pd.DataFrame(columns=["norad_id", "decay_epoch", "msg_type", "precedence"])
        for c in ("NORAD_CAT_ID", "DECAY_EPOCH"):
            if c not in df:
                raise ValueError(f"spacetrack:decay reply lacks field {c}")
        df.insert(0, "norad_id", pd.to_numeric(df["NORAD_CAT_ID"]).astype("int64"))
        df.insert(1, "decay_epoch", pd.to_datetime(df["DECAY_EPOCH"], format="mixed").astype("datetime64[ns]"))
        df.insert(2, "msg_type", df.get("MSG_TYPE"))
        df.insert(3, "precedence", pd.to_numeric(df.get("PRECEDENCE"), errors="coerce"))
        return df.sort_values(["norad_id", "precedence"], kind="stable").reset_index(drop=True)

    def _json_rows(self, class_, norad_ids, ids_per_query, period_key, predicates) -> list[dict]:
        pkey = "_".join(f"{k}-{v}" for k, v in sorted(predicates.items()))
        batches = [None] if norad_ids is None else norad_id_batches(norad_ids, ids_per_query)
        rows: list[dict] = []
        for batch in batches:
            preds = dict(predicates)
            key = f"{period_key}_{pkey}"
            if batch is not None:
                value = ",".join(str(i) for i in batch)
                preds["norad_cat_id"] = value
                key += f"_ids_{batch[0]}-{batch[-1]}_{hashlib.sha256(value.encode()).hexdigest()[:12]}"
            text, label = self._request(class_, key, "json", **preds)
            try:
                data = json.loads(text)
            except json.JSONDecodeError as exc:
                raise ValueError(f"{label}: invalid JSON from Space-Track ({exc.msg} at line {exc.lineno})") from exc
            if isinstance(data, dict) and "error" in data:
                raise ValueError(f"{label}: Space-Track error reply: {data['error']}")
            if isinstance(data, dict) and "data" in data:
                data = data["data"]
            if not isinstance(data, list):
                raise ValueError(f"{label}: expected a JSON list of records")
            rows.extend(data)
        return rows


def _combine(frames: list[pd.DataFrame], report: IngestReport) -> tuple[pd.DataFrame, IngestReport]:
    """Concatenate per-request tables; re-deduplicate across requests (counted)."""
    from leonid_core.elements.tidy import DEDUP_COLUMNS

    frames = [f for f in frames if len(f)]
    if not frames:
        report.n_ok = 0
        return empty_tidy_table(), report
    df = pd.concat(frames, ignore_index=True)
    df = df.sort_values(["norad_id", "epoch", "source_file", "source_line"], kind="stable").reset_index(drop=True)
    dup = df.duplicated(DEDUP_COLUMNS, keep="first")
    if dup.any():
        report.n_duplicates += int(dup.sum())
        report.n_ok -= int(dup.sum())
        df = df.loc[~dup].reset_index(drop=True)
    report.n_objects = int(df["norad_id"].nunique())
    report.n_epoch_conflicts = int(df.duplicated(["norad_id", "epoch"], keep="first").sum())
    return df, report


# ---------------------------------------------------------------------------
# bulk archives
# ---------------------------------------------------------------------------

_TEXT_SUFFIXES = {".txt": "auto", ".tle": "auto", ".3le": "3le", ".2le": "2le"}


def read_bulk_archive(
    path: str | Path,
    norad_ids: Iterable[int] | None = None,
    *,
    strict: bool = False,
) -> tuple[pd.DataFrame, IngestReport]:
    """Read a Space-Track bulk-archive zip (members: TLE text ``.txt``/``.tle``/``.3le``/
    ``.2le``, or GP ``.csv``/``.json``; nested ``.zip`` members are read recursively).

    TLE text is streamed member by member; with ``norad_ids`` only those objects are
    validated and kept (others counted in ``n_skipped_other``) -- pass it for the large
    yearly archives.  Record sources are labelled ``archive.zip!member``.  Members of
    other types are reported as object problems.  Returns the combined tidy table
    (deduplicated across members) and the report.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"bulk archive {path} not found")
    try:
        zf = zipfile.ZipFile(path)
    except zipfile.BadZipFile as exc:
        raise ValueError(f"{path}: not a zip archive ({exc})") from exc
    keep = None if norad_ids is None else sorted({int(i) for i in norad_ids})
    with zf:
        return _read_zip(zf, str(path), keep, strict)


def _read_zip(zf: zipfile.ZipFile, label: str, keep, strict: bool) -> tuple[pd.DataFrame, IngestReport]:
    frames, report = [], IngestReport()
    for info in zf.infolist():
        if info.is_dir():
            continue
        name = info.filename
        src = f"{label}!{name}"
        suffix = Path(name).suffix.lower()
        if suffix == ".zip":
            with zf.open(info) as fh:
                inner = zipfile.ZipFile(io.BytesIO(fh.read()))
            with inner:
                df, rep = _read_zip(inner, src, keep, strict)
        elif suffix in _TEXT_SUFFIXES:
            with zf.open(info) as fh:
                lines = io.TextIOWrapper(fh, encoding="utf-8", errors="strict", newline=None)
                try:
                    df, rep = parse_tle_lines(lines, src, _TEXT_SUFFIXES[suffix], strict=strict, norad_ids=keep)
                except UnicodeDecodeError as exc:
                    raise ValueError(f"{src}: not UTF-8 text ({exc})") from exc
        elif suffix in (".csv", ".json"):
            text = zf.read(info).decode("utf-8-sig")
            parser = parse_gp_csv_text if suffix == ".csv" else parse_gp_json_text
            df, rep = parser(text, src, strict=strict, norad_ids=keep)
        else:
            problem = ObjectProblem(None, src, f"unsupported archive member type {suffix or '(none)'}")
            if strict:
                raise TLEFormatError(problem)
            report.object_problems.append(problem)
            continue
        frames.append(df)
        report.merge(rep)
    return _combine(frames, report)

"""Space-Track and CelesTrak I/O against recorded responses (never the live services).

Space-Track: the real ``spacetrack.SpaceTrackClient`` runs on an ``httpx2.MockTransport``
that serves recorded replies from tests/data/tle/spacetrack (login, modeldef, gp_history,
satcat, decay; element sets are real Space-Track records from the shared data).  Time is
simulated: the client's rush throttles and our sliding-window limiter read a fake clock
that only advances when they ask to sleep, so rate-limit behaviour is tested in ms.
CelesTrak: the opener is replaced by one that serves tests/data/tle/celestrak files.
"""

from __future__ import annotations

import datetime as dt
import io
import json
import logging
import urllib.parse
import zipfile
from pathlib import Path

import httpx2
import pytest
from rush.stores.dictionary import DictionaryStore
from spacetrack import SpaceTrackClient

from leonid_core.io import celestrak as ct
from leonid_core.io import spacetrack as st
from leonid_core.elements import omm, tle

DATA = Path(__file__).parent / "data" / "tle"
REC = DATA / "spacetrack"
USER, PASSWORD = "operator@example.org", "s3cret-Pa55"


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path, monkeypatch):
    """Default cache folders (leonid_core.io.cache) point into the test's tmp dir."""
    monkeypatch.setenv("LEONID_CACHE", str(tmp_path / "leonid-cache"))


class FakeClock:
    def __init__(self):
        self.t = 0.0
        self.waits: list[float] = []

    def __call__(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.waits.append(s)
        self.t += s


class ClockStore(DictionaryStore):
    """rush store whose notion of 'now' is the fake clock."""

    def current_time(self, tzinfo=dt.UTC):
        return (dt.datetime(2025, 1, 1, tzinfo=dt.UTC) + dt.timedelta(seconds=self.clock.t)).astimezone(tzinfo)


class RecordedSpaceTrack:
    """MockTransport handler replaying recorded Space-Track replies."""

    def __init__(self, clock: FakeClock, login_reply: str | None = None):
        self.clock = clock
        self.login_reply = login_reply or (REC / "login.json").read_text()
        self.requests: list[tuple[float, str, dict]] = []
        self.bodies: list[bytes] = []

    def __call__(self, request: httpx2.Request) -> httpx2.Response:
        path = urllib.parse.unquote(request.url.raw_path.decode())
        self.bodies.append(request.content)
        if path.endswith("/ajaxauth/login"):
            self.requests.append((self.clock.t, "login", {}))
            return httpx2.Response(200, text=self.login_reply, headers={"content-type": "application/json"})
        if path.endswith("/ajaxauth/logout"):
            return httpx2.Response(200, json="Successfully logged out")
        parts = path.strip("/").split("/")
        if parts[1] == "modeldef":
            self.requests.append((self.clock.t, "modeldef", {}))
            return httpx2.Response(200, text=(REC / f"modeldef_{parts[3]}.json").read_text())
        assert parts[1:3] == ["query", "class"], path
        cls, kv = parts[3], parts[4:]
        preds = dict(zip(kv[::2], kv[1::2]))
        self.requests.append((self.clock.t, cls, preds))
        name = {
            ("gp_history", "46719"): "gp_history_46719.json",
            ("gp_history", "34600--34604"): "gp_history_34600--34604.json",
            ("satcat", "4814,46719,48252"): "satcat_4814_46719_48252.json",
            ("decay", "46719"): "decay_46719.json",
        }.get((cls, preds.get("norad_cat_id")))
        return httpx2.Response(200, text=(REC / name).read_text() if name else "[]")


@pytest.fixture
def recorded(tmp_path):
    clock = FakeClock()
    handler = RecordedSpaceTrack(clock)
    store = ClockStore()
    store.clock = clock
    created = []

    def factory(identity, password):
        c = SpaceTrackClient(
            identity,
            password,
            httpx_client=httpx2.Client(transport=httpx2.MockTransport(handler)),
            rush_store=store,
            cache_path=tmp_path / "predicates",
        )
        c._ratelimit_wait = clock.sleep  # the client's sleep hook: advance simulated time instead
        created.append(c)
        return c

    def make(**kw):
        return st.SpaceTrackSource(
            lambda: (USER, PASSWORD),
            client_factory=factory,
            limiter=st.SlidingWindowLimiter(clock=clock, sleep=clock.sleep),
            **kw,
        )

    return make, handler, clock, created


# ---------------------------------------------------------------------------
# credentials
# ---------------------------------------------------------------------------


def test_credentials_from_env_and_getters():
    c = st.credentials_from_env({st.ENV_USERNAME: USER, st.ENV_PASSWORD: PASSWORD})
    assert (c.username, c.password) == (USER, PASSWORD)
    assert repr(c) == str(c) == "SpaceTrackCredentials(<redacted>)"
    assert st.resolve_credentials(lambda: {"username": USER, "password": PASSWORD}) == c
    assert st.resolve_credentials(lambda: (USER, PASSWORD)) == c
    with pytest.raises(st.SpaceTrackCredentialsError, match="SPACETRACK_PASSWORD") as exc:
        st.credentials_from_env({st.ENV_USERNAME: USER})
    assert USER not in str(exc.value)
    with pytest.raises(st.SpaceTrackCredentialsError, match="mapping without"):
        st.resolve_credentials(lambda: {"user": USER})


def test_credentials_never_in_repr_logs_or_errors(recorded, caplog, monkeypatch):
    make, handler, _clock, _created = recorded
    monkeypatch.delenv(st.ENV_USERNAME, raising=False)
    with caplog.at_level(logging.DEBUG), make() as src:
        src.gp_history([46719])
        assert USER not in repr(src) and PASSWORD not in repr(src)
    assert USER not in caplog.text and PASSWORD not in caplog.text
    # ... but the login form did carry them to Space-Track
    assert any(PASSWORD.encode() in b for b in handler.bodies)


def test_refused_login_raises_without_leaking(tmp_path):
    clock = FakeClock()
    handler = RecordedSpaceTrack(clock, login_reply='{"Login": "Failed"}')

    def factory(identity, password):
        return SpaceTrackClient(
            identity, password, httpx_client=httpx2.Client(transport=httpx2.MockTransport(handler)),
            cache_path=tmp_path,
        )

    src = st.SpaceTrackSource(lambda: (USER, PASSWORD), client_factory=factory)
    with pytest.raises(st.SpaceTrackCredentialsError) as exc:
        src.gp_history([46719])
    assert USER not in str(exc.value) and PASSWORD not in str(exc.value)


# ---------------------------------------------------------------------------
# gp_history / satcat / decay on recorded replies
# ---------------------------------------------------------------------------


def test_gp_history_by_ids_parses_recorded_reply(recorded, tmp_path):
    make, handler, _clock, _ = recorded
    with make(cache_dir=tmp_path / "cache") as src:
        df, rep = src.gp_history([46719])
    q = [r for r in handler.requests if r[1] == "gp_history"]
    assert len(q) == 1
    assert q[0][2] == {"norad_cat_id": "46719", "orderby": "NORAD_CAT_ID,EPOCH", "format": "json"}
    recs = json.loads((REC / "gp_history_46719.json").read_text())
    lines = {(r["TLE_LINE1"], r["TLE_LINE2"]) for r in recs}
    assert rep.n_read == len(recs) and rep.n_quarantined == 0
    assert rep.n_ok + rep.n_duplicates == len(recs)
    assert set(zip(df["line1"], df["line2"])) <= lines
    assert (df["norad_id"] == 46719).all() and df["epoch"].is_monotonic_increasing
    # the same elements as parsing the recorded file directly
    direct, _ = omm.parse_gp_json_text((REC / "gp_history_46719.json").read_text(), "direct")
    assert df["mean_motion_rev_per_day"].tolist() == direct["mean_motion_rev_per_day"].tolist()


def test_gp_history_range_and_epoch_predicates(recorded):
    make, handler, _clock, _ = recorded
    with make() as src:
        df, rep = src.gp_history(norad_range=(34600, 34604), epoch_range=("2009-03-17", "2009-04-01"))
        assert (df["norad_id"] == 34602).all() and rep.n_ok == len(df) > 0
        src.gp_history(norad_range=(1, 1200), range_width=500)
    ranges = [r[2]["norad_cat_id"] for r in handler.requests if r[1] == "gp_history"]
    assert ranges == ["34600--34604", "1--500", "501--1000", "1001--1200"]
    first = next(r for r in handler.requests if r[1] == "gp_history")[2]
    assert first["epoch"] == "2009-03-17--2009-04-01"


def test_gp_history_batches_ids_and_caches(recorded, tmp_path):
    make, handler, _clock, _ = recorded
    ids = [46719, 5, 7, 9, 11]
    with make(cache_dir=tmp_path / "c") as src:
        src.gp_history(ids, ids_per_query=2)
        n = src.n_requests
        _df, rep = src.gp_history(ids, ids_per_query=2)  # served from cache
        assert src.n_requests == n == 3
    batches = [r[2]["norad_cat_id"] for r in handler.requests if r[1] == "gp_history"]
    assert batches == ["5,7", "9,11", "46719"]
    assert len(list((tmp_path / "c" / "gp_history").glob("*.json"))) == 3
    assert rep.n_ok > 0 and not list((tmp_path / "c").rglob(".*"))


def test_satcat_and_decay(recorded):
    make, _handler, _clock, _ = recorded
    with make() as src:
        sc = src.satcat([48252, 4814, 46719])
        dec = src.decay([46719])
    assert sc.has_rcs_size
    t = sc.table.set_index("norad_id")
    assert t.loc[4814, "object_type"] == "ROCKET BODY" and t.loc[4814, "rcs_size"] == "LARGE"
    assert str(t.loc[4814, "decay_date"].date()) == "2024-04-06"
    assert dec["norad_id"].tolist() == [46719]
    assert str(dec["decay_epoch"].iloc[0].date()) == "2025-09-03"


def test_rate_limits_30_per_minute_and_300_per_hour(recorded):
    make, handler, clock, _created = recorded
    with make() as src:
        src.gp_history(range(1, 302), ids_per_query=1)  # 301 gp_history requests (+ login + modeldef)
    times = sorted(t for t, cls, _ in handler.requests)
    assert len(times) == 303

    def max_in_window(w):
        j, best = 0, 0
        for i, t in enumerate(times):
            while times[j] <= t - w:
                j += 1
            best = max(best, i - j + 1)
        return best

    assert max_in_window(60.0) <= 30
    assert max_in_window(3600.0) <= 300
    assert times[-1] - times[0] >= 3600.0  # request 301 had to wait for the hourly window
    assert clock.waits  # the limiters did block (in simulated time)


def test_sliding_window_limiter_unit():
    clock = FakeClock()
    lim = st.SlidingWindowLimiter(limits=((3, 10.0),), clock=clock, sleep=clock.sleep)
    stamps = []
    for _ in range(7):
        lim.acquire()
        stamps.append(clock.t)
    assert stamps == [0, 0, 0, 10, 10, 10, 20]
    lim.acquire(2)  # needs two free slots: the requests at 10 s must age out
    assert clock.t == 20 and lim.total_wait_s == 20
    lim.acquire(2)
    assert clock.t == 30
    with pytest.raises(ValueError):
        lim.acquire(4)
    with pytest.raises(ValueError):
        st.SlidingWindowLimiter(limits=((0, 1.0),))


def test_id_batches_validation():
    assert st.norad_id_batches([5, 3, 3, 9, 1], 2) == [[1, 3], [5, 9]]
    with pytest.raises(ValueError, match="positive"):
        st.norad_id_batches([0, 1])


# ---------------------------------------------------------------------------
# bulk archives
# ---------------------------------------------------------------------------


def test_read_bulk_archive(tmp_path):
    inner = io.BytesIO()
    with zipfile.ZipFile(inner, "w") as z:
        z.write(DATA / "histories" / "46719.csv", "gp/46719.csv")
    path = tmp_path / "tle2024.zip"
    text_4814 = (DATA / "histories" / "4814.tle").read_text()
    text_19822 = (DATA / "histories" / "19822.tle").read_text()
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("tle2024.txt", text_4814 + text_19822)
        z.writestr("nested.zip", inner.getvalue())
        z.writestr("readme.pdf", b"%PDF")
    df, rep = st.read_bulk_archive(path)
    assert sorted(df["norad_id"].unique()) == [4814, 19822, 46719]
    assert [p.reason for p in rep.object_problems] == ["unsupported archive member type .pdf"]
    assert rep.n_read == rep.n_ok + rep.n_duplicates + rep.n_quarantined
    assert any(s.endswith("tle2024.zip!nested.zip!gp/46719.csv") for s in df["source_file"].unique())
    only, rep2 = st.read_bulk_archive(path, norad_ids=[19822])
    n19822 = sum(ln.startswith("1 ") for ln in text_19822.splitlines())
    assert (only["norad_id"] == 19822).all() and len(only) == len(df[df["norad_id"] == 19822])
    assert rep2.n_read == rep.n_read and rep2.n_skipped_other == rep.n_read - n19822
    assert rep2.n_ok == rep2.n_read - rep2.n_skipped_other - rep2.n_duplicates - rep2.n_quarantined
    with pytest.raises(ValueError, match="not a zip"):
        (tmp_path / "bad.zip").write_text("no")
        st.read_bulk_archive(tmp_path / "bad.zip")


# ---------------------------------------------------------------------------
# CelesTrak
# ---------------------------------------------------------------------------

CT = DATA / "celestrak"


class RecordedCelesTrak:
    def __init__(self):
        self.urls: list[str] = []

    def __call__(self, url: str, timeout_s: float) -> bytes:
        self.urls.append(url)
        q = dict(urllib.parse.parse_qsl(urllib.parse.urlsplit(url).query))
        key = f"CATNR-{q['CATNR']}" if "CATNR" in q else f"GROUP-{q['GROUP']}"
        ext = {"JSON": "json", "CSV": "csv", "TLE": "tle", "2LE": "2le"}[q["FORMAT"]]
        f = CT / f"gp_{key}.{ext}"
        return f.read_bytes() if f.exists() else b"No GP data found"


def test_gp_url():
    assert ct.gp_url(catnr=25544) == "https://celestrak.org/NORAD/elements/gp.php?CATNR=25544&FORMAT=JSON"
    assert ct.gp_url(group="stations", fmt="tle").endswith("?GROUP=stations&FORMAT=TLE")
    with pytest.raises(ValueError):
        ct.gp_url(catnr=1, group="x")
    with pytest.raises(ValueError):
        ct.gp_url(group="a/b")


def test_celestrak_formats_agree_and_cache_is_used(tmp_path):
    fetch = RecordedCelesTrak()
    got = {}
    for fmt in ("json", "csv", "tle"):
        df, rep = ct.fetch_gp(catnr=48252, fmt=fmt, cache_dir=tmp_path, opener=fetch)
        assert rep.n_ok == 1 and rep.n_quarantined == 0
        got[fmt] = df.iloc[0]
    for c in ("epoch", "mean_motion_rev_per_day", "eccentricity", "inclination_deg", "bstar_per_earth_radii"):
        assert got["json"][c] == got["csv"][c] == got["tle"][c], c
    assert len(fetch.urls) == 3
    ct.fetch_gp(catnr=48252, fmt="json", cache_dir=tmp_path, opener=fetch)  # fresh cache: no request
    assert len(fetch.urls) == 3
    ct.fetch_gp(catnr=48252, fmt="json", cache_dir=tmp_path, opener=fetch, max_age_hours=0)
    assert len(fetch.urls) == 4
    assert (tmp_path / "gp_CATNR-48252.json").read_bytes() == (CT / "gp_CATNR-48252.json").read_bytes()


def test_celestrak_group_and_missing_object(tmp_path):
    fetch = RecordedCelesTrak()
    df, rep = ct.fetch_gp(group="test-group", fmt="tle", opener=fetch)  # default cache folder
    assert sorted(df["norad_id"]) == [4814, 48252]
    assert (tmp_path / "leonid-cache" / "celestrak" / "gp_GROUP-test-group.tle").exists()
    with pytest.raises(ct.CelesTrakError, match="No GP data found"):
        ct.fetch_gp(catnr=4815, cache_dir=tmp_path, opener=fetch)
    assert not (tmp_path / "gp_CATNR-4815.json").exists()  # error replies are not cached
    many, rep = ct.fetch_gp_many([48252, 4815], cache_dir=tmp_path, opener=fetch)
    assert many["norad_id"].tolist() == [48252]
    assert [(p.norad_id, p.reason) for p in rep.object_problems] == [(4815, "CelesTrak has no current GP data")]


def test_celestrak_cache_write_is_atomic(tmp_path, monkeypatch):
    fetch = RecordedCelesTrak()
    ct.fetch_gp(catnr=48252, fmt="tle", cache_dir=tmp_path / "ct", opener=fetch)
    cached = tmp_path / "ct" / "gp_CATNR-48252.tle"
    before = cached.read_bytes()
    import os

    def fail(*a, **k):
        raise OSError("simulated crash during rename")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError):
        ct.fetch_gp_raw(
            catnr=48252, fmt="tle", cache_dir=tmp_path / "ct", opener=lambda u, t: b"garbage that never lands",
            max_age_hours=0,
        )
    monkeypatch.undo()
    assert cached.read_bytes() == before
    assert [p.name for p in cached.parent.iterdir()] == [cached.name]


# ---------------------------------------------------------------------------
# Space-Track as the source of ingest and of the forecast's latest element sets
# ---------------------------------------------------------------------------


def test_spacetrack_histories_feed_ingest(recorded, tmp_path):
    """gp_history + decay of recorded replies -> a histories directory ingest reads; other
    objects' index rows are kept; a second run asks Space-Track nothing and adds nothing."""
    from leonid_core.io.latest_elements import fetch_spacetrack_histories
    from leonid_core.io.tle_store import ingest_histories_dir

    make, handler, _clock, _ = recorded
    root = tmp_path / "hist"
    root.mkdir()
    (root / "index.csv").write_text("norad_id,decay_date,format,source\n4814,2024-04-06,3le,earlier run\n")
    (root / "histories").mkdir()
    (root / "histories" / "4814.tle").write_text((DATA / "histories" / "4814.tle").read_text())
    with make(cache_dir=tmp_path / "cache") as src:
        fetch_spacetrack_histories([46719], root, source=src)
        _, rep = fetch_spacetrack_histories([99999], root, source=src)
        n = src.n_requests
        before = (root / "histories" / "46719.tle").read_text()
        fetch_spacetrack_histories([46719], root, source=src)
        assert src.n_requests == n  # raw replies cached: gp_history is downloaded once
    assert (root / "histories" / "46719.tle").read_text() == before
    assert [p.norad_id for p in rep.object_problems] == [99999]  # no data: reported, not dropped silently
    index = (root / "index.csv").read_text().splitlines()
    assert index[0] == "norad_id,decay_date,format,source" and index[1].startswith("4814,2024-04-06,3le,earlier run")
    assert index[2].startswith("46719,2025-09-03,3le,spacetrack gp_history ")  # decay record of type Historical
    recs = json.loads((REC / "gp_history_46719.json").read_text())
    store_report = ingest_histories_dir(root, tmp_path / "store")
    assert store_report.n_objects == 2 and store_report.n_quarantined == 0
    assert len({r["TLE_LINE1"] for r in recs}) == before.count("\n1 46719")  # every distinct set, once
    assert not any(PASSWORD in p.read_text() for p in root.rglob("*") if p.is_file())


def test_forecast_latest_sets_use_the_spacetrack_getter(recorded, tmp_path, monkeypatch):
    """The latest-element-set fetch takes a credentials getter (flows pass env-or-Secret);
    without configured credentials Space-Track is skipped with a note, never an error."""
    from leonid_core.io import latest_elements as le

    monkeypatch.delenv(st.ENV_USERNAME, raising=False)
    monkeypatch.delenv(st.ENV_PASSWORD, raising=False)
    served = {}

    def fake_gp_many(ids, fmt):  # CelesTrak offline
        raise ct.CelesTrakError("https://celestrak.org/...: download failed (offline)")

    monkeypatch.setattr(ct, "fetch_gp_many", fake_gp_many)
    notes: list[str] = []
    with pytest.raises(le.LatestElementsUnavailable):
        le.fetch_latest_element_sets([46719], tmp_path / "w", notes=notes)
    assert "Space-Track not used (credentials not configured)" in notes

    make, handler, _clock, _ = recorded
    base = make(cache_dir=tmp_path / "cache")

    class Recorded(st.SpaceTrackSource):  # the recorded client behind the getter given
        def __init__(self, credentials=None, **kw):
            served["getter"] = credentials
            self.__dict__.update(base.__dict__)

    monkeypatch.setattr(st, "SpaceTrackSource", Recorded)
    notes = []
    root = le.fetch_latest_element_sets([46719], tmp_path / "w", notes=notes,  # noqa: E501
                                        history_days=36500, spacetrack_credentials=lambda: (USER, PASSWORD))
    assert served["getter"]() == (USER, PASSWORD)
    assert (root / "histories" / "46719.tle").read_text().count("\n1 46719") >= 1
    assert any(r[1] == "gp_history" for r in handler.requests)
    assert not any(PASSWORD in n for n in notes)


def test_flows_resolve_spacetrack_credentials_from_env_or_secret(prefect_api, monkeypatch):
    from prefect.blocks.system import Secret

    from flows import credentials

    monkeypatch.setenv(st.ENV_USERNAME, USER)
    monkeypatch.setenv(st.ENV_PASSWORD, PASSWORD)
    assert credentials.spacetrack_credentials() == st.SpaceTrackCredentials(USER, PASSWORD)
    monkeypatch.delenv(st.ENV_PASSWORD)
    monkeypatch.setattr(credentials, "SPACETRACK_SECRET_BLOCK", "leonid-test-spacetrack")
    with pytest.raises(st.SpaceTrackCredentialsError, match="leonid-test-spacetrack") as exc:
        credentials.spacetrack_credentials()
    assert PASSWORD not in str(exc.value)
    Secret(value={"username": USER, "password": PASSWORD}).save("leonid-test-spacetrack", overwrite=True)
    got = credentials.spacetrack_credentials()
    assert got == st.SpaceTrackCredentials(USER, PASSWORD) and PASSWORD not in repr(got)


def test_cli_ingest_from_spacetrack_without_credentials_is_one_clear_error(tmp_path, monkeypatch, capsys):
    from flows.cli import main

    monkeypatch.delenv(st.ENV_USERNAME, raising=False)
    monkeypatch.delenv(st.ENV_PASSWORD, raising=False)
    monkeypatch.delenv("PREFECT_API_URL", raising=False)
    monkeypatch.setattr("flows.runtime.configured_api_url", lambda: None)  # no Prefect API: no Secret lookup
    rc = main(["ingest", "--from-spacetrack", "--norad-ids", "46719", "--histories", str(tmp_path / "h"),
               "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert rc == 1 and "SPACETRACK_USERNAME" in err and "Traceback" not in err

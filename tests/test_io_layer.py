"""One I/O layer: one atomic writer (leonid_core.io.atomic) and one HTTP opener contract
(leonid_core.io.http) used by every downloader. Local files and a test-started
127.0.0.1 HTTP server only."""

from __future__ import annotations

import ast
import http.server
import threading
from pathlib import Path

import pandas as pd
import pytest

from leonid_core.io import atomic, celestrak, msfc_files, spaceweather_files, tle_store
from leonid_core.io.http import DownloadError, http_get

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).parent / "data"


# --------------------------------------------------------------------------- atomic writer
def test_atomic_output_replaces_on_success_and_keeps_the_old_file_on_error(tmp_path):
    p = tmp_path / "sub" / "f.bin"
    with atomic.atomic_output(p) as tmp:
        assert tmp.parent == p.parent and tmp.name.startswith(".f.bin.")
        tmp.write_bytes(b"one")
    assert p.read_bytes() == b"one"
    with pytest.raises(RuntimeError, match="check failed"):
        with atomic.atomic_output(p) as tmp:
            tmp.write_bytes(b"two")
            raise RuntimeError("check failed")
    assert p.read_bytes() == b"one" and [q.name for q in p.parent.iterdir()] == ["f.bin"]


def test_tle_store_partition_write_is_atomic(tmp_path, monkeypatch):
    from leonid_core.elements.history import parse_history_file

    df, _ = parse_history_file(DATA / "cb" / "43155_excerpt.tle", "3le")
    final = tle_store.write_object(tmp_path, 43155, df)
    before = final.read_bytes()

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(atomic.os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        tle_store.write_object(tmp_path, 43155, df.iloc[:10])
    assert final.read_bytes() == before
    assert [q.name for q in final.parent.iterdir()] == ["data.parquet"]  # no temporary left


def _calls(path: Path, module: str, attrs: set[str]) -> list[str]:
    """Lines calling ``module.attr(...)`` (e.g. ``os.replace``) in a source file."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        f = getattr(node, "func", None)
        if (isinstance(node, ast.Call) and isinstance(f, ast.Attribute) and f.attr in attrs
                and isinstance(f.value, (ast.Name, ast.Attribute)) and ast.unparse(f.value).endswith(module)):
            out.append(f"{path.relative_to(ROOT).as_posix()}:{node.lineno} {ast.unparse(f)}")
    return out


def test_only_the_io_layer_replaces_files_or_opens_urls():
    """os.replace / tempfile.mkstemp only in io/atomic.py (the artefact store commits whole
    directories with os.rename, a different operation); urlopen only in io/http.py."""
    offenders = []
    for path in sorted(p for d in ("leonid_core", "flows", "tasks") for p in (ROOT / d).rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel != "leonid_core/io/atomic.py":
            offenders += _calls(path, "os", {"replace"}) + _calls(path, "tempfile", {"mkstemp", "NamedTemporaryFile"})
        if rel != "leonid_core/io/http.py":
            offenders += _calls(path, "request", {"urlopen"})
    assert offenders == []
    assert _calls(ROOT / "leonid_core/io/atomic.py", "os", {"replace"})  # the check sees real calls


# --------------------------------------------------------------------------- one opener contract
class Web:
    """opener(url, timeout_s) -> bytes serving fixed pages; anything else a DownloadError 404."""

    def __init__(self, pages: dict[str, bytes]):
        self.pages, self.requests = pages, []

    def __call__(self, url: str, timeout_s: float) -> bytes:
        assert timeout_s > 0
        self.requests.append(url)
        if url in self.pages:
            return self.pages[url]
        raise DownloadError(url, "HTTP 404 Not Found", 404)


def test_every_downloader_takes_the_same_opener(tmp_path):
    gp = (DATA / "tle" / "celestrak").glob("*.json")
    gp_body = next(iter(sorted(gp))).read_bytes()
    issue = (DATA / "msfc" / "sep2023f10-prd.txt").read_bytes()
    sw = (DATA / "spaceweather" / "SW-All_excerpt.csv").read_bytes()
    gp_url = celestrak.gp_url(catnr=48252, fmt="json")
    issue_url = msfc_files.candidate_urls("2023-09")[0]
    sw_url = spaceweather_files.CELESTRAK_SW_URL
    web = Web({gp_url: gp_body, issue_url: issue, sw_url: sw})

    body, _ = celestrak.fetch_gp_raw(catnr=48252, fmt="json", cache_dir=tmp_path / "ct", opener=web)
    res = msfc_files.fetch_issue("2023-09", cache_dir=tmp_path / "msfc", opener=web)
    path = spaceweather_files.download_space_weather(sw_url, tmp_path / "sw", opener=web)
    assert body == gp_body and res.path.read_bytes() == issue and path.read_bytes() == sw
    assert web.requests == [gp_url, issue_url, sw_url]


def test_a_failed_download_names_the_url_everywhere(tmp_path):
    web = Web({})
    with pytest.raises(celestrak.CelesTrakError, match=r"CATNR=48252.*HTTP 404"):
        celestrak.fetch_gp_raw(catnr=48252, fmt="json", cache_dir=tmp_path, opener=web)
    res = msfc_files.fetch_issue("2023-09", cache_dir=tmp_path, opener=web)
    assert res.path is None and all(a.endswith(": HTTP 404") for a in res.attempts)
    with pytest.raises(DownloadError, match=r"SW-All\.csv: HTTP 404") as exc:
        spaceweather_files.download_space_weather(cache_dir=tmp_path, opener=web)
    assert exc.value.status == 404
    assert not list(tmp_path.iterdir())  # nothing cached from failures


@pytest.fixture
def local_http(tmp_path):
    (tmp_path / "page.txt").write_bytes(b"x" * 1000)

    class Handler(http.server.SimpleHTTPRequestHandler):
        def __init__(self, *a, **kw):
            super().__init__(*a, directory=str(tmp_path), **kw)

        def log_message(self, *a):  # keep the test output clean
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(5)


def test_http_get_against_a_real_local_server(local_http):
    assert http_get(f"{local_http}/page.txt", 5.0) == b"x" * 1000
    with pytest.raises(DownloadError, match="HTTP 404") as exc:
        http_get(f"{local_http}/missing.txt", 5.0)
    assert exc.value.status == 404
    with pytest.raises(DownloadError, match="larger than 999 bytes") as exc:
        http_get(f"{local_http}/page.txt", 5.0, max_bytes=999)
    assert exc.value.status is None
    assert isinstance(exc.value, OSError)


def test_http_get_network_error_is_a_download_error():
    with pytest.raises(DownloadError, match="download failed") as exc:
        http_get("http://127.0.0.1:9/nothing-listens-here", 2.0)
    assert exc.value.status is None


def test_parquet_helper_is_the_same_writer(tmp_path):
    p = atomic.atomic_write_parquet(tmp_path / "t.parquet", pd.DataFrame({"x": [1, 2]}))
    assert pd.read_parquet(p)["x"].tolist() == [1, 2]

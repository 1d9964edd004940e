"""The MSFC archive's content is part of the predictive and forecast keys: a newly downloaded
(or changed) issue in the cache recomputes instead of reusing artefacts built without it."""

from __future__ import annotations

import shutil

from leonid_core.io.msfc_files import archive_dirs, packaged_archive_dir
from tasks import backtest_tasks as bt


def test_archive_sha_follows_the_cache_content(tmp_path, monkeypatch):
    monkeypatch.setenv("LEONID_CACHE", str(tmp_path / "cache"))
    base = bt.msfc_archive_sha()
    assert archive_dirs() == [packaged_archive_dir()]  # no cache folder yet
    cache = tmp_path / "cache" / "msfc"
    cache.mkdir(parents=True)
    issue = sorted(p for p in packaged_archive_dir().iterdir() if p.is_file())[-1]
    shutil.copy(issue, cache / issue.name)
    with_copy = bt.msfc_archive_sha()
    assert archive_dirs() == [packaged_archive_dir(), cache]
    assert with_copy != base  # the cache is read, so it is in the key
    assert bt.msfc_archive_sha() == with_copy  # deterministic
    (cache / issue.name).write_bytes(issue.read_bytes().replace(b"1", b"2", 1))
    assert bt.msfc_archive_sha() not in (base, with_copy)  # a changed issue changes the key

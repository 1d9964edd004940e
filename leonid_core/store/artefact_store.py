"""Content-addressed artefact store on any fsspec URL: every stage output, keyed by what produced it.

Layout
------
``<root>/<stage>/<key>/`` holds one artefact: readable files (Parquet for tables,
JSON for summaries) and a ``meta.json`` manifest describing it::

    {"stage": "propagate", "key": "3f9c0a1b2c3d4e5f", "params": {...},
     "code_version": "propagate-3", "upstream": {"cb": "91ab..."},
     "created_utc": "2026-01-02T03:04:05Z", "leonid_version": "0.1.0",
     "files": {"cases": {"file": "cases.parquet", "kind": "table", "rows": 21,
                         "bytes": 4096, "sha256": "9f86d0..."}, ...}}

``root`` is a local path or any fsspec URL: ``file://``, ``s3://BUCKET/PREFIX`` (extra
``[cluster]``: s3fs; endpoint and credentials from the standard AWS environment, e.g.
``AWS_ENDPOINT_URL``), ``gs://`` (gcsfs), ``memory://`` (tests). Keys are
:func:`leonid_core.store.keys.make_key`; the same parameters give the same key on every backend.

An artefact **is committed iff** ``<root>/<stage>/<key>/meta.json`` exists, and it is
**valid iff** that manifest parses and every file it lists has the recorded size and
sha256 (:meth:`ArtefactStore.verify`, run before every reuse and on every read). A damaged
or incomplete artefact is never reused: :func:`leonid_core.store.steps.cached_step`
discards and recomputes it (``recomputed_damaged`` in the stage counts).

Commit protocol
---------------
Files are written under a private temporary prefix ``<root>/.tmp/<stage>.<key>.<host>.<pid>.<rand>/``
with their sha256 computed from the bytes written.

* Local filesystem: the files are fsynced, ``meta.json`` is written last inside the
  temporary directory, and the directory is renamed to ``<root>/<stage>/<key>`` (atomic;
  a rename onto an existing non-empty directory fails, so when two writers compute the
  same key the first rename wins and the second discards its copy and reports
  ``won=False``).
* Object storage (no rename): if the manifest already exists another writer won (ours is
  discarded); else each payload object is copied server-side to its final key, then the
  manifest is written -- last, as one object PUT, which object stores make visible
  atomically. A crash before the manifest leaves payload objects that no reader trusts
  (and the next writer overwrites); two writers racing on one key can at worst leave a
  manifest whose hashes do not match the payload, which :meth:`verify` detects (the
  artefact is recomputed, never reused).

A killed process leaves only its temporary prefix, which no reader looks at; the flows
call :meth:`ArtefactStore.clean_temp` at the start of every run (dead writers on this
host at once, any writer's after ``older_than_s``).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import hashlib
import io
import json
import os
import pathlib
import re
import secrets
import shutil
import socket
import time
from collections.abc import Iterable, Iterator, Mapping
from typing import Any

from leonid_core.store.keys import (
    KEY_RE,
    canonical,
    json_bytes,
    make_key,
    validate_key,
    validate_stage,
)

__all__ = [
    "ARTEFACTS_ENV",
    "ArtefactDamagedError",
    "ArtefactNotFoundError",
    "ArtefactStore",
    "ArtefactWriter",
    "default_root",
]

#: environment variable naming the default artefact root
ARTEFACTS_ENV = "LEONID_ARTEFACTS"
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$")
_TMP_DIR = ".tmp"
_META = "meta.json"


class ArtefactNotFoundError(FileNotFoundError):
    """The requested artefact (or a file inside it) does not exist in the store."""


class ArtefactDamagedError(ValueError):
    """A committed artefact fails verification: unreadable manifest, missing file, wrong size
    or content hash. Never reused: the cached step recomputes it."""


def default_root() -> str:
    """``$LEONID_ARTEFACTS`` if set (a path or an fsspec URL), else
    ``platformdirs.user_cache_dir("leonid")/artefacts``."""
    env = os.environ.get(ARTEFACTS_ENV)
    if env:
        return env if "://" in env else str(pathlib.Path(env).expanduser())
    import platformdirs

    return str(pathlib.Path(platformdirs.user_cache_dir("leonid")) / "artefacts")


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:32] or "host"


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _write_bytes_durable(path: pathlib.Path, data: bytes) -> None:
    with open(path, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def _fsync_dir(path: pathlib.Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


# --------------------------------------------------------------------------- writer
class ArtefactWriter:
    """Collects the files of one artefact under a private temporary prefix.

    Obtain one from :meth:`ArtefactStore.writer` (a context manager that commits on a
    clean exit and discards on an exception) or :meth:`ArtefactStore.begin`.
    """

    def __init__(self, store: ArtefactStore, stage: str, key: str):
        self.store = store
        self.stage = stage
        self.key = key
        self.tmp_name = f"{stage}.{key}.{_host()}.{os.getpid()}.{secrets.token_hex(4)}"
        if store.local:
            self.tmp_dir: pathlib.Path | str = pathlib.Path(store._join(_TMP_DIR, self.tmp_name))
            self.tmp_dir.mkdir(parents=True)
        else:
            self.tmp_dir = store._join(_TMP_DIR, self.tmp_name)
        self.files: dict[str, dict[str, Any]] = {}
        self.closed = False
        #: metadata committed by :meth:`ArtefactStore.writer` on a clean exit
        self.meta: dict[str, Any] = {}
        #: after commit: True if this writer created the artefact, False if another had
        self.won: bool | None = None

    def _put(self, name: str, suffix: str, data: bytes, entry: dict[str, Any]) -> None:
        if self.closed:
            raise RuntimeError(f"artefact {self.stage}/{self.key} is already committed or aborted")
        if not isinstance(name, str) or not _NAME_RE.match(name) or name == "meta":
            raise ValueError(f"artefact file name {name!r} must match {_NAME_RE.pattern} and not be 'meta'")
        if name in self.files:
            raise ValueError(f"artefact {self.stage}/{self.key}: file {name!r} written twice")
        fname = f"{name}{suffix}"
        if self.store.local:
            _write_bytes_durable(pathlib.Path(self.tmp_dir) / fname, data)
        else:
            self.store.fs.pipe_file(f"{self.tmp_dir}/{fname}", data)
        self.files[name] = {"file": fname, **entry, "bytes": len(data), "sha256": _sha256(data)}

    def write_table(self, name: str, df) -> None:
        """Write a pandas DataFrame as ``<name>.parquet`` (pyarrow; the index is kept
        when it is not a default RangeIndex)."""
        import pandas as pd

        if not isinstance(df, pd.DataFrame):
            raise TypeError(f"write_table({name!r}) expects a pandas DataFrame, got {type(df).__qualname__}")
        buf = io.BytesIO()
        df.to_parquet(buf, engine="pyarrow")
        self._put(name, ".parquet", buf.getvalue(),
                  {"kind": "table", "rows": len(df), "columns": [str(c) for c in df.columns]})

    def write_json(self, name: str, obj: Any) -> None:
        """Write a JSON document ``<name>.json`` (indented, sorted keys; numpy scalars and
        arrays converted; non-finite floats are refused -- write null and a status)."""
        self._put(name, ".json", json_bytes(obj, f"{self.stage}/{self.key}/{name}.json"), {"kind": "json"})

    def write(self, name: str, value: Any) -> None:
        """A DataFrame -> :meth:`write_table`; anything else -> :meth:`write_json`."""
        import pandas as pd

        if isinstance(value, pd.DataFrame):
            self.write_table(name, value)
        else:
            self.write_json(name, value)

    def commit(self, meta: Mapping[str, Any]) -> bool:
        """Write the manifest last and make the artefact visible (module docstring).

        Returns True when this writer created the artefact, False when another writer had
        already committed the same key (this copy is then discarded).
        """
        if self.closed:
            raise RuntimeError(f"artefact {self.stage}/{self.key} is already committed or aborted")
        full = dict(meta)
        full.update(stage=self.stage, key=self.key, files=self.files)
        full.setdefault("created_utc", _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"))
        canonical(full, f"{self.stage}/{self.key}/meta")  # credential guard on every entry
        text = json_bytes(full, f"{self.stage}/{self.key}/meta.json")
        self.closed = True
        self.won = self._commit_local(text) if self.store.local else self._commit_object(text)
        return self.won

    def _commit_object(self, manifest: bytes) -> bool:
        fs, final = self.store.fs, self.store.path(self.stage, self.key)
        try:
            if fs.exists(f"{final}/{_META}"):
                return False  # another writer committed first
            for entry in self.files.values():
                fs.copy(f"{self.tmp_dir}/{entry['file']}", f"{final}/{entry['file']}")
            fs.pipe_file(f"{final}/{_META}", manifest)
            return True
        finally:
            self._remove_tmp()

    def _commit_local(self, manifest: bytes) -> bool:
        tmp = pathlib.Path(self.tmp_dir)
        _write_bytes_durable(tmp / _META, manifest)
        _fsync_dir(tmp)
        final = pathlib.Path(self.store.path(self.stage, self.key))
        final.parent.mkdir(parents=True, exist_ok=True)
        for attempt in range(2):
            try:
                os.rename(tmp, final)
            except OSError as exc:
                if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST, errno.EACCES, errno.EPERM):
                    shutil.rmtree(tmp, ignore_errors=True)
                    raise
                if (final / _META).is_file() or attempt == 1:
                    # another writer won (or the target cannot be replaced): discard ours
                    shutil.rmtree(tmp, ignore_errors=True)
                    if not (final / _META).is_file():
                        raise
                    return False
                # a directory without meta.json is not an artefact (debris): move it aside
                self.store._remove_local_dir(final)
            else:
                _fsync_dir(final.parent)
                return True
        raise AssertionError("unreachable")  # pragma: no cover

    def _remove_tmp(self) -> None:
        if self.store.local:
            shutil.rmtree(self.tmp_dir, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                self.store.fs.rm(self.tmp_dir, recursive=True)

    def abort(self) -> None:
        """Discard everything written so far (idempotent)."""
        self.closed = True
        if self.store.local or self.files:
            self._remove_tmp()


# --------------------------------------------------------------------------- store
class ArtefactStore:
    """An artefact store rooted at ``root``: a local path or an fsspec URL (default
    :func:`default_root`).

    ``refresh``: stage names whose artefacts are recomputed even when a valid one is
    committed (``--refresh STAGE``). The store object holds only its URL and that set:
    it pickles cheaply to Dask workers, which open the filesystem themselves.
    """

    def __init__(self, root: str | os.PathLike | None = None, *, refresh: Iterable[str] = ()):
        import fsspec

        text = os.fspath(root) if root is not None else default_root()
        options = {}
        if fsspec.utils.get_protocol(text) not in ("file", "local", "memory"):
            options["use_listings_cache"] = False  # other processes write: never trust a cached listing
        self.fs, base = fsspec.core.url_to_fs(text, **options)
        self.local = "file" in (self.fs.protocol if isinstance(self.fs.protocol, tuple) else (self.fs.protocol,))
        if self.local:
            self.root: pathlib.Path | str = pathlib.Path(base).expanduser().absolute()
            self.url = str(self.root)
        else:
            self.root = base.rstrip("/")
            self.url = self.fs.unstrip_protocol(self.root)
        self.refresh = frozenset(refresh)
        for stage in self.refresh:
            validate_stage(stage)

    def __repr__(self) -> str:
        return f"ArtefactStore({self.url!r})"

    def __reduce__(self):
        return (_rebuild_store, (self.url, tuple(sorted(self.refresh))))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ArtefactStore) and other.url == self.url

    def __hash__(self) -> int:
        return hash(self.url)

    def with_refresh(self, stages: Iterable[str]) -> ArtefactStore:
        """The same store, recomputing ``stages`` on demand."""
        return ArtefactStore(self.url, refresh=stages)

    # keys and paths ------------------------------------------------------------------
    @staticmethod
    def key(stage: str, params: Mapping[str, Any], code_version: str,
            upstream: Mapping[str, str | list[str]] | None = None) -> str:
        """See :func:`make_key`."""
        return make_key(stage, params, code_version, upstream)

    def _join(self, *parts: str) -> str:
        return "/".join([str(self.root), *parts])

    def path(self, stage: str, key: str) -> pathlib.Path | str:
        """Final location of artefact ``stage/key`` (a Path for a local store, else the
        fsspec path), whether or not it exists."""
        validate_stage(stage)
        validate_key(key)
        p = self._join(stage, key)
        return pathlib.Path(p) if self.local else p

    def exists(self, stage: str, key: str) -> bool:
        """True iff the artefact is committed (its manifest is in the final location);
        :meth:`verify` says whether it is also intact."""
        return self.fs.isfile(f"{self.path(stage, key)}/{_META}")

    def keys(self, stage: str) -> list[str]:
        """Committed keys of ``stage``, sorted."""
        validate_stage(stage)
        found = self.fs.glob(self._join(stage, "*", _META))
        return sorted(k for k in (p.rstrip("/").split("/")[-2] for p in found) if KEY_RE.match(k))

    # writing -------------------------------------------------------------------------
    @contextlib.contextmanager
    def writer(self, stage: str, key: str, meta: Mapping[str, Any] | None = None
               ) -> Iterator[ArtefactWriter]:
        """Context manager: write files with the yielded writer; on a clean exit the
        artefact is committed with ``meta`` (plus stage/key/files); on an exception
        nothing is committed and the temporary files are removed.

        ``meta`` may be updated inside the block through ``writer.meta`` (a dict).
        After the block, ``writer.won`` says whether this writer created the artefact.
        """
        w = self.begin(stage, key)
        w.meta = dict(meta or {})
        try:
            yield w
        except BaseException:
            w.abort()
            raise
        if not w.closed:
            w.commit(w.meta)

    def begin(self, stage: str, key: str) -> ArtefactWriter:
        """Start writing an artefact explicitly (call ``commit(meta)`` or ``abort()``)."""
        self.path(stage, key)  # validates
        return ArtefactWriter(self, stage, key)

    def discard(self, stage: str, key: str) -> None:
        """Remove artefact ``stage/key`` (manifest first, so it is never half-visible)."""
        final = self.path(stage, key)
        if self.local:
            self._remove_local_dir(pathlib.Path(final))
            return
        with contextlib.suppress(FileNotFoundError):
            self.fs.rm_file(f"{final}/{_META}")
        with contextlib.suppress(FileNotFoundError):
            self.fs.rm(final, recursive=True)

    def _remove_local_dir(self, final: pathlib.Path) -> None:
        """Move a local artefact directory aside (one rename: it stops being an artefact at
        once) and delete it."""
        debris = pathlib.Path(self._join(_TMP_DIR, f"debris.{final.parent.name}.{final.name}.{secrets.token_hex(4)}"))
        debris.parent.mkdir(parents=True, exist_ok=True)
        with contextlib.suppress(OSError):
            os.rename(final, debris)
        shutil.rmtree(debris, ignore_errors=True)

    # reading -------------------------------------------------------------------------
    def _cat(self, path: str) -> bytes:
        try:
            return self.fs.cat_file(path)
        except (FileNotFoundError, IsADirectoryError):
            raise
        except OSError as exc:
            if getattr(exc, "errno", None) == errno.ENOENT:
                raise FileNotFoundError(path) from exc
            raise

    def read_meta(self, stage: str, key: str) -> dict[str, Any]:
        """The artefact's manifest; ArtefactNotFoundError if it is not committed,
        ArtefactDamagedError if it is not a JSON object with a ``files`` mapping."""
        p = f"{self.path(stage, key)}/{_META}"
        try:
            data = self._cat(p)
        except FileNotFoundError:
            raise ArtefactNotFoundError(f"no artefact {stage}/{key} in {self.url}") from None
        try:
            meta = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ArtefactDamagedError(f"artefact {stage}/{key} in {self.url}: meta.json is not "
                                       f"valid JSON ({exc})") from None
        if not isinstance(meta, dict) or not isinstance(meta.get("files", {}), dict):
            raise ArtefactDamagedError(f"artefact {stage}/{key} in {self.url}: meta.json is not a manifest")
        return meta

    def _verified_bytes(self, stage: str, key: str, name: str, entry: Mapping[str, Any]) -> bytes:
        where = f"artefact {stage}/{key} in {self.url}: {entry.get('file', name)}"
        if not isinstance(entry, Mapping) or not isinstance(entry.get("file"), str) \
                or not _NAME_RE.match(entry["file"]):
            raise ArtefactDamagedError(f"artefact {stage}/{key} in {self.url}: bad manifest entry for {name!r}")
        if "sha256" not in entry:
            raise ArtefactDamagedError(f"{where}: the manifest records no content hash (written "
                                       "before hashes were recorded; recomputed)")
        try:
            data = self._cat(f"{self.path(stage, key)}/{entry['file']}")
        except FileNotFoundError:
            raise ArtefactDamagedError(f"{where}: missing") from None
        if len(data) != entry.get("bytes"):
            raise ArtefactDamagedError(f"{where}: {len(data)} bytes, the manifest says {entry.get('bytes')}")
        if _sha256(data) != entry["sha256"]:
            raise ArtefactDamagedError(f"{where}: content hash differs from the manifest (altered)")
        return data

    def verify(self, stage: str, key: str) -> dict[str, Any]:
        """Check a committed artefact: its manifest parses and every listed file has the
        recorded size and sha256. Returns the manifest; raises ArtefactNotFoundError
        (not committed) or ArtefactDamagedError (what is wrong, naming the file)."""
        meta = self.read_meta(stage, key)
        for name, entry in meta.get("files", {}).items():
            self._verified_bytes(stage, key, name, entry)
        return meta

    def _read_verified(self, stage: str, key: str, name: str, kind: str) -> bytes:
        meta = self.read_meta(stage, key)
        entry = meta.get("files", {}).get(name)
        if entry is None or entry.get("kind") != kind:
            have = ", ".join(f"{n} ({e.get('kind')})" for n, e in meta.get("files", {}).items()) or "none"
            raise ArtefactNotFoundError(f"artefact {stage}/{key} has no {kind} {name!r}; it has: {have}")
        return self._verified_bytes(stage, key, name, entry)

    def read_table(self, stage: str, key: str, name: str):
        """Read table ``name`` of a committed artefact as a pandas DataFrame (verified)."""
        import pandas as pd

        return pd.read_parquet(io.BytesIO(self._read_verified(stage, key, name, "table")), engine="pyarrow")

    def read_json(self, stage: str, key: str, name: str) -> Any:
        """Read JSON document ``name`` of a committed artefact (verified)."""
        return json.loads(self._read_verified(stage, key, name, "json").decode("utf-8"))

    # housekeeping --------------------------------------------------------------------
    def clean_temp(self, older_than_s: float = 24 * 3600.0) -> int:
        """Remove temporary prefixes left by killed writers; return how many.

        Removed when the writer process (same host, name ``<stage>.<key>.<host>.<pid>.<rand>``)
        is no longer alive, or when it is older than ``older_than_s`` (writers on other hosts).
        Live writers' prefixes are kept.
        """
        tmp_root = self._join(_TMP_DIR)
        try:
            entries = self.fs.ls(tmp_root, detail=False)
        except FileNotFoundError:
            return 0
        host, now, removed = _host(), time.time(), 0
        for path in entries:
            name = path.rstrip("/").rsplit("/", 1)[-1]
            parts = name.split(".")
            stale = name.startswith("debris.")
            if len(parts) == 5 and parts[2] == host and parts[3].isdigit():
                stale = stale or not _pid_alive(int(parts[3]))
            if not stale:
                age = self._age_s(path, now)
                if age is None:
                    continue
                stale = age > older_than_s
            if stale:
                with contextlib.suppress(FileNotFoundError):
                    if self.local:
                        shutil.rmtree(path, ignore_errors=True)
                    else:
                        self.fs.rm(path, recursive=True)
                removed += 1
        return removed

    def _age_s(self, path: str, now: float) -> float | None:
        """Seconds since the newest file under ``path`` was written (None: gone)."""
        if self.local:
            try:
                return now - os.stat(path).st_mtime
            except FileNotFoundError:
                return None
        try:
            files = self.fs.find(path) or [path]
            stamps = [self.fs.modified(f) for f in files]
        except FileNotFoundError:
            return None
        except NotImplementedError:  # a backend without modification times: keep it
            return 0.0
        newest = max(stamps)
        if newest.tzinfo is None:
            newest = newest.replace(tzinfo=_dt.UTC)
        return now - newest.timestamp()


def _rebuild_store(url: str, refresh: tuple[str, ...]) -> ArtefactStore:
    return ArtefactStore(url, refresh=refresh)

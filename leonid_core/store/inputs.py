"""Input files shipped through the artefact store, for workers without a shared filesystem.

A flow that runs on a remote store (``s3://...``) publishes each input file it would
otherwise pass by path -- TLE histories, the space-weather file, the MSFC archive folders --
under a content-addressed location ``<store>/inputs/<sha256[:16]>/<file name>`` (written once,
as one object PUT, so it is complete when visible; an existing copy is reused) and hands the
tasks that URL. A worker turns the URL back into a local file with :func:`local_input`: it
downloads the object once into its own cache directory (atomic rename; verified against the
content hash in the name) and returns the local path, so the domain parsers keep reading
files. A plain path is returned unchanged (local stores and local clusters).

Cache directory: ``$LEONID_INPUT_CACHE``, else ``<tempdir>/leonid-inputs-<uid>`` of the worker.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import tempfile

from leonid_core.store.artefact_store import ArtefactStore
from leonid_core.store.keys import KEY_HEX_DIGITS

__all__ = ["INPUT_CACHE_ENV", "local_input", "publish_dir", "publish_input"]

INPUT_CACHE_ENV = "LEONID_INPUT_CACHE"


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:KEY_HEX_DIGITS]


def publish_input(store: ArtefactStore, path: str | os.PathLike) -> str:
    """Upload one input file to ``<store>/inputs/<sha>/<name>`` (once) and return its URL;
    for a local store the resolved local path is returned (nothing copied)."""
    path = pathlib.Path(path)
    if store.local:
        return str(path.resolve())
    data = path.read_bytes()
    dest = store._join("inputs", _digest(data), path.name)
    if not store.fs.exists(dest):
        store.fs.pipe_file(dest, data)
    return store.fs.unstrip_protocol(dest)


def publish_dir(store: ArtefactStore, directory: str | os.PathLike) -> str:
    """Upload the regular files of ``directory`` (not recursive, no dot-files) to
    ``<store>/inputs/<digest of names and contents>/`` and return the folder URL (local store:
    the resolved directory). The digest names the whole set, so a changed file is a new folder."""
    directory = pathlib.Path(directory)
    if store.local:
        return str(directory.resolve())
    files = sorted(p for p in directory.iterdir() if p.is_file() and not p.name.startswith("."))
    contents = {p.name: p.read_bytes() for p in files}
    h = hashlib.sha256()
    for name, data in contents.items():
        h.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    dest = store._join("inputs", h.hexdigest()[:KEY_HEX_DIGITS])
    manifest = f"{dest}/.complete"
    if not store.fs.exists(manifest):
        for name, data in contents.items():
            store.fs.pipe_file(f"{dest}/{name}", data)
        store.fs.pipe_file(manifest, "\n".join(contents).encode())  # last: the folder is complete
    return store.fs.unstrip_protocol(dest)


def _cache_root() -> pathlib.Path:
    env = os.environ.get(INPUT_CACHE_ENV)
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    root = pathlib.Path(env) if env else pathlib.Path(tempfile.gettempdir()) / f"leonid-inputs-{uid}"
    root.mkdir(parents=True, exist_ok=True)
    return root


def _download(fs, src: str, dest: pathlib.Path, expected_digest: str | None) -> None:
    data = fs.cat_file(src)
    if expected_digest is not None and _digest(data) != expected_digest:
        raise ValueError(f"input {src}: content hash {_digest(data)} differs from its name {expected_digest}")
    from leonid_core.io.atomic import atomic_write_bytes

    dest.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(dest, data)


def local_input(ref: str | os.PathLike) -> pathlib.Path:
    """A local path for an input reference: a path is returned as is; a URL published by
    :func:`publish_input` / :func:`publish_dir` is downloaded once into the worker's cache."""
    text = os.fspath(ref)
    if "://" not in text:
        return pathlib.Path(text)
    import fsspec

    fs, path = fsspec.core.url_to_fs(text)
    parts = path.rstrip("/").split("/")
    if len(parts) < 2:
        raise ValueError(f"input {text}: not a published input (<store>/inputs/<digest>[/<name>])")
    if parts[-2] != "inputs":
        digest, name = parts[-2], parts[-1]  # a file: <...>/inputs/<digest>/<name>
        dest = _cache_root() / digest / name
        if not dest.is_file():
            _download(fs, path, dest, digest)
        return dest
    digest = parts[-1]  # a folder: <...>/inputs/<digest>
    dest = _cache_root() / digest
    if not (dest / ".complete").is_file():
        names = fs.cat_file(f"{path}/.complete").decode().split("\n")
        for name in filter(None, names):
            _download(fs, f"{path}/{name}", dest / name, None)
        (dest / ".complete").write_text("\n".join(names))
    return dest

"""Artefact keys: the canonical form of stage parameters and the key derived from it.

Keys
----
``key = sha256(canonical JSON of {stage, params, code_version, upstream})[:16]`` (hex).
The material is small: the stage's own parameters, the stage's code-version string
(bump it whenever the stage's numerics change) and the *keys* of the upstream
artefacts it reads -- never the data itself. Changing a dispersion therefore changes
the propagation key (and, through ``upstream``, every score key) but not the C_B key.

Canonicalisation of parameter values (:func:`canonical`):

* dicts -> keys must be ``str``; serialised with sorted keys; lists/tuples -> lists;
  sets/frozensets -> sorted lists;
* ``bool``, ``int``, ``str``, ``None`` as themselves; ``float`` -> its shortest
  round-trip ``repr`` (so ``0.1`` is ``0.1``); ``1`` and ``1.0`` are *different*
  (a spurious recompute is safe, a false reuse is not); non-finite floats -> the
  tagged objects ``{"__float__": "nan"}`` (``"inf"``, ``"-inf"``), distinct from strings;
* numpy scalars -> the Python scalar (``np.float64(0.5)`` == ``0.5``); small numpy
  arrays (<= 1000 elements) -> nested lists; larger arrays are refused (hash keys of
  data, not data);
* ``pathlib.PurePath`` -> the resolved absolute POSIX path string. A path names a
  location, not content: if the file behind a path may change, pass a content id
  (e.g. :func:`file_fingerprint`, or a data-package version) as an extra parameter;
* ``datetime``/``date`` -> ISO 8601 (naive datetimes are refused: say UTC);
  ``numpy.datetime64`` -> ISO string; ``enum.Enum`` -> its value;
  frozen dataclasses -> ``{"__type__": qualified name, fields...}``;
* anything else -> ``TypeError`` naming the parameter.

Credentials never enter keys or metadata: any mapping key (at any depth) that looks
like a credential (contains password, passwd, passphrase, secret, token, api_key,
credential, private_key, access_key, cookie, bearer; or is the word pass, pwd, auth)
and any pydantic ``SecretStr``/``SecretBytes`` value raise :class:`CredentialInParamsError`.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import enum
import hashlib
import json
import math
import os
import pathlib
import re
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = [
    "KEY_HEX_DIGITS",
    "CredentialInParamsError",
    "canonical",
    "canonical_json",
    "file_fingerprint",
    "json_bytes",
    "make_key",
]

#: length of a key in hex digits (64 bits: collisions are negligible for any real store)
KEY_HEX_DIGITS = 16
KEY_RE = re.compile(rf"^[0-9a-f]{{{KEY_HEX_DIGITS}}}$")
_STAGE_RE = re.compile(r"^[a-z][a-z0-9_-]{0,63}$")
#: substrings of a (lower-cased, separator-free) name that mark a credential
_CREDENTIAL_SUBSTRINGS = ("password", "passwd", "passphrase", "secret", "token", "apikey",
                          "credential", "privatekey", "accesskey", "cookie", "bearer")
#: whole words (split on _ - . space and camelCase) that mark a credential
_CREDENTIAL_WORDS = {"pass", "pwd", "auth", "authorization"}
_MAX_ARRAY_ELEMENTS = 1000


class CredentialInParamsError(ValueError):
    """A parameter or metadata entry looks like a credential (refused: keys and meta are readable)."""


def _looks_like_credential(name: str) -> bool:
    words = [w.lower() for w in re.split(r"[_\-.\s]+|(?<=[a-z0-9])(?=[A-Z])", name) if w]
    joined = "".join(words)
    return any(s in joined for s in _CREDENTIAL_SUBSTRINGS) or any(w in _CREDENTIAL_WORDS for w in words)


def _check_credential_name(name: str, where: str) -> None:
    if _looks_like_credential(name):
        raise CredentialInParamsError(
            f"{where}: entry {name!r} looks like a credential; credentials must never be "
            "artefact parameters or metadata (pass them through a Prefect Secret block or "
            "the environment, outside the key)"
        )


def canonical(value: Any, where: str = "params") -> Any:
    """Return the canonical JSON-able form of ``value`` (rules in the module docstring).

    ``where`` names the location for error messages (e.g. ``params.dispersion.scale``).
    """
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, enum.Enum):
        return canonical(value.value, where)
    if isinstance(value, (int, np.integer)) and not isinstance(value, np.bool_):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (float, np.floating)):
        x = float(value)
        if not math.isfinite(x):
            return {"__float__": "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")}
        return x
    if type(value).__name__ in ("SecretStr", "SecretBytes", "Secret"):
        raise CredentialInParamsError(f"{where}: a secret value cannot be an artefact parameter")
    if isinstance(value, pathlib.PurePath):
        return pathlib.Path(value).expanduser().resolve().as_posix()
    if isinstance(value, _dt.datetime):
        if value.tzinfo is None:
            raise ValueError(f"{where}: naive datetime {value!r}; give a timezone (UTC)")
        return value.astimezone(_dt.UTC).isoformat()
    if isinstance(value, _dt.date):
        return value.isoformat()
    if isinstance(value, np.datetime64):
        return str(value)
    if isinstance(value, np.ndarray):
        if value.size > _MAX_ARRAY_ELEMENTS:
            raise ValueError(
                f"{where}: numpy array with {value.size} elements refused as a parameter "
                f"(limit {_MAX_ARRAY_ELEMENTS}); keys hash parameters and upstream keys, "
                "never data -- store the data as an upstream artefact"
            )
        return [canonical(v, f"{where}[{i}]") for i, v in enumerate(value.tolist())]
    if isinstance(value, Mapping):
        out = {}
        for k in value:
            if not isinstance(k, str):
                raise TypeError(f"{where}: mapping key {k!r} is not a str")
            _check_credential_name(k, where)
            out[k] = canonical(value[k], f"{where}.{k}")
        return dict(sorted(out.items()))
    if isinstance(value, (list, tuple)):
        return [canonical(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, (set, frozenset)):
        items = [canonical(v, f"{where}{{}}") for v in value]
        return sorted(items, key=lambda v: json.dumps(v, sort_keys=True))
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
        out = canonical(fields, f"{where}<{type(value).__name__}>")
        return {"__type__": f"{type(value).__module__}.{type(value).__qualname__}", **out}
    raise TypeError(
        f"{where}: cannot canonicalise a {type(value).__module__}.{type(value).__qualname__} "
        "as an artefact parameter (use numbers, strings, lists, dicts, paths, dates)"
    )


def canonical_json(obj: Any, where: str = "params") -> str:
    """Canonical compact JSON text of ``obj`` (sorted keys, no whitespace, ASCII)."""
    return json.dumps(canonical(obj, where), sort_keys=True, separators=(",", ":"),
                      ensure_ascii=True, allow_nan=False)


def validate_stage(stage: str) -> None:
    if not isinstance(stage, str) or not _STAGE_RE.match(stage):
        raise ValueError(f"stage name {stage!r} must match {_STAGE_RE.pattern}")


def validate_key(key: str, where: str = "key") -> None:
    if not isinstance(key, str) or not KEY_RE.match(key):
        raise ValueError(f"{where} {key!r} is not a {KEY_HEX_DIGITS}-hex-digit artefact key")


def canonical_upstream(upstream: Mapping[str, str | list[str] | tuple[str, ...]] | None):
    """Upstream mapping name -> key (or an ordered list of keys), validated."""
    out: dict[str, Any] = {}
    for name, keys in sorted((upstream or {}).items()):
        if not isinstance(name, str):
            raise TypeError(f"upstream name {name!r} is not a str")
        if isinstance(keys, str):
            validate_key(keys, f"upstream[{name!r}]")
            out[name] = keys
        else:
            keys = list(keys)
            for i, k in enumerate(keys):
                validate_key(k, f"upstream[{name!r}][{i}]")
            out[name] = keys
    return out


def make_key(stage: str, params: Mapping[str, Any], code_version: str,
             upstream: Mapping[str, str | list[str]] | None = None) -> str:
    """The artefact key: first 16 hex digits of sha256 over the canonical key material.

    ``params``: the stage's own parameters (canonicalised, credential names refused);
    ``code_version``: the stage's code version string; ``upstream``: name -> key of each
    upstream artefact (or a list of keys, order significant -- sort it if it is a set).
    """
    validate_stage(stage)
    if not isinstance(code_version, str) or not code_version:
        raise ValueError(f"stage {stage!r}: code_version must be a non-empty str")
    material = {
        "stage": stage,
        "params": canonical(dict(params), "params"),
        "code_version": code_version,
        "upstream": canonical_upstream(upstream),
    }
    text = json.dumps(material, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()[:KEY_HEX_DIGITS]


def file_fingerprint(path: str | os.PathLike, *, chunk_bytes: int = 1 << 20) -> str:
    """sha256 (16 hex) of a file's bytes: a content id for input files whose content may
    change under the same path (raw downloads). Use as a parameter, not for DataFrames."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(chunk_bytes), b""):
            h.update(block)
    return h.hexdigest()[:KEY_HEX_DIGITS]


# --------------------------------------------------------------------------- JSON files
def json_bytes(obj: Any, where: str) -> bytes:
    """Indented, sorted-key UTF-8 JSON of ``obj`` (:func:`leonid_core.jsonable.to_jsonable`:
    non-finite floats are an error) with a final newline."""
    from leonid_core.jsonable import to_jsonable

    return (json.dumps(to_jsonable(obj, where), indent=2, sort_keys=True, allow_nan=False) + "\n").encode("utf-8")

"""Record-level readers for text tables: CSV one physical line at a time, JSON arrays one
object at a time, so damage in one record costs that record only.

* :func:`split_lines` -- physical lines for LF, CRLF and CR-only line ends alike (``str.splitlines``
  would also split on form feeds, vertical tabs and Unicode separators inside a field).
* :func:`csv_records` -- the header, then ``(line number, {column: value})`` per data line, or a
  :class:`BadRecord` (carrying the reason) for a line that is not a well-formed row of the
  header's width. Every line is parsed on its own: a stray ``"`` opens a quoted field that
  ends with its line instead of swallowing every later record (what a streaming CSV reader
  does), and no field can exceed the CSV module's field-size limit across lines. The files
  read this way (Space-Track/CelesTrak GP and SATCAT exports) never have line breaks inside
  a field.
* :func:`json_records` -- ``(line number of the object's first character, value)`` per item of
  a JSON array (or a single object, or Space-Track's ``{"request_metadata":..., "data":
  [...]}``). An item that does not decode is a :class:`BadRecord` and reading resumes at the
  next item boundary (``,`` followed by ``{``), so one damaged object costs one record.

Blank lines are not records (CSV). A file that is not a table at all (no header, not JSON)
raises ``ValueError`` naming the file.
"""

from __future__ import annotations

import csv
import json
import re
from collections.abc import Iterator, Sequence

__all__ = ["BadRecord", "csv_records", "json_records", "split_lines"]

_LINE_BREAK = re.compile(r"\r\n|\r|\n")


class BadRecord(str):
    """A record that failed structural parsing; the string is the reason."""


def split_lines(text: str) -> list[str]:
    """Physical lines of ``text`` (LF, CRLF or CR-only ends; no trailing empty line)."""
    lines = _LINE_BREAK.split(text)
    if lines and lines[-1] == "":
        lines.pop()
    return lines


def _csv_row(line: str) -> list[str]:
    return next(csv.reader([line], strict=True))


def csv_records(text: str, source: str, required: Sequence[str] = (), what: str = "CSV table"
                ) -> tuple[list[str], Iterator[tuple[int, dict | BadRecord]]]:
    """``(header, records)`` of a one-record-per-line CSV text (see module docstring).

    ``required``: header names that must be present (else ``ValueError`` naming ``source``).
    Values are strings; empty fields are ``None``. Header names are stripped (and a BOM).
    """
    lines = split_lines(text)
    first = next((i for i, ln in enumerate(lines) if ln.strip()), None)
    if first is None:
        return [], iter(())
    try:
        header = [h.strip().lstrip("\ufeff").strip() for h in _csv_row(lines[first])]
    except csv.Error as exc:
        raise ValueError(f"{source}:{first + 1}: unreadable {what} header ({exc})") from None
    missing = [k for k in required if k not in header]
    if missing:
        raise ValueError(f"{source}:{first + 1}: not a {what}: header lacks {', '.join(missing)} "
                         f"(got {header[:6]}...)")

    def records() -> Iterator[tuple[int, dict | BadRecord]]:
        width = len(header)
        for i in range(first + 1, len(lines)):
            line = lines[i]
            if not line.strip():
                continue
            try:
                row = _csv_row(line)
            except csv.Error as exc:
                yield i + 1, BadRecord(f"unparsable CSV line ({exc})"
                                       + (" (a stray '\"' inside a field?)" if '"' in line else ""))
                continue
            if len(row) != width:
                yield i + 1, BadRecord(f"row has {len(row)} fields, header has {width}"
                                       + (" (a stray '\"' inside a field?)" if '"' in line else ""))
                continue
            yield i + 1, {h: (v if v != "" else None) for h, v in zip(header, row)}

    return header, records()


def _line_of(text: str, pos: int) -> int:
    return len(_LINE_BREAK.findall(text, 0, pos)) + 1


_NEXT_ITEM = re.compile(r",\s*(?=\{)")


def json_records(text: str, source: str, what: str = "JSON records") -> Iterator[tuple[int, object]]:
    """Yield ``(line, item)`` per JSON array item (see module docstring); an undecodable item
    yields ``(line, BadRecord(reason))`` and reading resumes at the next item."""
    dec = json.JSONDecoder()
    n = len(text)
    i = 0
    while i < n and text[i].isspace():
        i += 1
    if i < n and text[i] == "\ufeff":
        i += 1
    if i >= n:
        return
    if text[i] == "{":
        try:
            obj, _ = dec.raw_decode(text, i)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{source}:{_line_of(text, exc.pos)}: invalid JSON ({exc.msg})") from None
        if isinstance(obj, dict) and isinstance(obj.get("data"), list):
            # metadata-wrapped response: line numbers are those of the objects in the text
            j = text.find("[", text.find('"data"', i))
            yield from _array_items(text, j, source, dec, wrapped=True)
            return
        yield _line_of(text, i), obj
        return
    if text[i] != "[":
        raise ValueError(f"{source}: not {what} (expected a JSON array; starts with {text[i:i + 20]!r})")
    yield from _array_items(text, i, source, dec)


def _array_items(text: str, i: int, source: str, dec: json.JSONDecoder,
                 wrapped: bool = False) -> Iterator[tuple[int, object]]:
    n = len(text)
    i += 1
    while True:
        while i < n and text[i] in " \t\r\n,":
            i += 1
        if i >= n:
            yield _line_of(text, n), BadRecord("JSON array not terminated (file truncated?)")
            return
        if text[i] == "]":
            if wrapped or not text[i + 1:].strip():
                return
            # a stray ']' with records after it: report it and read on (never drop the rest)
            yield _line_of(text, i), BadRecord("unexpected ']' before the end of the file; reading on")
            i += 1
            continue
        line = _line_of(text, i)
        try:
            obj, end = dec.raw_decode(text, i)
        except (json.JSONDecodeError, RecursionError) as exc:
            msg = getattr(exc, "msg", type(exc).__name__)
            nxt = _NEXT_ITEM.search(text, i + 1)
            if nxt is None:
                yield line, BadRecord(f"invalid JSON ({msg}); the rest of the array is unreadable")
                return
            yield line, BadRecord(f"invalid JSON ({msg}); skipped to line {_line_of(text, nxt.end())}")
            i = nxt.end()
            continue
        yield line, obj
        i = end

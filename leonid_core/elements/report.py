"""Ingest report types: quarantine entries, object problems, the per-source collector.

Every parser of element sets fills a :class:`Collector`: each record read is counted,
each rejected record becomes a :class:`QuarantineEntry` (file, line, code, reason), so
``n_read = n_ok + n_duplicates + n_quarantined + n_skipped_other`` holds for every report.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field

__all__ = ["Collector", "IngestReport", "ObjectProblem", "QuarantineEntry", "TLEFormatError"]


@dataclass(frozen=True)
class QuarantineEntry:
    """One rejected record: where it was, a short machine code and a human reason.

    ``code`` is one of: ``length``, ``line_number``, ``checksum``, ``field_format``,
    ``catalog_mismatch``, ``range``, ``sgp4_error``, ``orphan_line``, ``missing_field``,
    ``omm_mismatch``, ``object_mismatch``, ``parse_error`` (element sets); the other parsers
    use the same entry with their own codes (``msfc_*``, space weather ``sw_format``,
    ``sw_range``, ``sw_date``, ``sw_conflict``; README "Quarantine codes").
    """

    source: str
    line: int | None
    code: str
    reason: str
    text: str = ""  # the offending raw text (first line of the record), for inspection

    def __str__(self) -> str:
        where = f"{self.source}:{self.line}" if self.line is not None else self.source
        return f"{where}: {self.reason}"


@dataclass(frozen=True)
class ObjectProblem:
    """An object-level problem (missing history file, unknown format, empty history...)."""

    norad_id: int | None
    source: str
    reason: str

    def __str__(self) -> str:
        return f"NORAD {self.norad_id} ({self.source}): {self.reason}"


class TLEFormatError(ValueError):
    """Raised instead of quarantining when ``strict=True``; carries the entry."""

    def __init__(self, entry: QuarantineEntry | ObjectProblem):
        super().__init__(str(entry))
        self.entry = entry


@dataclass
class IngestReport:
    """Counts for one ingest (a file, a directory, a download).

    * ``n_read``        -- records encountered: element sets (TLE pairs / CSV rows / JSON
      objects) plus stray lines that could not be assigned to an element set;
    * ``n_quarantined`` -- records rejected (see ``quarantine`` for file, line, reason);
    * ``n_duplicates``  -- valid records removed as identical element sets;
    * ``n_ok``          -- records kept: ``n_read - n_quarantined - n_duplicates - n_skipped_other``;
    * ``n_skipped_other`` -- valid-looking records of objects outside a requested id set
      (bulk-archive filtering), not validated further;
    * ``n_epoch_conflicts`` -- kept rows whose epoch equals another kept row of the same
      object while their elements differ (information only);
    * ``object_problems`` -- object-level problems (histories directories).
    """

    n_read: int = 0
    n_ok: int = 0
    n_duplicates: int = 0
    n_quarantined: int = 0
    n_skipped_other: int = 0
    n_epoch_conflicts: int = 0
    quarantine: list[QuarantineEntry] = field(default_factory=list)
    object_problems: list[ObjectProblem] = field(default_factory=list)
    n_objects: int = 0

    def merge(self, other: IngestReport) -> IngestReport:
        """Add ``other``'s counts and lists into this report (in place); returns self."""
        self.n_read += other.n_read
        self.n_ok += other.n_ok
        self.n_duplicates += other.n_duplicates
        self.n_quarantined += other.n_quarantined
        self.n_skipped_other += other.n_skipped_other
        self.n_epoch_conflicts += other.n_epoch_conflicts
        self.quarantine.extend(other.quarantine)
        self.object_problems.extend(other.object_problems)
        self.n_objects += other.n_objects
        return self

    def reason_counts(self) -> dict[str, int]:
        """Quarantine counts by ``code``, most frequent first."""
        return dict(Counter(e.code for e in self.quarantine).most_common())

    def to_dict(self, max_entries: int | None = None) -> dict:
        """JSON-serialisable view; ``max_entries`` truncates the quarantine list."""
        q = self.quarantine if max_entries is None else self.quarantine[:max_entries]
        return {
            "n_objects": self.n_objects,
            "n_read": self.n_read,
            "n_ok": self.n_ok,
            "n_duplicates": self.n_duplicates,
            "n_quarantined": self.n_quarantined,
            "n_skipped_other": self.n_skipped_other,
            "n_epoch_conflicts": self.n_epoch_conflicts,
            "quarantine_by_code": self.reason_counts(),
            "quarantine": [asdict(e) for e in q],
            "quarantine_truncated": len(q) < len(self.quarantine),
            "object_problems": [asdict(p) for p in self.object_problems],
        }

    def summary(self, max_entries: int = 20) -> str:
        """Human-readable multi-line summary."""
        head = (
            f"objects: {self.n_objects}  read: {self.n_read}  ok: {self.n_ok}  "
            f"duplicates: {self.n_duplicates}  quarantined: {self.n_quarantined}  "
            f"skipped (other objects): {self.n_skipped_other}  epoch conflicts kept: {self.n_epoch_conflicts}"
        )
        out = [head]
        if self.quarantine:
            out.append("quarantine by reason: " + ", ".join(f"{k}={v}" for k, v in self.reason_counts().items()))
            for e in self.quarantine[:max_entries]:
                out.append(f"  {e}")
            if len(self.quarantine) > max_entries:
                out.append(f"  ... {len(self.quarantine) - max_entries} more")
        for p in self.object_problems:
            out.append(f"object problem: {p}")
        return "\n".join(out)



class Collector:
    """Accumulates good rows and the report for one source."""

    def __init__(self, source: str, strict: bool):
        self.source = source
        self.strict = strict
        self.rows: list[dict] = []
        self.report = IngestReport()

    def read(self) -> None:
        self.report.n_read += 1

    def reject(self, line: int | None, code: str, reason: str, text: str = "") -> None:
        entry = QuarantineEntry(self.source, line, code, reason, text[:200])
        if self.strict:
            raise TLEFormatError(entry)
        self.report.n_quarantined += 1
        self.report.quarantine.append(entry)

    def skip_other(self) -> None:
        self.report.n_skipped_other += 1

    def keep(self, line: int | None, row: dict, expected_norad_id: int | None, text: str) -> None:
        """Keep ``row``, unless it belongs to another object than the history's
        (``expected_norad_id``): then it is quarantined as ``object_mismatch``."""
        if expected_norad_id is not None and row["norad_id"] != expected_norad_id:
            self.reject(line, "object_mismatch",
                        f"element set of NORAD {row['norad_id']} in the history of NORAD {expected_norad_id}", text)
            return
        self.rows.append(row)

"""DISCOS ballistic coefficients: ``C_B = C_D * xSectAvg / mass`` [m^2/kg], ``C_D = 2.2``.

:func:`load_discos_cb` reads a DISCOS object table (Parquet/CSV with ``satno``, ``mass``
[kg], ``xSectAvg`` [m^2]; ``name`` optional). A file that cannot be read at all (a damaged
Parquet file, missing columns) raises ``ValueError`` naming it. Every row is accounted for:
usable rows give a C_B; rows without a usable NORAD id are counted (``n_without_norad_id``,
by reason); objects whose mass or area is missing, not finite, not positive or outside the
plausible range, duplicated with conflicting values, or (for requested ids) absent from the
file are listed in ``problems`` with the reason -- never a silent NaN, infinity or 1e298.

Plausible ranges (checked on every row): mass :data:`MASS_RANGE_KG` (a 1U cubesat is ~1 kg,
the ISS 4.2e5 kg), area :data:`AREA_RANGE_M2`; the C_B that follows is then within
:data:`CB_RANGE_M2_PER_KG` or the row is a problem ``C_B implausible``.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["AREA_RANGE_M2", "CB_RANGE_M2_PER_KG", "DISCOS_CD", "MASS_RANGE_KG", "DiscosCB", "load_discos_cb"]

#: Drag coefficient used with DISCOS areas (DRAMA/DAS convention of the whitepaper).
DISCOS_CD = 2.2

#: Plausible DISCOS mass [kg] (inclusive bounds)
MASS_RANGE_KG = (1e-4, 1e7)
#: Plausible DISCOS average cross-section [m^2] (inclusive bounds)
AREA_RANGE_M2 = (1e-6, 1e5)
#: Plausible C_B = C_D A / m [m^2/kg] (inclusive bounds)
CB_RANGE_M2_PER_KG = (1e-5, 100.0)  # the Echo balloons are ~30 m^2/kg

#: NORAD catalogue numbers are positive 9-digit integers at most (Space-Track)
MAX_NORAD_ID = 999_999_999




@dataclass
class DiscosCB:
    """DISCOS-derived ballistic coefficients.

    ``table``: ``norad_id, name, mass_kg, xsect_avg_m2, cb_m2_per_kg`` for objects with
    usable data; ``problems``: ``norad_id, reason`` for objects without;
    ``n_rows``/``n_without_norad_id``: rows read / rows without a usable NORAD id (not
    addressable; ``without_norad_id_by_reason`` says why: missing, or not an integer in
    1..999999999).
    """

    table: pd.DataFrame
    problems: pd.DataFrame
    source: str
    cd: float = DISCOS_CD
    n_rows: int = 0
    n_without_norad_id: int = 0
    without_norad_id_by_reason: dict = field(default_factory=dict)

    def cb_m2_per_kg(self, norad_id: int) -> float:
        """C_B of one object; ``KeyError`` with the reason when it has none."""
        hit = self.table.loc[self.table["norad_id"] == int(norad_id), "cb_m2_per_kg"]
        if len(hit):
            return float(hit.iloc[0])
        why = self.problems.loc[self.problems["norad_id"] == int(norad_id), "reason"]
        reason = why.iloc[0] if len(why) else "not in DISCOS"
        raise KeyError(f"NORAD {norad_id}: no DISCOS C_B ({reason}; {self.source})")

    def as_mapping(self) -> dict[int, float]:
        """``{norad_id: C_B [m^2/kg]}`` for every object with usable data."""
        return dict(zip(self.table["norad_id"].tolist(), self.table["cb_m2_per_kg"].tolist()))

    def summary(self) -> dict:
        return {
            "source": self.source,
            "cd": self.cd,
            "n_rows": self.n_rows,
            "n_without_norad_id": self.n_without_norad_id,
            "without_norad_id_by_reason": dict(self.without_norad_id_by_reason),
            "n_with_cb": len(self.table),
            "n_problems": len(self.problems),
            "problems_by_reason": self.problems["reason"].value_counts().to_dict(),
        }


def load_discos_cb(
    path: str | Path, norad_ids: Iterable[int] | None = None, cd: float = DISCOS_CD
) -> DiscosCB:
    """C_B = ``cd`` * xSectAvg / mass [m^2/kg] per NORAD id from a DISCOS object table.

    ``path``: Parquet (or CSV) with columns ``satno``, ``mass`` [kg], ``xSectAvg`` [m^2]
    (``name`` optional).  ``norad_ids``: restrict to these; requested ids absent from the
    file are reported ``not in DISCOS``.  Problem reasons: ``mass missing``,
    ``mass not finite``, ``mass not positive``, ``mass implausible``, the same for
    ``xSectAvg``, ``C_B implausible``, ``conflicting duplicate DISCOS rows``.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"DISCOS table {path} not found")
    cols = ["satno", "mass", "xSectAvg", "name"]
    try:
        if path.suffix.lower() == ".parquet":
            import pyarrow.parquet as pq

            have = set(pq.read_schema(path).names)
            missing = [c for c in cols[:3] if c not in have]
            if missing:
                raise ValueError(f"{path}: DISCOS table lacks columns {missing}")
            raw = pd.read_parquet(path, columns=[c for c in cols if c in have])
        else:
            raw = pd.read_csv(path, dtype=str, keep_default_na=False)
            missing = [c for c in cols[:3] if c not in raw.columns]
            if missing:
                raise ValueError(f"{path}: DISCOS table lacks columns {missing}")
    except ValueError as exc:
        if "lacks columns" in str(exc):
            raise
        raise ValueError(f"{path}: not a readable DISCOS table ({type(exc).__name__}: {exc})") from None
    except (OSError, KeyError, IndexError, UnicodeDecodeError) as exc:  # pyarrow: damaged file / footer
        raise ValueError(f"{path}: not a readable DISCOS table ({type(exc).__name__}: {exc})") from None
    n_rows = len(raw)
    with np.errstate(all="ignore"):
        sat = pd.to_numeric(raw["satno"].replace("", None), errors="coerce").astype(float)
        usable = sat.notna() & np.isfinite(sat) & (sat % 1 == 0) & (sat >= 1) & (sat <= MAX_NORAD_ID)
    by_reason = Counter(np.where(sat.isna(), "satno missing",
                                 f"satno not an integer in 1..{MAX_NORAD_ID}")[~usable.to_numpy()].tolist())
    n_without = int((~usable).sum())
    raw = raw.loc[usable].copy()
    raw["norad_id"] = sat[usable].astype("int64")
    if "name" not in raw:
        raw["name"] = None
    if norad_ids is not None:
        wanted = sorted({int(i) for i in norad_ids})
        raw = raw[raw["norad_id"].isin(wanted)]
    mass = pd.to_numeric(raw["mass"].replace("", None), errors="coerce").astype(float)
    area = pd.to_numeric(raw["xSectAvg"].replace("", None), errors="coerce").astype(float)
    with np.errstate(all="ignore"):
        cb_all = cd * area / mass
        conds, names = [], []
        for what, v, (lo, hi) in (("mass", mass, MASS_RANGE_KG), ("xSectAvg", area, AREA_RANGE_M2)):
            conds += [v.isna(), ~np.isfinite(v), v <= 0, (v < lo) | (v > hi)]
            names += [f"{what} missing", f"{what} not finite", f"{what} not positive",
                      f"{what} implausible (outside {lo:g}..{hi:g})"]
        conds.append((cb_all < CB_RANGE_M2_PER_KG[0]) | (cb_all > CB_RANGE_M2_PER_KG[1]))
        names.append(f"C_B implausible (outside {CB_RANGE_M2_PER_KG[0]:g}..{CB_RANGE_M2_PER_KG[1]:g} m^2/kg)")
        reason = np.select([np.asarray(c, dtype=bool) for c in conds], names, default="")
    t = pd.DataFrame(
        {
            "norad_id": raw["norad_id"].to_numpy(),
            "name": raw["name"].astype(object).to_numpy(),
            "mass_kg": mass.to_numpy(dtype=float),
            "xsect_avg_m2": area.to_numpy(dtype=float),
            "reason": reason,
        }
    )
    t["cb_m2_per_kg"] = np.where(t["reason"] == "", cd * t["xsect_avg_m2"] / t["mass_kg"], np.nan)
    # duplicated NORAD ids: identical usable values collapse, otherwise all rows are problems
    problems = [t.loc[t["reason"] != "", ["norad_id", "reason"]]]
    good = t[t["reason"] == ""]
    dup_ids = good["norad_id"][good["norad_id"].duplicated(keep=False)].unique()
    conflicting = [i for i in dup_ids if good.loc[good["norad_id"] == i, "cb_m2_per_kg"].nunique() > 1]
    if conflicting:
        problems.append(pd.DataFrame({"norad_id": conflicting, "reason": "conflicting duplicate DISCOS rows"}))
        good = good[~good["norad_id"].isin(conflicting)]
    good = good.drop_duplicates("norad_id")
    if norad_ids is not None:
        absent = sorted(set(wanted) - set(t["norad_id"]))
        if absent:
            problems.append(pd.DataFrame({"norad_id": absent, "reason": "not in DISCOS"}))
    prob = pd.concat(problems, ignore_index=True)
    prob = prob[~prob["norad_id"].isin(good["norad_id"])].drop_duplicates("norad_id")
    return DiscosCB(
        table=good.drop(columns="reason").sort_values("norad_id").reset_index(drop=True),
        problems=prob.sort_values("norad_id").reset_index(drop=True),
        source=str(path),
        cd=cd,
        n_rows=n_rows,
        n_without_norad_id=n_without,
        without_norad_id_by_reason=dict(by_reason),
    )

"""Fixed or fitted weights for the ``analog`` combination (leonid_core.spaceweather.analog), out of
sample by time: every weight is fitted only on the rows verified before each issue's publication.

    python bench/analog_weights.py

Builds, for every one of the 325 MSFC issues made at its own publication date, the anchored member A
(its causal fit at that date) and the phase-analog member K, exactly as ``analog_archive`` does, then
scores the 13-month smoothed F10.7 at leads 6/12/18/24 months for

* the method's fixed weight w = 1/2,
* w(L) by least squares of (observed - A) on (K - A) over the verified rows with lead within
  max(2, 10 % of L) of L, shrunk to 1/2 by a prior of n0 rows, optionally forgetting with an
  e-folding time of 60 months, clipped to [0, 1],
* inverse-MSE weights over the same rows (with a prior of n0 rows of equal MSE),

and prints the RMSE overall and per cycle 23/24/25, the mean weight, and the correlation of the two
members' 12-month errors.
"""

from __future__ import annotations

import numpy as np

from leonid_core.io.msfc_files import default_archive
from leonid_core.io.spaceweather_files import latest_history
from leonid_core.spaceweather import analog as al
from leonid_core.spaceweather import anchored as an
from leonid_core.spaceweather.forecast_scoring import solar_cycle_of
from leonid_core.spaceweather.phase_analog import PhaseAnalog

LEADS = (6, 12, 18, 24)
DAYS_PER_MONTH = 30.436875


def members():
    """Per row of the issue table: lead, A, K, observed, known MJD, publication MJD, cycle."""
    arch, hist = default_archive(), latest_history()
    obs = an.observed_monthly(hist)
    table = an.build_table(arch.issues, obs)
    k_rows = al._analog_rows(table, PhaseAnalog.from_observed(obs))
    a_rows = np.full(table.issue.size, np.nan)
    for k in range(len(table.issues)):
        if np.isfinite(table.departure_sfu[k]):
            fit = an.fit_anchored(table, float(table.published_mjd[k]))
            r = np.flatnonzero(table.issue == k)
            a_rows[r] = table.base[r] + fit.gain * table.departure_sfu[k] * an.smoothed_decay(
                table.anchor_lead[r], fit.tau_months)
    cyc = solar_cycle_of(np.array([i.issue_month for i in table.issues]))[table.issue]
    keep = np.isfinite(a_rows)
    return {"lead": table.lead[keep], "A": a_rows[keep], "K": k_rows[keep], "O": table.observed_sfu[keep],
            "known": table.known_mjd[keep], "pub": table.published_mjd[table.issue][keep], "cycle": cyc[keep]}


def score(m, kind: str, n0: float = 0.0, forget_months: float | None = None) -> dict:
    """{lead: (RMSE, {cycle: RMSE}, mean weight)} of one weighting rule."""
    lead, A, K, O = m["lead"], m["A"], m["K"], m["O"]
    verif = np.isfinite(O) & np.isfinite(K)
    out = {}
    for L in LEADS:
        win = max(2, int(round(0.1 * L)))
        cand = np.flatnonzero((np.abs(lead - L) <= win) & verif)
        err, cyc, ws = [], [], []
        for r in np.flatnonzero((lead == L) & np.isfinite(O)):
            c = cand[m["known"][cand] <= m["pub"][r]]
            w = 0.5
            if kind != "fixed" and c.size:
                f = np.ones(c.size) if forget_months is None else np.exp(
                    -(m["pub"][r] - m["known"][c]) / (DAYS_PER_MONTH * forget_months))
                d, e = K[c] - A[c], O[c] - A[c]
                if kind == "ls":
                    prior = n0 * np.mean(d * d)
                    w = float(np.clip((np.sum(f * d * e) + 0.5 * prior) / (np.sum(f * d * d) + prior), 0.0, 1.0))
                else:
                    pooled = np.mean(np.concatenate([(O[c] - A[c]) ** 2, (O[c] - K[c]) ** 2]))
                    ma = (np.sum(f * (O[c] - A[c]) ** 2) + n0 * pooled) / (np.sum(f) + n0)
                    mk = (np.sum(f * (O[c] - K[c]) ** 2) + n0 * pooled) / (np.sum(f) + n0)
                    w = float((1 / mk) / (1 / ma + 1 / mk))
            if not np.isfinite(K[r]):
                w = 0.0
            err.append(A[r] + w * (K[r] - A[r]) - O[r])
            cyc.append(m["cycle"][r])
            ws.append(w)
        e, cy = np.asarray(err), np.asarray(cyc)
        out[L] = (float(np.sqrt(np.mean(e ** 2))),
                  {c: float(np.sqrt(np.mean(e[cy == c] ** 2))) for c in (23, 24, 25)}, float(np.mean(ws)))
    return out


def main() -> int:
    m = members()
    s12 = (m["lead"] == 12) & np.isfinite(m["O"]) & np.isfinite(m["K"])
    ea, ek = m["A"][s12] - m["O"][s12], m["K"][s12] - m["O"][s12]
    print(f"12-month errors: anchored RMSE {np.sqrt(np.mean(ea ** 2)):.2f}, phase analog {np.sqrt(np.mean(ek ** 2)):.2f} sfu, "
          f"correlation {np.corrcoef(ea, ek)[0, 1]:+.2f} ({s12.sum()} rows)")
    rules = [("fixed 1/2 (the method)", "fixed", 0.0, None)]
    for n0 in (0, 60, 240):
        rules += [(f"least squares, prior {n0} rows", "ls", n0, None),
                  (f"least squares, prior {n0} rows, forget 60 mo", "ls", n0, 60.0)]
    rules += [(f"inverse MSE, prior {n0} rows", "inv", n0, None) for n0 in (12, 120)]
    print("| weights | " + " | ".join(f"RMSE {L} mo (23/24/25), mean w" for L in LEADS) + " |")
    print("|---" * (len(LEADS) + 1) + "|")
    for name, kind, n0, fg in rules:
        r = score(m, kind, n0, fg)
        print(f"| {name} | " + " | ".join(
            f"{v[0]:.2f} ({'/'.join(f'{v[1][c]:.1f}' for c in (23, 24, 25))}), {v[2]:.2f}" for v in r.values()) + " |",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

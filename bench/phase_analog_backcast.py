"""Rolling-origin backcasts of the phase-analog regression before the first MSFC issue: the data on
which its bandwidths were chosen (issue 11 part 3; leonid_core.spaceweather.phase_analog).

    python bench/phase_analog_backcast.py

Only the observed record before 1999-04-01 (the first MSFC issue's publication) is read. Every anchor
month a of 1970-01..1997-09 is forecast from the months <= a only (the regression never reads later
ones: tests/test_analog.py), and scored against the observed 13-month smoothed F10.7 of month a + L.
Prints the RMSE [sfu] at leads 6/12/18/24 months for a grid of the two bandwidths.
"""

from __future__ import annotations

import itertools

import numpy as np

from leonid_core.io.spaceweather_files import latest_history
from leonid_core.spaceweather import anchored as an
from leonid_core.spaceweather import phase_analog as pa
from leonid_core.timeutil import to_mjd

LEADS = (6, 12, 18, 24)


def backcast_rmse(obs, leads=LEADS, first="1970-01", last="1997-09") -> dict[int, tuple[float, int]]:
    """{lead: (RMSE [sfu], n anchors)} of the regression with the module's current bandwidths."""
    reg = pa.PhaseAnalog.from_observed(obs)
    anchors = range(reg.index(first), reg.index(last) + 1)
    out = {}
    for lead in leads:
        err = []
        for a in anchors:
            m = obs.months[a] + lead
            i = obs.index(m)
            o = obs.smoothed_sfu[i] if i < obs.months.size else np.nan
            k = reg.smoothed(a, np.array([m]))[0]
            if np.isfinite(k) and np.isfinite(o):
                err.append(k - o)
        e = np.asarray(err)
        out[lead] = (float(np.sqrt(np.mean(e ** 2))), int(e.size))
    return out


def main() -> int:
    obs = an.observed_monthly(latest_history(), before_mjd=float(to_mjd("1999-04-01")))
    keep = pa.BW_PHASE_MONTHS, pa.BW_LEVEL_SFU
    print("h_tau [months]  h_L [sfu]  " + "  ".join(f"RMSE L={lead}" for lead in LEADS))
    try:
        for h_tau, h_l in itertools.product([1.0, 2.0, 4.0], [5.0, 10.0, 20.0]):
            pa.BW_PHASE_MONTHS, pa.BW_LEVEL_SFU = h_tau, h_l
            r = backcast_rmse(obs)
            mark = "  (chosen)" if (h_tau, h_l) == keep else ""
            print(f"{h_tau:14.0f}  {h_l:9.0f}  " + "  ".join(f"{r[lead][0]:8.2f}" for lead in LEADS)
                  + f"   n={r[12][1]}{mark}")
    finally:
        pa.BW_PHASE_MONTHS, pa.BW_LEVEL_SFU = keep
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

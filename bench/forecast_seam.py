"""How the forecast space weather joins the last observed days: the seam, scored on the record.

    python bench/forecast_seam.py [--method msfc|anchored|analog] [--every-days 14] [--out DIR]

For start dates every ``--every-days`` days from 1999-06-01 to a year before the end of the
observed record, the contemporary forecast source of ``--method``
(:func:`leonid_core.spaceweather.forecast_methods.contemporary_source`) is built with each seam
of :data:`leonid_core.spaceweather.solar_forecast.SEAMS`, and its NOMINAL NRLMSISE-00 drivers at
every day 0..365 after the start (the day's midpoint) are compared with the observed ones
(:class:`leonid_core.spaceweather.history.HistoricalSpaceWeather`: centred 81-day f107a, the
previous day's f107, daily Ap). Printed per seam and driver: the bias (forecast - observed) and
the RMSE in lead bins 0-10, 10-30, 30-60, 60-120, 120-365 days; ``--out`` writes the table as CSV.
Only what is known at each start enters a forecast (the sources cut the record there).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

BINS = ((0, 10), (10, 30), (30, 60), (60, 120), (120, 366))


def score(method: str, every_days: float, history, archive):
    from leonid_core.spaceweather.forecast_methods import contemporary_source
    from leonid_core.spaceweather.history import HistoricalSpaceWeather
    from leonid_core.spaceweather.solar_forecast import SEAMS
    from leonid_core.timeutil import to_mjd

    obs = HistoricalSpaceWeather(history)
    end = float(obs.coverage_mjd[1]) - 42.0  # the observed centred f107a needs 40 days after a day
    leads = np.arange(0, 366, 1.0)
    starts = np.arange(float(to_mjd("1999-06-01")), end - leads[-1] - 1.0, float(every_days))
    err = {(seam, v): [] for seam in SEAMS for v in ("f107a", "f107", "ap")}
    used = 0
    for t0 in starts:
        t = t0 + leads + 0.5
        o = obs.msis_inputs(t)
        try:
            srcs = {seam: contemporary_source(method, t0, None, archive, history, seam=seam) for seam in SEAMS}
        except ValueError:  # no issue published yet / stale
            continue
        used += 1
        for seam, src in srcs.items():
            x = src.msis_inputs(t)
            err[(seam, "f107a")].append(x.f107a - o.f107a)
            err[(seam, "f107")].append(x.f107 - o.f107)
            err[(seam, "ap")].append(x.ap[:, 0] - o.ap[:, 0])
    rows = []
    for (seam, v), e in err.items():
        e = np.array(e)
        r = {"seam": seam, "driver": v, "n_starts": used}
        for lo, hi in BINS:
            r[f"bias_{lo}_{hi - 1 if hi == 366 else hi}"] = float(np.mean(e[:, lo:hi]))
            r[f"rmse_{lo}_{hi - 1 if hi == 366 else hi}"] = float(np.sqrt(np.mean(e[:, lo:hi] ** 2)))
        rows.append(r)
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    from leonid_core.io.msfc_files import default_archive
    from tasks.backtest_tasks import _history, space_weather_params

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--method", default="msfc")
    ap.add_argument("--every-days", type=float, default=14.0)
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    t0 = time.time()
    df = score(a.method, a.every_days, _history(space_weather_params(None)["space_weather_file"]), default_archive())
    pd.set_option("display.width", 250)
    print(f"{a.method}, starts every {a.every_days:g} d from 1999-06-01: {int(df['n_starts'].iloc[0])} starts, "
          f"{time.time() - t0:.0f} s")
    print(df.drop(columns="n_starts").round(2).sort_values(["driver", "seam"]).to_string(index=False))
    if a.out:
        Path(a.out).mkdir(parents=True, exist_ok=True)
        df.to_csv(Path(a.out) / f"seam_{a.method}.csv", index=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
